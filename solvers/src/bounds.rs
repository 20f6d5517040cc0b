//! Box bounds on the parameters, settable for all parameters and per parameter group.
//! Bounds belong to the problem set-up (Ceres `SetParameterLowerBound`), not to a back
//! end: the caller passes them in [`crate::backend::Start`] (the user's box or the model
//! preset's), or the run gets [`Bounds::default_around`] the start. The bounded back
//! ends (`ga`, `qp`, `pso`, `cmaes`, `ga-lm`'s GA phase) read the same [`Bounds`] from
//! the run context; their options `lower`, `upper`, `group-bounds` ([`BoxOverride`],
//! read once by the framework) override it.

use crate::problem::{ParameterInfo, Vector};

/// Lower and upper bound per parameter (`lower[i] <= upper[i]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    /// Lower bounds.
    pub lower: Vector,
    /// Upper bounds.
    pub upper: Vector,
}

impl Bounds {
    /// Bounds `[lower, upper]` for every parameter, then overridden per group by
    /// `group_spec` ([`Bounds::override_groups`]).
    pub fn from_spec(
        lower: f64,
        upper: f64,
        group_spec: &str,
        params: &[ParameterInfo],
    ) -> Result<Bounds, String> {
        let n = params.len();
        let mut bounds = Bounds {
            lower: Vector::from_element(n, lower),
            upper: Vector::from_element(n, upper),
        };
        bounds.override_groups(group_spec, params)?;
        bounds.validate()?;
        Ok(bounds)
    }

    /// Override the bounds per group by `group_spec`, a `;`-separated list of
    /// `GROUP=LOWER:UPPER` (e.g. `angle=-0.01:0.01;length=-0.002:0.002`). An empty spec
    /// overrides nothing.
    pub fn override_groups(&mut self, group_spec: &str, params: &[ParameterInfo]) -> Result<(), String> {
        for item in group_spec.split(';').map(str::trim).filter(|s| !s.is_empty()) {
            let (group, range) = item
                .split_once('=')
                .ok_or_else(|| format!("'{item}' is not GROUP=LOWER:UPPER"))?;
            let (lo, hi) = range
                .split_once(':')
                .ok_or_else(|| format!("'{item}' is not GROUP=LOWER:UPPER"))?;
            let parse = |s: &str| {
                s.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("'{s}' in '{item}' is not a number"))
            };
            let (lo, hi) = (parse(lo)?, parse(hi)?);
            let group = group.trim();
            let mut matched = false;
            for (i, p) in params.iter().enumerate() {
                if p.group == group {
                    self.lower[i] = lo;
                    self.upper[i] = hi;
                    matched = true;
                }
            }
            if !matched {
                let mut groups: Vec<&str> = params.iter().map(|p| p.group.as_str()).collect();
                groups.sort_unstable();
                groups.dedup();
                return Err(format!(
                    "no parameter is in group '{group}' (groups: {})",
                    groups.join(", ")
                ));
            }
        }
        Ok(())
    }

    /// Every bound finite and `lower <= upper`.
    pub fn validate(&self) -> Result<(), String> {
        for i in 0..self.lower.len() {
            let (lo, hi) = (self.lower[i], self.upper[i]);
            if !lo.is_finite() || !hi.is_finite() {
                return Err(format!("bound of parameter {i} is not finite"));
            }
            if lo > hi {
                return Err(format!("lower bound {lo} > upper bound {hi} for parameter {i}"));
            }
        }
        Ok(())
    }

    /// Whether `x` lies inside the box.
    pub fn contains(&self, x: &Vector) -> bool {
        x.iter()
            .zip(self.lower.iter().zip(self.upper.iter()))
            .all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
    }

    /// `x` clamped into the box.
    pub fn clamp(&self, x: &Vector) -> Vector {
        Vector::from_iterator(
            x.len(),
            x.iter()
                .zip(self.lower.iter().zip(self.upper.iter()))
                .map(|(v, (lo, hi))| v.clamp(*lo, *hi)),
        )
    }
}

/// The thesis's GA search box (Fig. 6.8): ±0.005 on every Δg.
pub const THESIS_BOUND: f64 = 0.005;

/// Half-widths of the default box per parameter group: `angle` ±0.1 rad (real
/// robots have joint offsets of 50 mrad), `length` ±0.05 m; any other group ±1 in its
/// own units.
pub const DEFAULT_HALF_WIDTHS: [(&str, f64); 2] = [("angle", 0.1), ("length", 0.05)];

/// Half-width of the default box for a group not in [`DEFAULT_HALF_WIDTHS`] or
/// [`DEFAULT_ONE_SIDED_WIDTHS`].
pub const DEFAULT_HALF_WIDTH: f64 = 1.0;

/// Groups whose parameters only grow from the start, with the width of their default
/// box `[x0, x0 + width]`: `compliance` (a joint's compliance is ≥ 0 and starts at 0;
/// 1e-2 rad/N·m is far softer than any real arm's joints, whose compliances are
/// about 1e-5 to 1e-3).
pub const DEFAULT_ONE_SIDED_WIDTHS: [(&str, f64); 1] = [("compliance", 1e-2)];

