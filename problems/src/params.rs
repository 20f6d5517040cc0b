//! The error parameters Δg (Eq. 4.2b): six per module — Δx, Δy, Δz added to the
//! static body vector (Eq. 4.28) and Δp, Δr, Δs added to the static PRY angles
//! (Eq. 4.29) — and optionally six for the base, and one joint compliance per module
//! (`m3.c`, docs/model.md, [`crate::gravity`]). Any of them can be fixed; the free
//! ones form the parameter vector the solvers see, each with a name (`m2.dy`,
//! `base.yaw`) so that every report can name it.

use crate::robot::Robot;
use mrrcal_solvers::problem::{ParameterInfo, Vector};
use nalgebra::Vector3;

/// Suffixes of a module's six parameters, in Δg order (Eq. 4.2b).
pub const MODULE_SUFFIXES: [&str; 6] = ["dx", "dy", "dz", "dp", "dr", "ds"];
/// Suffix of a module's compliance parameter (`m3.c`).
pub const COMPLIANCE_SUFFIX: &str = "c";
/// Group of the compliance parameters (bounds per group, `--group-bounds`).
pub const COMPLIANCE_GROUP: &str = "compliance";

/// Names of the base's six parameters (position, then PRY).
pub const BASE_NAMES: [&str; 6] = [
    "base.x",
    "base.y",
    "base.z",
    "base.pitch",
    "base.roll",
    "base.yaw",
];

/// The full error set: six per module (listed order), six for the base, and a
/// compliance change per module.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelErrors {
    /// Base [Δx, Δy, Δz, Δpitch, Δroll, Δyaw] (m, rad).
    pub base: [f64; 6],
    /// Per module [Δx, Δy, Δz, Δp, Δr, Δs] (m, rad).
    pub modules: Vec<[f64; 6]>,
    /// Per module, the change Δc of its joint's compliance (rad/N·m or m/N).
    pub compliance: Vec<f64>,
}

impl ModelErrors {
    /// No errors for a robot of `modules` modules.
    pub fn zero(modules: usize) -> Self {
        ModelErrors {
            base: [0.0; 6],
            modules: vec![[0.0; 6]; modules],
            compliance: vec![0.0; modules],
        }
    }

    /// The robot with these errors applied: b_s += Δb (Eq. 4.28), θ_s += Δθ (Eq. 4.29),
    /// and likewise for the base; c += Δc, clamped at 0 (a joint is at most rigid: an
    /// unbounded fit can estimate a compliance slightly below 0, which stays in the
    /// estimates but not in the robot).
    pub fn apply(&self, robot: &Robot) -> Robot {
        let mut out = robot.clone();
        let split = |e: &[f64; 6]| (Vector3::new(e[0], e[1], e[2]), Vector3::new(e[3], e[4], e[5]));
        let (dp, dt) = split(&self.base);
        out.base.position += dp;
        out.base.orientation += dt;
        for ((module, e), dc) in out.modules.iter_mut().zip(&self.modules).zip(&self.compliance) {
            let (db, dt) = split(e);
            module.body += db;
            module.pry += dt;
            if *dc != 0.0 {
                module.compliance = (module.compliance + dc).max(0.0);
            }
        }
        out
    }

    /// Every parameter with its name (base first when `with_base`), then the non-zero
    /// compliance changes (`m3.c`).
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
        for (i, c) in self.compliance.iter().enumerate().filter(|(_, c)| **c != 0.0) {
            out.push((format!("m{}.{COMPLIANCE_SUFFIX}", i + 1), *c));
        }
        out
    }
}

/// The index space of every error parameter of a robot: 0..6 the base
/// ([`BASE_NAMES`]), then six per module in listed order ([`MODULE_SUFFIXES`]), then
/// one compliance per module (6 + 6M + m, `m<m+1>.c`).
/// Knows the modules' names, so that a parameter can be named `m4.ds` or by its
/// module's name, `arm_3_joint.ds` (docs/robot-toml.md), and which joints can have a
/// compliance (revolute and prismatic ones).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParameterSpace {
    /// The modules' names (listed order), where they have one.
    module_names: Vec<Option<String>>,
    /// Whether each module's joint can have a compliance.
    compliant: Vec<bool>,
}

impl ParameterSpace {
    /// The space of `modules` unnamed modules.
    pub fn unnamed(modules: usize) -> Self {
        ParameterSpace {
            module_names: vec![None; modules],
            compliant: vec![false; modules],
        }
    }

