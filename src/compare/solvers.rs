//! The solver entries of a comparison: `--solvers` specs `NAME[:opt=v[:opt=v]]`, each a
//! labelled back end with options, and `--opt SOLVER.NAME=VALUE` options for every
//! entry of a back end.
//!
//! An entry's options come from three places; a later one wins for the same name:
//! 1. the study's defaults for the back end (e.g. wider bounds where the true errors
//!    are larger than the thesis's ±0.005 box, see [`crate::compare::study`]);
//! 2. `--opt SOLVER.NAME=VALUE`, for every entry whose back end is SOLVER
//!    (`--opt ga.generations=30`, `--opt ga-lm.lm.ftol=1e-10`);
//! 3. the entry's own `:opt=v` (`linear:category=1`), the most specific.
//!
//! Every entry is validated by the back end's own option reader
//! ([`registry::validate`]) before any work.

use crate::error::CliError;
use mrrcal_solvers::options::{parse_assignments, OptionMap};
use mrrcal_solvers::registry;

/// One solver of a comparison: a back end, its options, and the label it is reported under.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SolverSpec {
    /// The label in tables and plots: the spec as written (`linear:category=1`).
    pub label: String,
    /// Back-end name (`linear`).
    pub solver: String,
    /// Options given to the back end (study defaults, `--opt`, the spec's own).
    pub options: OptionMap,
}

/// A study's default option for a back end, overridden by `--opt` and spec options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DefaultOption {
    /// Back-end name.
    pub solver: &'static str,
    /// Option name.
    pub name: &'static str,
    /// Value.
    pub value: String,
}

/// Parse one spec `NAME[:opt=v[:opt=v]]` into back end and its own options.
pub fn parse_spec(spec: &str) -> Result<(String, OptionMap), CliError> {
    let mut parts = spec.trim().split(':');
    let name = parts.next().unwrap_or_default().trim().to_string();
    if name.is_empty() {
        return Err(CliError::Usage(format!(
            "--solvers: empty solver name in '{spec}'"
        )));
    }
    let assignments: Vec<&str> = parts.collect();
    let options =
        parse_assignments(&assignments).map_err(|e| CliError::Usage(format!("--solvers: '{spec}': {e}")))?;
    Ok((name, options))
}

/// Split `--opt SOLVER.NAME=VALUE` items into (solver, option map) pairs.
fn parse_prefixed(items: &[String]) -> Result<Vec<(String, OptionMap)>, CliError> {
    let mut out: Vec<(String, OptionMap)> = Vec::new();
    for item in items {
        let (key, value) = item.split_once('=').ok_or_else(|| {
            CliError::Usage(format!("--opt: '{item}' is not of the form SOLVER.NAME=VALUE"))
        })?;
        let (solver, name) = key.trim().split_once('.').ok_or_else(|| {
            CliError::Usage(format!(
                "--opt: '{item}' names no solver; write SOLVER.NAME=VALUE, e.g. ga.generations=30"
            ))
        })?;
        if name.trim().is_empty() {
            return Err(CliError::Usage(format!(
                "--opt: '{item}' has an empty option name"
            )));
        }
        let entry = match out.iter_mut().find(|(s, _)| s == solver) {
            Some(entry) => entry,
            None => {
                out.push((solver.to_string(), OptionMap::new()));
                out.last_mut().expect("just pushed")
            }
        };
        entry.1.insert(name.trim().to_string(), value.trim().to_string());
    }
    Ok(out)
}

/// The solver entries of `specs` with their options merged from the study's
/// `defaults`, `--opt` items `prefixed` and the specs' own, every entry validated.
///
/// Errors (exit 2): an empty list, a malformed spec or `--opt`, a duplicate label,
/// an `--opt` for a back end that is not among the entries, an unknown back end or
/// option, an invalid value.
pub fn resolve(
    specs: &[String],
    prefixed: &[String],
    defaults: &[DefaultOption],
) -> Result<Vec<SolverSpec>, CliError> {
    if specs.is_empty() {
        return Err(CliError::Usage("--solvers: no solver given".into()));
    }
    let prefixed = parse_prefixed(prefixed)?;
    let mut entries: Vec<SolverSpec> = Vec::new();
    for spec in specs {
        let (solver, own) = parse_spec(spec)?;
        let label = spec.trim().to_string();
        if entries.iter().any(|e| e.label == label) {
            return Err(CliError::Usage(format!("--solvers: '{label}' is listed twice")));
        }
        let mut options: OptionMap = defaults
            .iter()
            .filter(|d| d.solver == solver)
            .map(|d| (d.name.to_string(), d.value.clone()))
            .collect();
        for (s, map) in &prefixed {
            if *s == solver {
                options.extend(map.iter().map(|(k, v)| (k.clone(), v.clone())));
            }
        }
        options.extend(own);
        registry::validate(&solver, &options).map_err(|e| match e {
            mrrcal_solvers::error::SolverError::UnknownSolver { .. } => {
                CliError::Usage(format!("--solvers: '{label}': {e}"))
            }
            other => CliError::Usage(format!("solver entry '{label}': {other}")),
        })?;
        entries.push(SolverSpec {
            label,
            solver,
            options,
        });
    }
    if let Some((s, _)) = prefixed
        .iter()
        .find(|(s, _)| !entries.iter().any(|e| e.solver == *s))
    {
        let listed: Vec<&str> = entries.iter().map(|e| e.label.as_str()).collect();
        return Err(CliError::Usage(format!(
            "--opt: solver '{s}' is not among --solvers ({})",
            listed.join(", ")
        )));
    }
    Ok(entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(items: &[&str]) -> Vec<String> {
        items.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn options_merge_with_the_spec_most_specific() {
        let defaults = vec![DefaultOption {
            solver: "qp",
            name: "upper",
            value: "0.1".into(),
        }];
        let entries = resolve(
            &strings(&["linear:category=1", "linear", "qp:upper=0.2", "qp"]),
            &strings(&["linear.max-iterations=7", "qp.upper=0.3"]),
            &defaults,
        )
        .unwrap();
        assert_eq!(entries[0].label, "linear:category=1");
        assert_eq!(entries[0].options["category"], "1");
        assert_eq!(entries[0].options["max-iterations"], "7");
        assert_eq!(entries[1].options["max-iterations"], "7");
        assert!(!entries[1].options.contains_key("category"));
        assert_eq!(entries[2].options["upper"], "0.2");
        assert_eq!(entries[3].options["upper"], "0.3");
    }

    #[test]
    fn bad_specs_are_usage_errors() {
        let bad = |specs: &[&str], opts: &[&str]| {
            resolve(&strings(specs), &strings(opts), &[])
                .unwrap_err()
                .to_string()
        };
        assert!(bad(&["lm", "lm"], &[]).contains("twice"));
        assert!(bad(&["nope"], &[]).contains("unknown solver 'nope'"));
        assert!(bad(&["linear:category=9"], &[]).contains("category"));
        assert!(bad(&["linear:colour=red"], &[]).contains("unknown option 'colour'"));
        assert!(bad(&["linear:category"], &[]).contains("name=value"));
        assert!(bad(&["lm"], &["ga.generations=3"]).contains("not among --solvers"));
        assert!(bad(&["lm"], &["generations=3"]).contains("names no solver"));
        assert!(bad(&["ga"], &["ga.generations=zero"]).contains("generations"));
        assert!(bad(&[], &[]).contains("no solver"));
    }
}
