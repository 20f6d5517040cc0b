//! Study files (`compare --study study.toml`, docs/compare.md): a grid of simulated
//! cases — robots × measurement kinds × pose counts × σ of the errors × noise levels —
//! and the trials, seed, start levels, solvers with options, calibration model and
//! report options shared by every case.
//!
//! The built-in studies (`--problem NAME`) are the study files `studies/NAME.toml`
//! shipped in the repository and compiled into the program ([`builtin_text`]).
//! Every key is checked: an unknown key, a wrong type or a bad value is one
//! `error:` line naming the file, the line and the key.

use crate::args::ModelArgs;
use crate::setup::RobotSource;
use mrrcal_problems::io::{line_of, InputError};
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::simulate::Noise;
use serde::Deserialize;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// The built-in studies: name and the text of `studies/NAME.toml`.
const BUILTIN: &[(&str, &str)] = &[
    ("mrr1", include_str!("../../studies/mrr1.toml")),
    ("mrr1-position", include_str!("../../studies/mrr1-position.toml")),
    ("mrr1-hard", include_str!("../../studies/mrr1-hard.toml")),
    (
        "mrr1-reconfigured",
        include_str!("../../studies/mrr1-reconfigured.toml"),
    ),
    ("arm6", include_str!("../../studies/arm6.toml")),
];

/// Names of the built-in studies.
pub fn builtin_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// The text of built-in study `name` (`studies/NAME.toml`), if there is one.
pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Default validation poses per trial.
pub const DEFAULT_VALIDATION_POSES: usize = 50;
/// Default trials of a study file.
pub const DEFAULT_TRIALS: usize = 20;

/// A robot of a study, with the label its cases are named by.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRobot {
    /// Where the robot comes from (paths resolved against the study file's directory).
    pub source: RobotSource,
    /// Short label (`mrr1`, `ur5` for `robots/ur5.urdf`).
    pub label: String,
}