    /// The space of `robot`, with its modules' names.
    pub fn of(robot: &Robot) -> Self {
        ParameterSpace {
            module_names: robot.modules.iter().map(|m| m.names.name.clone()).collect(),
            compliant: robot.modules.iter().map(|m| m.joint.has_compliance()).collect(),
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

    /// Full index of module `m`'s compliance (0-based).
    pub fn compliance_index(&self, m: usize) -> usize {
        6 + 6 * self.modules() + m
    }

    /// Every geometric full index: the base's when `with_base`, then every module's.
    pub fn all(&self, with_base: bool) -> Vec<usize> {
        (if with_base { 0 } else { 6 }..6 + 6 * self.modules()).collect()
    }

    /// The full indices of the compliances of every module whose joint can have one.
    pub fn compliances(&self) -> Vec<usize> {
        (0..self.modules())
            .filter(|&m| self.compliant[m])
            .map(|m| self.compliance_index(m))
            .collect()
    }

    /// The module of a compliance index, if `index` is one.
    pub fn compliance_module(&self, index: usize) -> Option<usize> {
        let first = 6 + 6 * self.modules();
        (index >= first).then(|| index - first)
    }

    /// The module (0-based) of a module or compliance index; `None` for the base.
    fn module_of(&self, index: usize) -> Option<usize> {
        match self.compliance_module(index) {
            Some(m) => Some(m),
            None => (index >= 6).then(|| (index - 6) / 6),
        }
    }

    /// The suffix of full index `index` (`dy`, `c`; the base's: `x` … `yaw`).
    fn suffix(&self, index: usize) -> &'static str {
        if index < 6 {
            BASE_NAMES[index].split_once('.').map_or("", |(_, s)| s)
        } else if self.compliance_module(index).is_some() {
            COMPLIANCE_SUFFIX
        } else {
            MODULE_SUFFIXES[(index - 6) % 6]
        }
    }

    /// The canonical name of full index `index` (`base.yaw`, `m2.dy`, `m3.c`).
    pub fn name(&self, index: usize) -> String {
        match self.module_of(index) {
            None => BASE_NAMES[index].to_string(),
            Some(m) => format!("m{}.{}", m + 1, self.suffix(index)),
        }
    }

    /// The name by module name where the module has one (`arm_3_joint.ds`), else the
    /// canonical name.
    pub fn alias(&self, index: usize) -> String {
        match self.module_name(index) {
            Some(module) => format!("{module}.{}", self.suffix(index)),
            None => self.name(index),
        }
    }

    /// The group of full index `index`: `length` (Δx, Δy, Δz and the base position),
    /// `angle` (PRY parts) or [`COMPLIANCE_GROUP`].
    pub fn group(&self, index: usize) -> &'static str {
        if self.compliance_module(index).is_some() {
            COMPLIANCE_GROUP
        } else if (index % 6) < 3 {
            "length"
        } else {
            "angle"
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
        self.module_of(index)
            .and_then(|m| self.module_names[m].as_deref())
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
    /// suffix pattern (`*.dz`, which matches the base's `base.*` names never; `*.c`,
    /// every compliance).
    pub fn matches(&self, pattern: &str, index: usize) -> bool {
        let Some((group, suffix)) = pattern.split_once('.') else {
            return false;
        };
        let group_matches = match group {
            "*" => true,
            "base" => index < 6,
            _ => index >= 6 && self.module_of_group(group) == self.module_of(index),
        };
        group_matches && (suffix == "*" || suffix == self.suffix(index))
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
                "{option} '{pattern}' matches no parameter (names are like m1.dx … m{}.ds{}{}{}; patterns m2.*, *.dz)",
                self.modules(),
                if candidates.first().is_some_and(|&i| i < 6) {
                    ", base.x … base.yaw"
                } else {
                    ""
                },
                match candidates.iter().find_map(|&i| self.compliance_module(i)) {
                    Some(m) => format!(", compliances m{}.c", m + 1),
                    None => String::new(),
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
        debug_assert!(free.iter().all(|&i| i < 6 + 7 * space.modules()));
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

    /// Free parameter k as a geometric slot: Some((module, component)) or None for the
    /// base with its component; for a compliance, `(Some(module), 6)` ([`Self::compliance_of`]).
    pub fn slot(&self, k: usize) -> (Option<usize>, usize) {
        let i = self.free[k];
        match self.space.compliance_module(i) {
            Some(m) => (Some(m), 6),
            None if i < 6 => (None, i),
            None => (Some((i - 6) / 6), (i - 6) % 6),
        }
    }

    /// The module whose compliance free parameter k is, if it is one.
    pub fn compliance_of(&self, k: usize) -> Option<usize> {
        self.space.compliance_module(self.free[k])
    }

    /// Whether any compliance is free.
    pub fn has_compliance(&self) -> bool {
        (0..self.len()).any(|k| self.compliance_of(k).is_some())
    }

    /// Names as outputs show them ([`ParameterSpace::label`]: `m4.ds (arm_3_joint.ds)`
    /// for a named module) and groups (`length` for Δx, Δy, Δz; `angle` for the PRY
    /// parts; `compliance`).
    pub fn parameters(&self) -> Vec<ParameterInfo> {
        self.free
            .iter()
            .map(|&i| ParameterInfo {
                name: self.space.label(i),
                group: self.space.group(i).to_string(),
            })
            .collect()
    }

    /// The full error set of a free-parameter vector (fixed parameters zero).
    pub fn errors(&self, x: &Vector) -> ModelErrors {
        let mut e = ModelErrors::zero(self.modules());
        for k in 0..self.len() {
            match self.slot(k) {
                (None, c) => e.base[c] = x[k],
                (Some(m), 6) => e.compliance[m] = x[k],
                (Some(m), c) => e.modules[m][c] = x[k],
            }
        }
        e
    }

    /// The free-parameter vector of a full error set (fixed parameters dropped).
    pub fn vector(&self, e: &ModelErrors) -> Vector {
        Vector::from_iterator(
            self.free.len(),
            (0..self.len()).map(|k| match self.slot(k) {
                (None, c) => e.base[c],
                (Some(m), 6) => e.compliance[m],
                (Some(m), c) => e.modules[m][c],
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
