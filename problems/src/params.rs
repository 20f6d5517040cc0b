//! The error parameters Δg (Eq. 4.2b): six per module — Δx, Δy, Δz added to the
//! static body vector (Eq. 4.28) and Δp, Δr, Δs added to the static PRY angles
//! (Eq. 4.29) — and optionally six for the base. Any of them can be fixed; the free
//! ones form the parameter vector the solvers see, each with a name (`m2.dy`,
//! `base.yaw`) so that every report can name it.

use crate::robot::Robot;
use mrrcal_solvers::problem::{ParameterInfo, Vector};
use nalgebra::Vector3;

/// Suffixes of a module's six parameters, in Δg order (Eq. 4.2b).
pub const MODULE_SUFFIXES: [&str; 6] = ["dx", "dy", "dz", "dp", "dr", "ds"];
/// Names of the base's six parameters (position, then PRY).
pub const BASE_NAMES: [&str; 6] = [
    "base.x",
    "base.y",
    "base.z",
    "base.pitch",
    "base.roll",
    "base.yaw",
];

/// The full error set: six per module (listed order) and six for the base.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelErrors {
    /// Base [Δx, Δy, Δz, Δpitch, Δroll, Δyaw] (m, rad).
    pub base: [f64; 6],
    /// Per module [Δx, Δy, Δz, Δp, Δr, Δs] (m, rad).
    pub modules: Vec<[f64; 6]>,
}

impl ModelErrors {
    /// No errors for a robot of `modules` modules.
    pub fn zero(modules: usize) -> Self {
        ModelErrors {
            base: [0.0; 6],
            modules: vec![[0.0; 6]; modules],
        }
    }

    /// The robot with these errors applied: b_s += Δb (Eq. 4.28), θ_s += Δθ (Eq. 4.29),
    /// and likewise for the base.
    pub fn apply(&self, robot: &Robot) -> Robot {
        let mut out = robot.clone();
        let split = |e: &[f64; 6]| (Vector3::new(e[0], e[1], e[2]), Vector3::new(e[3], e[4], e[5]));
        let (dp, dt) = split(&self.base);
        out.base.position += dp;
        out.base.orientation += dt;
        for (module, e) in out.modules.iter_mut().zip(&self.modules) {
            let (db, dt) = split(e);
            module.body += db;
            module.pry += dt;
        }
        out
    }

    /// Every parameter with its name (base first when `with_base`).
    pub fn named(&self, with_base: bool) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        if with_base {
            out.extend(BASE_NAMES.iter().zip(self.base).map(|(n, v)| (n.to_string(), v)));
        }
        for (i, e) in self.modules.iter().enumerate() {
            out.extend(
                MODULE_SUFFIXES
                    .iter()
                    .zip(e)
                    .map(|(s, v)| (format!("m{}.{s}", i + 1), *v)),
            );
        }
        out
    }
}

/// The index space of every error parameter of a robot: 0..6 the base
/// ([`BASE_NAMES`]), then six per module in listed order ([`MODULE_SUFFIXES`]).
/// Knows the modules' names, so that a parameter can be named `m4.ds` or by its
/// module's name, `arm_3_joint.ds` (docs/robot-toml.md).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParameterSpace {
    /// The modules' names (listed order), where they have one.
    module_names: Vec<Option<String>>,
}

impl ParameterSpace {
    /// The space of `modules` unnamed modules.
    pub fn unnamed(modules: usize) -> Self {
        ParameterSpace {
            module_names: vec![None; modules],
        }
    }

    /// The space of `robot`, with its modules' names.
    pub fn of(robot: &Robot) -> Self {
        ParameterSpace {
            module_names: robot.modules.iter().map(|m| m.names.name.clone()).collect(),
        }
    }

    /// Number of modules.
    pub fn modules(&self) -> usize {
        self.module_names.len()
    }

    /// Full index of module `m` (0-based), component `k`.
    pub fn module_index(m: usize, k: usize) -> usize {
        6 + 6 * m + k
    }

    /// Every full index: the base's when `with_base`, then every module's.
    pub fn all(&self, with_base: bool) -> Vec<usize> {
        (if with_base { 0 } else { 6 }..6 + 6 * self.modules()).collect()
    }

