//! Back-end options: given as `name=value` strings, read once into a typed options
//! struct, validated before any work (Ceres `Options::IsValid`), and recorded as used.
//!
//! Each back end's `Options::read(&mut OptionReader)` is the single source of truth:
//! the same function validates user input and, run on an empty map, lists the
//! options with their defaults for `mrrcal solvers`.

use crate::error::SolverError;
use std::collections::BTreeMap;
use std::str::FromStr;

/// Options as given: name → value string.
pub type OptionMap = BTreeMap<String, String>;

/// One option of a back end, for listings.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct OptionSpec {
    /// Option name (units in the name where it has any, e.g. `max-seconds`).
    pub name: String,
    /// Default value as a string.
    pub default: String,
    /// One-line description.
    pub help: String,
}

/// Reads typed options from an [`OptionMap`], recording defaults and values used.
///
/// A composite back end reads a part's options under a name prefix with
/// [`OptionReader::with_prefix`] (e.g. `ga-lm` reads `ga.generations`, `lm.ftol`).
pub struct OptionReader<'a> {
    solver: &'a str,
    given: &'a OptionMap,
    used: OptionMap,
    specs: Vec<OptionSpec>,
    prefix: String,
}

impl<'a> OptionReader<'a> {
    /// A reader for back end `solver` over the options `given`.
    pub fn new(solver: &'a str, given: &'a OptionMap) -> Self {
        OptionReader {
            solver,
            given,
            used: OptionMap::new(),
            specs: Vec::new(),
            prefix: String::new(),
        }
    }

    /// Run `read` with every option name prefixed by `prefix` (after any prefix
    /// already in force): names are looked up, listed, recorded as used and named in
    /// errors with the prefix, and [`OptionReader::finish`] checks them with all the
    /// others, so an unknown name under the prefix is rejected like any other.
    pub fn with_prefix<T>(
        &mut self,
        prefix: &str,
        read: impl FnOnce(&mut OptionReader<'a>) -> Result<T, SolverError>,
    ) -> Result<T, SolverError> {
        let outer = self.prefix.len();
        self.prefix.push_str(prefix);
        let result = read(self);
        self.prefix.truncate(outer);
        result
    }

    fn full_name(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }

    /// An `InvalidOption` error for option `name` with value `value`.
    pub fn invalid(&self, name: &str, value: impl ToString, reason: impl Into<String>) -> SolverError {
        SolverError::InvalidOption {
            solver: self.solver.to_string(),
            option: self.full_name(name),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn raw(&mut self, name: &str, default: &str, help: &str) -> String {
        let name = self.full_name(name);
        self.specs.push(OptionSpec {
            name: name.clone(),
            default: default.to_string(),
            help: help.to_string(),
        });
        let value = self
            .given
            .get(&name)
            .cloned()
            .unwrap_or_else(|| default.to_string());
        self.used.insert(name, value.clone());
        value
    }

    /// A value parsed with `FromStr`.
    pub fn parse<T: FromStr + ToString + 'static>(
        &mut self,
        name: &str,
        default: T,
        help: &str,
    ) -> Result<T, SolverError> {
        let default_text = match (&default as &dyn std::any::Any).downcast_ref::<f64>() {
            Some(v) => compact_number(*v),
            None => default.to_string(),
        };
        let text = self.raw(name, &default_text, help);
        text.trim()
            .parse::<T>()
            .map_err(|_| self.invalid(name, &text, format!("not a valid {}", std::any::type_name::<T>())))
    }

    /// A finite f64 within `[min, max]`.
    pub fn f64_in(
        &mut self,
        name: &str,
        default: f64,
        min: f64,
        max: f64,
        help: &str,
    ) -> Result<f64, SolverError> {
        let text = self.raw(name, &compact_number(default), help);
        let value: f64 = text
            .trim()
            .parse()
            .map_err(|_| self.invalid(name, &text, "not a number"))?;
        if !value.is_finite() || value < min || value > max {
            return Err(self.invalid(name, value, format!("must be a finite number in [{min}, {max}]")));
        }
        Ok(value)
    }

    /// An optional finite f64: `None` unless given (listed with the default
    /// `absent`, recorded as used only when given).
    pub fn optional_f64(&mut self, name: &str, absent: &str, help: &str) -> Result<Option<f64>, SolverError> {
        let full = self.full_name(name);
        self.specs.push(OptionSpec {
            name: full.clone(),
            default: absent.to_string(),
            help: help.to_string(),
        });
        let Some(text) = self.given.get(&full).cloned() else {
            return Ok(None);
        };
        self.used.insert(full, text.clone());
        match text.trim().parse::<f64>() {
            Ok(value) if value.is_finite() => Ok(Some(value)),
            _ => Err(self.invalid(name, &text, "must be a finite number")),
        }
    }

    /// A whole number within `[min, max]`.
    pub fn usize_in(
        &mut self,
        name: &str,
        default: usize,
        min: usize,
        max: usize,
        help: &str,
    ) -> Result<usize, SolverError> {
        let value: usize = self.parse(name, default, help)?;
        if value < min || value > max {
            return Err(self.invalid(name, value, format!("must be a whole number in [{min}, {max}]")));
        }
        Ok(value)
    }

    /// One of a fixed set of words; returns the index into `choices` (the first is the default).
    pub fn choice(
        &mut self,
        name: &str,
        default: &str,
        choices: &[&str],
        help: &str,
    ) -> Result<usize, SolverError> {
        let help = format!("{help} ({})", choices.join("|"));
        let value = self.raw(name, default, &help);
        choices
            .iter()
            .position(|c| *c == value.trim())
            .ok_or_else(|| self.invalid(name, &value, format!("must be one of {}", choices.join(", "))))
    }

    /// Whether the user gave `name` explicitly.
    pub fn was_given(&self, name: &str) -> bool {
        self.given.contains_key(&self.full_name(name))
    }

    /// Options as used (defaults filled in); errors on any given option never read.
    pub fn finish(self) -> Result<OptionMap, SolverError> {
        if let Some(unknown) = self.given.keys().find(|k| !self.used.contains_key(*k)) {
            return Err(SolverError::UnknownOption {
                solver: self.solver.to_string(),
                option: unknown.clone(),
                known: self
                    .specs
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        Ok(self.used)
    }

    /// The options read so far, for listings.
    pub fn specs(&self) -> &[OptionSpec] {
        &self.specs
    }
}

/// A number as short as it reads back exactly: `1e-12` rather than `0.000000000001`.
pub fn compact_number(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Parse `name=value` strings into an [`OptionMap`]; a later value for the same name wins.
pub fn parse_assignments<S: AsRef<str>>(items: &[S]) -> Result<OptionMap, String> {
    let mut map = OptionMap::new();
    for item in items {
        let item = item.as_ref();
        let (name, value) = item
            .split_once('=')
            .ok_or_else(|| format!("option '{item}' is not of the form name=value"))?;
        let name = name.trim();
        if name.is_empty() {
            return Err(format!("option '{item}' has an empty name"));
        }
        map.insert(name.to_string(), value.trim().to_string());
    }
    Ok(map)
}