/// A study file, read and checked; the grid axes have at least one value each.
#[derive(Debug, Clone)]
pub struct StudyDefinition {
    /// Study name (the report's title).
    pub name: String,
    /// One sentence on what the study is for.
    pub description: String,
    /// Robots.
    pub robots: Vec<StudyRobot>,
    /// Measurement kinds.
    pub kinds: Vec<MeasurementKind>,
    /// Identification poses per trial.
    pub poses: Vec<usize>,
    /// σ of the true errors (m, rad).
    pub error_sigma: Vec<f64>,
    /// Measurement noise levels.
    pub noise: Vec<Noise>,
    /// Validation poses per trial.
    pub validation_poses: usize,
    /// Trials per case.
    pub trials: usize,
    /// Master seed.
    pub seed: u64,
    /// Start-perturbation levels.
    pub start_perturbation: Vec<f64>,
    /// Solver entries `NAME[:opt=v…]`.
    pub solvers: Vec<String>,
    /// Options for every entry of a back end, `SOLVER.NAME=VALUE`.
    pub options: Vec<String>,
    /// The calibration model, as the command line's model flags.
    pub model: ModelArgs,
    /// Whether the report also writes every run's history.
    pub history: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct FileSchema {
    name: Spanned<String>,
    #[serde(default)]
    description: Option<Spanned<String>>,
    robots: Spanned<Vec<Spanned<toml::Value>>>,
    kinds: Spanned<Vec<Spanned<String>>>,
    poses: Spanned<Vec<Spanned<i64>>>,
    error_sigma: Spanned<Vec<Spanned<f64>>>,
    noise: Spanned<Vec<Spanned<toml::Value>>>,
    validation_poses: Option<Spanned<i64>>,
    trials: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
    start_perturbation: Option<Spanned<Vec<Spanned<f64>>>>,
    solvers: Spanned<Vec<Spanned<String>>>,
    options: Option<toml::Table>,
    model: Option<Spanned<ModelSchema>>,
    report: Option<Spanned<ReportSchema>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct ModelSchema {
    model: Option<String>,
    frame: Option<String>,
    tool: Option<String>,
    #[serde(default)]
    fix: Vec<String>,
    #[serde(default)]
    free: Vec<String>,
    w1: Option<f64>,
    w2: Option<f64>,
    sigma_pos: Option<String>,
    sigma_rot: Option<String>,
    unseen: Option<String>,
    three_point: Option<String>,
    loss: Option<String>,
    loss_scale: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct ReportSchema {
    #[serde(default)]
    history: bool,
}

struct Reader<'a> {
    text: &'a str,
    file: &'a str,
}

impl Reader<'_> {
    fn error(&self, span: Range<usize>, key: &str, message: impl Into<String>) -> InputError {
        InputError::at(self.file, line_of(self.text, span.start), Some(key), message)
    }

    /// An error in `[options]` (the TOML reader gives tables no position): at the
    /// line of its `[options…]` header or `options` key.
    fn at_options(&self, key: &str, message: impl Into<String>) -> InputError {
        let line = self
            .text
            .lines()
            .position(|l| {
                let l = l.trim_start();
                l.starts_with("[options") || l.starts_with("options")
            })
            .map_or(1, |i| i + 1);
        InputError::at(self.file, line, Some(key), message)
    }

    /// A list that must not be empty.
    fn non_empty<'v, T>(&self, list: &'v Spanned<Vec<T>>, key: &str) -> Result<&'v [T], InputError> {
        if list.get_ref().is_empty() {
            return Err(self.error(list.span(), key, "needs at least one value"));
        }
        Ok(list.get_ref())
    }

    fn count(&self, v: &Spanned<i64>, key: &str, min: usize, max: usize) -> Result<usize, InputError> {
        usize::try_from(*v.get_ref())
            .ok()
            .filter(|n| (min..=max).contains(n))
            .ok_or_else(|| self.error(v.span(), key, format!("{} is not in [{min}, {max}]", v.get_ref())))
    }

    fn non_negative(&self, v: &Spanned<f64>, key: &str) -> Result<f64, InputError> {
        let x = *v.get_ref();
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(self.error(v.span(), key, format!("{x} must be a finite number >= 0")))
        }
    }

    fn robot(&self, v: &Spanned<toml::Value>, dir: &Path) -> Result<StudyRobot, InputError> {
        let resolve = |p: &str| dir.join(p).display().to_string();
        let stem = |p: &str| {
            Path::new(p)
                .file_stem()
                .map_or_else(|| p.to_string(), |s| s.to_string_lossy().into_owned())
        };
        let bad = |m: &str| self.error(v.span(), "robots", m);
        match v.get_ref() {
            toml::Value::String(name) if name.ends_with(".toml") => Ok(StudyRobot {
                source: RobotSource::Named(resolve(name)),
                label: stem(name),
            }),
            toml::Value::String(name) => Ok(StudyRobot {
                source: RobotSource::Named(name.clone()),
                label: name.clone(),
            }),
            toml::Value::Table(t) => {
                let text = |key: &str| -> Result<Option<String>, InputError> {
                    match t.get(key) {
                        None => Ok(None),
                        Some(toml::Value::String(s)) => Ok(Some(s.clone())),
                        Some(_) => Err(bad(&format!("`{key}` must be a string"))),
                    }
                };
                if let Some(key) = t.keys().find(|k| !["urdf", "base", "tip", "label"].contains(&k.as_str())) {
                    return Err(bad(&format!(
                        "unknown key `{key}` of a URDF robot (urdf, base, tip, label)"
                    )));
                }
                let file = text("urdf")?.ok_or_else(|| bad("a robot table needs `urdf = \"FILE\"`"))?;
                Ok(StudyRobot {
                    label: text("label")?.unwrap_or_else(|| stem(&file)),
                    source: RobotSource::Urdf {
                        file: resolve(&file),
                        base: text("base")?,
                        tip: text("tip")?,
                    },
                })
            }
            _ => Err(bad(
                "an entry is a built-in name, a robot TOML path or { urdf = \"FILE\", base = \"LINK\", tip = \"LINK\" }",
            )),
        }
    }

    fn noise(&self, v: &Spanned<toml::Value>) -> Result<Noise, InputError> {
        let number = |x: &toml::Value| match x {
            toml::Value::Float(f) => Some(*f),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        let levels: Option<Vec<f64>> = match v.get_ref() {
            toml::Value::Array(a) => a.iter().map(number).collect(),
            x => number(x).map(|n| vec![n, n]),
        };
        match levels.as_deref() {
            Some(&[p, r]) if p.is_finite() && r.is_finite() && p >= 0.0 && r >= 0.0 => Ok(Noise {
                position: p,
                rotation: r,
            }),
            _ => Err(self.error(
                v.span(),
                "noise",
                "an entry is σ (m and rad) or [σ_position, σ_rotation], finite and >= 0",
            )),
        }
    }

    /// `[options]`: nested tables flattened to `SOLVER.NAME=VALUE`.
    fn options(&self, table: &toml::Table) -> Result<Vec<String>, InputError> {
        fn flatten(prefix: &str, t: &toml::Table, out: &mut Vec<(String, Option<String>)>) {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match v {
                    toml::Value::Table(inner) => flatten(&key, inner, out),
                    toml::Value::String(s) => out.push((key, Some(s.clone()))),
                    toml::Value::Integer(i) => out.push((key, Some(i.to_string()))),
                    toml::Value::Float(f) => out.push((key, Some(f.to_string()))),
                    toml::Value::Boolean(b) => out.push((key, Some(b.to_string()))),
                    _ => out.push((key, None)),
                }
            }
        }
        let mut flat = Vec::new();
        flatten("", table, &mut flat);
        flat.into_iter()
            .map(|(key, value)| {
                let field = format!("options.{key}");
                match value {
                    None => Err(self.at_options(&field, "must be a string, number or boolean")),
                    Some(_) if !key.contains('.') => Err(self.at_options(
                        &field,
                        "options go under their back end: [options.SOLVER] NAME = VALUE",
                    )),
                    Some(v) => Ok(format!("{key}={v}")),
                }
            })
            .collect()
    }
}