    /// The canonical name of full index `index` (`base.yaw`, `m2.dy`).
    pub fn name(&self, index: usize) -> String {
        if index < 6 {
            BASE_NAMES[index].to_string()
        } else {
            format!("m{}.{}", (index - 6) / 6 + 1, MODULE_SUFFIXES[(index - 6) % 6])
        }
    }

    /// The name by module name where the module has one (`arm_3_joint.ds`), else the
    /// canonical name.
    pub fn alias(&self, index: usize) -> String {
        match self.module_name(index) {
            Some(module) => format!("{module}.{}", MODULE_SUFFIXES[(index - 6) % 6]),
            None => self.name(index),
        }
    }

    /// How outputs name full index `index`: `m4.ds (arm_3_joint.ds)` for a named
    /// module, `m2.dy` otherwise.
    pub fn label(&self, index: usize) -> String {
        match self.module_name(index) {
            Some(_) => format!("{} ({})", self.name(index), self.alias(index)),
            None => self.name(index),
        }
    }

    fn module_name(&self, index: usize) -> Option<&str> {
        (index >= 6)
            .then(|| self.module_names[(index - 6) / 6].as_deref())
            .flatten()
    }

    /// The module (0-based) of a parameter-name group: `m4`, or a module's name.
    fn module_of_group(&self, group: &str) -> Option<usize> {
        if let Some(i) = self.module_names.iter().position(|n| n.as_deref() == Some(group)) {
            return Some(i);
        }
        let i: usize = group.strip_prefix('m')?.parse().ok()?;
        (1..=self.modules()).contains(&i).then(|| i - 1)
    }

    /// Whether full index `index` matches `pattern`: a name (`m2.dz`, `base.yaw`,
    /// `arm_3_joint.ds`), a group pattern (`m3.*`, `arm_3_joint.*`, `base.*`) or a
    /// suffix pattern (`*.dz`, which matches the base's `base.*` names never).
    pub fn matches(&self, pattern: &str, index: usize) -> bool {
        let Some((group, suffix)) = pattern.split_once('.') else {
            return false;
        };
        let name = self.name(index);
        let own_suffix = name.split_once('.').map_or("", |(_, s)| s);
        let group_matches = match group {
            "*" => true,
            "base" => index < 6,
            _ => index >= 6 && self.module_of_group(group) == Some((index - 6) / 6),
        };
        group_matches && (suffix == "*" || suffix == own_suffix)
    }

    /// The full indices among `candidates` that `pattern` matches; an error names the
    /// pattern when it matches none of them.
    pub fn matching(&self, pattern: &str, candidates: &[usize], option: &str) -> Result<Vec<usize>, String> {
        let found: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&i| self.matches(pattern, i))
            .collect();
        if found.is_empty() {
            let named = self.module_names.iter().flatten().next();
            return Err(format!(
                "{option} '{pattern}' matches no parameter (names are like m1.dx … m{}.ds{}{}; patterns m2.*, *.dz)",
                self.modules(),
                if candidates.first().is_some_and(|&i| i < 6) {
                    ", base.x … base.yaw"
                } else {
                    ""
                },
                named.map(|n| format!(", or by module name: {n}.ds")).unwrap_or_default()
            ));
        }
        Ok(found)
    }
}

/// Which error parameters are free, and their order in the solver's vector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParameterLayout {
    space: ParameterSpace,
    /// Full-index (0..6 base, 6.. modules) of each free parameter, ascending.
    free: Vec<usize>,
}

impl ParameterLayout {
    /// All module parameters free, base parameters free when `with_base`, minus the
    /// parameters matching any of the `fixed` patterns (`m2.dz`, `m3.*`, `*.dz`,
    /// `base.*`). A pattern matching nothing is an error.
    pub fn new(modules: usize, with_base: bool, fixed: &[String]) -> Result<Self, String> {
        let space = ParameterSpace::unnamed(modules);
        let candidates = space.all(with_base);
        let mut fixed_indices = std::collections::BTreeSet::new();
        for pattern in fixed {
            fixed_indices.extend(space.matching(pattern, &candidates, "--fix")?);
        }
        let free = candidates
            .into_iter()
            .filter(|i| !fixed_indices.contains(i))
            .collect();
        Ok(ParameterLayout { space, free })
    }