impl Bounds {
    /// The default box: `x0` ± the half-width of each parameter's group
    /// ([`DEFAULT_HALF_WIDTHS`], else [`DEFAULT_HALF_WIDTH`]), or `[x0, x0 + width]`
    /// for a one-sided group ([`DEFAULT_ONE_SIDED_WIDTHS`]). It always holds the start.
    pub fn default_around(x0: &Vector, params: &[ParameterInfo]) -> Bounds {
        let width = |table: &[(&str, f64)], p: &ParameterInfo| {
            table.iter().find(|(group, _)| *group == p.group).map(|(_, w)| *w)
        };
        let (below, above): (Vec<f64>, Vec<f64>) = params
            .iter()
            .map(|p| match width(&DEFAULT_ONE_SIDED_WIDTHS, p) {
                Some(w) => (0.0, w),
                None => {
                    let w = width(&DEFAULT_HALF_WIDTHS, p).unwrap_or(DEFAULT_HALF_WIDTH);
                    (w, w)
                }
            })
            .unzip();
        Bounds {
            lower: x0 - Vector::from_vec(below),
            upper: x0 + Vector::from_vec(above),
        }
    }
}

/// A bounded back end's options `lower`, `upper` (every parameter) and
/// `group-bounds` (`GROUP=LOWER:UPPER;…`, after `lower`/`upper`), each overriding the
/// set-up's box where given.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoxOverride {
    /// Lower bound of every parameter, if given.
    pub lower: Option<f64>,
    /// Upper bound of every parameter, if given.
    pub upper: Option<f64>,
    /// Per-group overrides, `GROUP=LOWER:UPPER;…` (empty: none).
    pub group_bounds: String,
}

impl BoxOverride {
    /// Read `lower`, `upper`, `group-bounds`; `lower <= upper` is checked here when both are given.
    pub fn read(reader: &mut crate::options::OptionReader) -> Result<Self, crate::error::SolverError> {
        let lower = reader.optional_f64("lower", "the set-up's box", "lower bound of every parameter")?;
        let upper = reader.optional_f64("upper", "the set-up's box", "upper bound of every parameter")?;
        if let (Some(lower), Some(upper)) = (lower, upper) {
            if lower > upper {
                return Err(reader.invalid("lower", lower, format!("is greater than upper = {upper}")));
            }
        }
        let group_bounds: String = reader.parse(
            "group-bounds",
            String::new(),
            "per-group bounds, GROUP=LOWER:UPPER;... (robot groups: length, angle, compliance)",
        )?;
        Ok(BoxOverride {
            lower,
            upper,
            group_bounds,
        })
    }

    /// `bounds` with these overrides applied and validated (an unknown group, an
    /// inverted or non-finite box is an error).
    pub fn apply(&self, mut bounds: Bounds, params: &[ParameterInfo]) -> Result<Bounds, String> {
        if bounds.lower.len() != params.len() || bounds.upper.len() != params.len() {
            return Err(format!(
                "the box has {}/{} entries, the problem has {} parameters",
                bounds.lower.len(),
                bounds.upper.len(),
                params.len()
            ));
        }
        if let Some(lower) = self.lower {
            bounds.lower.fill(lower);
        }
        if let Some(upper) = self.upper {
            bounds.upper.fill(upper);
        }
        bounds.override_groups(&self.group_bounds, params)?;
        bounds.validate()?;
        Ok(bounds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Vec<ParameterInfo> {
        ["length", "length", "angle"]
            .iter()
            .enumerate()
            .map(|(i, g)| ParameterInfo {
                name: format!("x{i}"),
                group: (*g).into(),
            })
            .collect()
    }

    #[test]
    fn group_overrides_apply_to_their_group_only() {
        let b = Bounds::from_spec(-1.0, 1.0, "angle=-0.5:0.25", &params()).unwrap();
        assert_eq!(b.lower.as_slice(), &[-1.0, -1.0, -0.5]);
        assert_eq!(b.upper.as_slice(), &[1.0, 1.0, 0.25]);
    }

    #[test]
    fn inverted_unknown_and_malformed_specs_are_rejected() {
        assert!(Bounds::from_spec(1.0, -1.0, "", &params()).is_err());
        assert!(Bounds::from_spec(-1.0, 1.0, "mass=-1:1", &params())
            .unwrap_err()
            .contains("groups: angle, length"));
        assert!(Bounds::from_spec(-1.0, 1.0, "angle=-1", &params()).is_err());
        assert!(Bounds::from_spec(-1.0, 1.0, "angle=a:1", &params()).is_err());
    }

    #[test]
    fn the_default_box_holds_the_start_and_fifty_milliradian_offsets() {
        let x0 = Vector::from_column_slice(&[0.01, -0.02, 0.05]);
        let b = Bounds::default_around(&x0, &params());
        assert!(b.contains(&x0));
        assert!((b.upper[2] - x0[2] - 0.1).abs() < 1e-15);
        assert!(b.contains(&Vector::from_column_slice(&[0.0, 0.0, 0.05 + 0.05])));
        assert_eq!(b.lower[0], 0.01 - 0.05);
    }

    #[test]
    fn overrides_replace_the_given_box_where_given() {
        let base = Bounds::from_spec(-1.0, 1.0, "", &params()).unwrap();
        let only_upper = BoxOverride {
            upper: Some(0.5),
            ..BoxOverride::default()
        };
        let b = only_upper.apply(base.clone(), &params()).unwrap();
        assert_eq!(b.lower.as_slice(), &[-1.0, -1.0, -1.0]);
        assert_eq!(b.upper.as_slice(), &[0.5, 0.5, 0.5]);
        let groups = BoxOverride {
            lower: Some(-0.1),
            group_bounds: "angle=-0.2:0.3".into(),
            ..BoxOverride::default()
        };
        let b = groups.apply(base.clone(), &params()).unwrap();
        assert_eq!(b.lower.as_slice(), &[-0.1, -0.1, -0.2]);
        assert_eq!(b.upper.as_slice(), &[1.0, 1.0, 0.3]);
        let inverted = BoxOverride {
            lower: Some(2.0),
            ..BoxOverride::default()
        };
        assert!(inverted
            .apply(base, &params())
            .unwrap_err()
            .contains("lower bound 2 > upper bound 1"));
    }
}
