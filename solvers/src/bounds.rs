//! Box bounds on the parameters, settable for all parameters and per parameter group.
//! Bounds belong to the problem set-up (Ceres `SetParameterLowerBound`), not to a back
//! end; the GA, the QP step and the particle swarm read the same [`Bounds`].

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
    /// `group_spec`, a `;`-separated list of `GROUP=LOWER:UPPER` (e.g.
    /// `angle=-0.01:0.01;length=-0.002:0.002`). An empty spec overrides nothing.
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
                    bounds.lower[i] = lo;
                    bounds.upper[i] = hi;
                    matched = true;
                }
            }
            if !matched {
                let mut groups: Vec<&str> = params.iter().map(|p| p.group.as_str()).collect();
                groups.dedup();
                groups.sort_unstable();
                groups.dedup();
                return Err(format!(
                    "no parameter is in group '{group}' (groups: {})",
                    groups.join(", ")
                ));
            }
        }
        bounds.validate()?;
        Ok(bounds)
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
}

/// The bound options shared by the back ends that take bounds (`ga`, `qp`, `pso`):
/// `lower`, `upper` for all parameters and `group-bounds` per parameter group.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundOptions {
    /// Lower bound of every parameter.
    pub lower: f64,
    /// Upper bound of every parameter.
    pub upper: f64,
    /// Per-group overrides, `GROUP=LOWER:UPPER;…`.
    pub group_bounds: String,
}

impl BoundOptions {
    /// Default bound of the thesis's GA panel (Fig. 6.8): ±0.005 on every Δg.
    pub const THESIS_BOUND: f64 = 0.005;

    /// Read `lower`, `upper`, `group-bounds`; `lower <= upper` is checked here.
    pub fn read(reader: &mut crate::options::OptionReader) -> Result<Self, crate::error::SolverError> {
        let lower = reader.f64_in(
            "lower",
            -Self::THESIS_BOUND,
            f64::MIN,
            f64::MAX,
            "lower bound of every parameter",
        )?;
        let upper = reader.f64_in(
            "upper",
            Self::THESIS_BOUND,
            f64::MIN,
            f64::MAX,
            "upper bound of every parameter",
        )?;
        if lower > upper {
            return Err(reader.invalid("lower", lower, format!("is greater than upper = {upper}")));
        }
        let group_bounds: String = reader.parse(
            "group-bounds",
            String::new(),
            "per-group bounds, GROUP=LOWER:UPPER;... (groups: length, angle)",
        )?;
        Ok(BoundOptions {
            lower,
            upper,
            group_bounds,
        })
    }

    /// The bounds for a problem with these parameters.
    pub fn bounds(&self, params: &[ParameterInfo]) -> Result<Bounds, String> {
        Bounds::from_spec(self.lower, self.upper, &self.group_bounds, params)
    }

    /// [`Self::bounds`] for back end `solver`: a spec the parameters do not fit (an
    /// unknown group) is its set-up error.
    pub fn bounds_for(
        &self,
        solver: &str,
        params: &[ParameterInfo],
    ) -> Result<Bounds, crate::error::SolverError> {
        self.bounds(params)
            .map_err(|reason| crate::error::SolverError::Setup {
                solver: solver.into(),
                reason: format!("bounds: {reason}"),
            })
    }
}