    /// The parameters of full indices `free` of `space` (sorted and deduplicated).
    pub fn from_indices(space: ParameterSpace, free: impl IntoIterator<Item = usize>) -> Self {
        let free: std::collections::BTreeSet<usize> = free.into_iter().collect();
        debug_assert!(free.iter().all(|&i| i < 6 + 6 * space.modules()));
        ParameterLayout {
            space,
            free: free.into_iter().collect(),
        }
    }

    /// The parameter space (names, aliases, labels).
    pub fn space(&self) -> &ParameterSpace {
        &self.space
    }

    /// The full index of every free parameter, in vector order.
    pub fn free_indices(&self) -> &[usize] {
        &self.free
    }

    /// The label of free parameter k for outputs ([`ParameterSpace::label`]).
    pub fn label(&self, k: usize) -> String {
        self.space.label(self.free[k])
    }

    /// Number of free parameters.
    pub fn len(&self) -> usize {
        self.free.len()
    }

    /// Whether no parameter is free.
    pub fn is_empty(&self) -> bool {
        self.free.is_empty()
    }

    /// Number of modules.
    pub fn modules(&self) -> usize {
        self.space.modules()
    }

    /// Whether the base parameters are free (any of them).
    pub fn has_base(&self) -> bool {
        self.free.iter().any(|&i| i < 6)
    }

    /// For each free parameter: Some((module, component)) or None for the base with its component.
    pub fn slot(&self, k: usize) -> (Option<usize>, usize) {
        let i = self.free[k];
        if i < 6 {
            (None, i)
        } else {
            (Some((i - 6) / 6), (i - 6) % 6)
        }
    }

    /// Names as outputs show them ([`ParameterSpace::label`]: `m4.ds (arm_3_joint.ds)`
    /// for a named module) and groups (`length` for Δx, Δy, Δz; `angle` for the PRY
    /// parts).
    pub fn parameters(&self) -> Vec<ParameterInfo> {
        self.free
            .iter()
            .map(|&i| ParameterInfo {
                name: self.space.label(i),
                group: if (i % 6) < 3 { "length" } else { "angle" }.to_string(),
            })
            .collect()
    }

    /// The full error set of a free-parameter vector (fixed parameters zero).
    pub fn errors(&self, x: &Vector) -> ModelErrors {
        let mut e = ModelErrors::zero(self.modules());
        for (k, &i) in self.free.iter().enumerate() {
            if i < 6 {
                e.base[i] = x[k];
            } else {
                e.modules[(i - 6) / 6][(i - 6) % 6] = x[k];
            }
        }
        e
    }

    /// The free-parameter vector of a full error set (fixed parameters dropped).
    pub fn vector(&self, e: &ModelErrors) -> Vector {
        Vector::from_iterator(
            self.free.len(),
            self.free.iter().map(|&i| {
                if i < 6 {
                    e.base[i]
                } else {
                    e.modules[(i - 6) / 6][(i - 6) % 6]
                }
            }),
        )
    }

    /// Full index of module `m`, component `k`, if free: its position in x.
    pub fn position_of(&self, module: Option<usize>, k: usize) -> Option<usize> {
        let full = match module {
            None => k,
            Some(m) => ParameterSpace::module_index(m, k),
        };
        self.free.iter().position(|&i| i == full)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_patterns_and_round_trip() {
        let layout =
            ParameterLayout::new(3, true, &["m3.*".into(), "*.dz".into(), "base.yaw".into()]).unwrap();
        let names: Vec<String> = layout.parameters().into_iter().map(|p| p.name).collect();
        assert_eq!(names.len(), 6 + 18 - 6 - 2 - 1);
        assert!(names.contains(&"base.x".to_string()) && !names.contains(&"base.yaw".to_string()));
        assert!(names.contains(&"m2.dy".to_string()) && !names.iter().any(|n| n.starts_with("m3.")));
        assert!(!names.contains(&"m1.dz".to_string()));
        let x = Vector::from_iterator(layout.len(), (0..layout.len()).map(|i| i as f64 + 1.0));
        assert_eq!(layout.vector(&layout.errors(&x)), x);
        assert!(ParameterLayout::new(3, false, &["m4.dx".into()]).is_err());
        assert!(ParameterLayout::new(3, false, &["base.x".into()]).is_err());
    }
}