/// Read study file `text`; `file` names it in messages and relative robot paths are
/// resolved against `dir`.
pub fn parse(text: &str, file: &str, dir: &Path) -> Result<StudyDefinition, InputError> {
    let parsed: FileSchema = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
        let message = e.message().lines().map(str::trim).collect::<Vec<_>>().join("; ");
        InputError::at(file, line, None, message)
    })?;
    let r = Reader { text, file };
    let robots = r
        .non_empty(&parsed.robots, "robots")?
        .iter()
        .map(|v| r.robot(v, dir))
        .collect::<Result<Vec<_>, _>>()?;
    let kinds = r
        .non_empty(&parsed.kinds, "kinds")?
        .iter()
        .map(|k| {
            MeasurementKind::parse(k.get_ref()).ok_or_else(|| {
                r.error(
                    k.span(),
                    "kinds",
                    format!("'{}' is not one of {}", k.get_ref(), MeasurementKind::NAMES),
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let poses = r
        .non_empty(&parsed.poses, "poses")?
        .iter()
        .map(|p| r.count(p, "poses", 1, crate::commands::MAX_POSES))
        .collect::<Result<Vec<_>, _>>()?;
    let error_sigma = r
        .non_empty(&parsed.error_sigma, "error-sigma")?
        .iter()
        .map(|s| r.non_negative(s, "error-sigma"))
        .collect::<Result<Vec<_>, _>>()?;
    let noise = r
        .non_empty(&parsed.noise, "noise")?
        .iter()
        .map(|n| r.noise(n))
        .collect::<Result<Vec<_>, _>>()?;
    let start_perturbation = match &parsed.start_perturbation {
        None => vec![0.0],
        Some(list) => r
            .non_empty(list, "start-perturbation")?
            .iter()
            .map(|s| r.non_negative(s, "start-perturbation"))
            .collect::<Result<Vec<_>, _>>()?,
    };
    let solvers: Vec<String> = r
        .non_empty(&parsed.solvers, "solvers")?
        .iter()
        .map(|s| s.get_ref().clone())
        .collect();
    // The solver entries are checked by their back ends here, so that a bad entry
    // names the file's line (the command line's checks name the flag).
    let options = match &parsed.options {
        None => Vec::new(),
        Some(t) => r.options(t)?,
    };
    for s in parsed.solvers.get_ref() {
        crate::compare::solvers::resolve(std::slice::from_ref(s.get_ref()), &[], &[])
            .map_err(|e| r.error(s.span(), "solvers", e.to_string()))?;
    }
    if parsed.options.is_some() {
        crate::compare::solvers::resolve(&solvers, &options, &[])
            .map_err(|e| r.at_options("options", e.to_string()))?;
    }
    let (model, history) = (
        parsed.model.as_ref().map(|m| {
            let m = m.get_ref();
            ModelArgs {
                model: m.model.clone(),
                frame: m.frame.clone(),
                tool: m.tool.clone(),
                fix: m.fix.clone(),
                free: m.free.clone(),
                w1: m.w1,
                w2: m.w2,
                sigma_pos: m.sigma_pos.clone(),
                sigma_rot: m.sigma_rot.clone(),
                unseen: m.unseen.clone(),
                three_point: m.three_point.clone(),
                loss: m.loss.clone(),
                loss_scale: m.loss_scale,
                ..ModelArgs::default()
            }
        }),
        parsed.report.as_ref().is_some_and(|t| t.get_ref().history),
    );
    let model = model.unwrap_or_default();
    if let Some(m) = &parsed.model {
        model
            .spec(crate::args::Defaults::STUDY)
            .map_err(|e| r.error(m.span(), "model", e.to_string()))?;
    }
    let seed = match &parsed.seed {
        None => 1,
        Some(s) => u64::try_from(*s.get_ref())
            .map_err(|_| r.error(s.span(), "seed", format!("{} must be >= 0", s.get_ref())))?,
    };
    Ok(StudyDefinition {
        name: parsed.name.get_ref().clone(),
        description: parsed
            .description
            .as_ref()
            .map(|d| d.get_ref().clone())
            .unwrap_or_default(),
        robots,
        kinds,
        poses,
        error_sigma,
        noise,
        validation_poses: parsed
            .validation_poses
            .as_ref()
            .map(|v| r.count(v, "validation-poses", 1, crate::commands::MAX_POSES))
            .transpose()?
            .unwrap_or(DEFAULT_VALIDATION_POSES),
        trials: parsed
            .trials
            .as_ref()
            .map(|v| r.count(v, "trials", 1, crate::commands::MAX_TRIALS))
            .transpose()?
            .unwrap_or(DEFAULT_TRIALS),
        seed,
        start_perturbation,
        solvers,
        options,
        model,
        history,
    })
}

/// One cell of a study's grid: indices into the axes of a [`StudyDefinition`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Case {
    /// Robot index.
    pub robot: usize,
    /// Kind index.
    pub kind: usize,
    /// Pose-count index.
    pub poses: usize,
    /// Error-σ index.
    pub error_sigma: usize,
    /// Noise index.
    pub noise: usize,
}

impl StudyDefinition {
    /// Every case of the grid, robots outermost, noise innermost.
    pub fn cases(&self) -> Vec<Case> {
        let mut out = Vec::new();
        for robot in 0..self.robots.len() {
            for kind in 0..self.kinds.len() {
                for poses in 0..self.poses.len() {
                    for error_sigma in 0..self.error_sigma.len() {
                        for noise in 0..self.noise.len() {
                            out.push(Case {
                                robot,
                                kind,
                                poses,
                                error_sigma,
                                noise,
                            });
                        }
                    }
                }
            }
        }
        out
    }

    /// The label of case `c`: the value of every axis with more than one value
    /// (`ur5-position-n1e-4`); empty for a one-case study.
    pub fn case_label(&self, c: &Case) -> String {
        let mut parts = Vec::new();
        if self.robots.len() > 1 {
            parts.push(self.robots[c.robot].label.clone());
        }
        if self.kinds.len() > 1 {
            parts.push(self.kinds[c.kind].as_str().to_string());
        }
        if self.poses.len() > 1 {
            parts.push(format!("{}poses", self.poses[c.poses]));
        }
        if self.error_sigma.len() > 1 {
            parts.push(format!("e{:e}", self.error_sigma[c.error_sigma]));
        }
        if self.noise.len() > 1 {
            let n = self.noise[c.noise];
            parts.push(if n.position == n.rotation {
                format!("n{:e}", n.position)
            } else {
                format!("n{:e}-{:e}", n.position, n.rotation)
            });
        }
        parts.join("-")
    }
}
