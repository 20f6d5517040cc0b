//! `mrrcal design`: choose the postures to measure before anyone measures
//! (docs/design.md). The candidates (random joint values within the limits, pairs of
//! them for the distance kind, or a user's file of reachable postures; optionally
//! only those whose nominal tool tip lies in the tracker's box) become a dataset of
//! their kind with the nominal model's own observations, so that the setup layer
//! ([`prepare_problem`]) makes the same model as `calibrate` would, with the unseen
//! parameters fixed; each candidate's rows of the analytic Jacobian at x = 0, divided
//! by their noise σ, are its information block, and [`mrrcal_solvers::design`] picks
//! K of them (greedy, then Fedorov exchange; for D, the convex relaxation as a
//! cross-check, the better set kept). The report gives per K the criterion, κ and
//! O1–O4 of [`analyze`], and predicts the RMS position error of the calibrated model
//! on random validation postures from the Cramér–Rao bound (`crate::analysis`,
//! module doc): RMS = √((1/N) Σₖ trace(Jₖ M⁻¹ Jₖᵀ)).

use crate::analysis::row_noise;
use crate::args::{parse_angle, parse_length, Defaults, ModelArgs, RobotArgs};
use crate::commands::{count_in, MAX_POSES};
use crate::error::CliError;
use crate::inputs::read_text;
use crate::output::Outputs;
use crate::report::plots;
use crate::setup::{prepare_problem, ModelSpec, SetupRecord};
use clap::Args;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::io::format_number;
use mrrcal_problems::joint::VariableKind;
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use mrrcal_problems::robot::Robot;
use mrrcal_problems::simulate::{check_limits, random_joint_values};
use mrrcal_solvers::design::relaxation::Relaxation;
use mrrcal_solvers::design::{Candidates, Criterion, Design};
use mrrcal_solvers::identifiability::{analyze, Observability, DEFAULT_RANK_TOLERANCE};
use mrrcal_solvers::problem::{Jacobian, Matrix, Residuals, Vector};
use nalgebra::{Cholesky, Vector3};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Random validation postures of the predicted RMS.
pub const VALIDATION_POSTURES: usize = 500;
/// Random sets per K that the report's random column is the median of.
pub const RANDOM_SETS: usize = 20;
/// Default noise σ of a measured coordinate (m) and rotation (rad), as `analyze`.
pub const DEFAULT_SIGMA: f64 = 1e-5;

/// Arguments of `design`.
#[derive(Args, Debug)]
pub struct DesignArgs {
    /// The robot.
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Measurement kind: position | pose | three-point | distance | relative-pose (for the
    /// last two, candidates are pairs of postures, columns a_q1..a_qK,b_q1..b_qK).
    #[arg(long, default_value = "position")]
    pub kind: String,
    /// Random candidate postures, uniform within the joint limits.
    #[arg(long, default_value_t = 5000, conflicts_with = "candidates_file")]
    pub candidates: usize,
    /// Candidate postures from a CSV file with columns q1..qK, for the distance and
    /// relative-pose kinds a_q1..a_qK,b_q1..b_qK (angles in degrees, slides in metres; other columns ignored).
    #[arg(long, value_name = "FILE")]
    pub candidates_file: Option<String>,
    /// The tracker's visible volume: keep only the candidates whose nominal tool tip (both
    /// tips of a distance pair) lies in the box xmin,xmax,ymin,ymax,zmin,zmax (m or with
    /// the unit mm; the robot file's base frame).
    #[arg(long, value_name = "XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX")]
    pub tool_box: Option<String>,
    /// Postures to choose.
    #[arg(long, default_value_t = 20)]
    pub poses: usize,
    /// Criterion: d (log det), a (trace of the inverse), e (smallest eigenvalue), i (the
    /// predicted mean square position error on the validation postures).
    #[arg(long, default_value = "d")]
    pub criterion: String,
    /// Random seed (candidates, validation postures, random sets).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The measurement plan (CSV, joint columns only).
    #[arg(long, required_unless_present = "evaluate")]
    pub out: Option<PathBuf>,
    /// The report (Markdown): criterion, κ, O1–O4 and predicted RMS against K, with the
    /// plot of the predicted RMS beside it (same name, `.svg`).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Say how many postures reach this predicted RMS position error (e.g. 0.1mm).
    #[arg(long)]
    pub target: Option<String>,
    /// Print the numbers of the given plan (a CSV of joint columns, as `--out` writes it)
    /// instead of designing one: the same as the report's, for its size.
    #[arg(long, value_name = "PLAN")]
    pub evaluate: Option<String>,
    /// The calibration model (--sigma-pos and --sigma-rot are also the noise of the
    /// Cramér–Rao bound; default 1e-5 m and 1e-5 rad).
    #[command(flatten)]
    pub model: ModelArgs,
}

/// The design problem: the model on the candidates, and their information blocks.
#[derive(Debug, Clone)]
pub struct DesignModel {
    /// The calibration problem on the candidates (dummy observations).
    pub problem: CalibrationProblem,
    /// What the setup decided.
    pub setup: SetupRecord,
    /// Each candidate's Jacobian rows divided by their noise σ.
    pub candidates: Candidates,
}

/// A dataset of `kind` at the candidate `postures` whose observations are those of
/// `robot` itself (the residual is zero at x = 0; the Jacobian is what matters). A
/// distance candidate is a pair, its posture the two configurations' joint values one
/// after the other (a then b, 2K values), its distance the nominal one; a three-point
/// candidate observes the robot's `[target]` (none: the calibration problem refuses it).
pub fn nominal_dataset(robot: &Robot, kind: MeasurementKind, postures: &[Vec<f64>], name: &str) -> Dataset {
    let chain = Chain::new(robot);
    let k = robot.num_joint_variables();
    let target = robot.target.as_ref().map_or([Vector3::zeros(); 3], |t| t.points);
    Dataset {
        kind,
        name: name.into(),
        measurements: postures
            .iter()
            .enumerate()
            .map(|(i, q)| {
                let tip = chain.tip(&q[..k.min(q.len())]);
                let (q, observation) = match kind {
                    MeasurementKind::Pose => (
                        q.clone(),
                        Observation::Pose {
                            position: tip.position,
                            rotation: tip.rotation,
                        },
                    ),
                    MeasurementKind::Position => (q.clone(), Observation::Position(tip.position)),
                    MeasurementKind::ThreePoint => (
                        q.clone(),
                        Observation::ThreePoint(target.map(|t| tip.position + tip.rotation * t)),
                    ),
                    MeasurementKind::Distance => {
                        let (a, b) = q.split_at(k.min(q.len()));
                        (
                            a.to_vec(),
                            Observation::Distance {
                                q_b: b.to_vec(),
                                distance: (tip.position - chain.tip(b).position).norm(),
                            },
                        )
                    }
                    MeasurementKind::RelativePose => {
                        let (a, b) = q.split_at(k.min(q.len()));
                        let relative = chain.tip(b).in_frame_of(&tip);
                        (
                            a.to_vec(),
                            Observation::RelativePose {
                                q_b: b.to_vec(),
                                position: relative.position,
                                rotation: relative.rotation,
                            },
                        )
                    }
                };
                Measurement {
                    line: i + 2,
                    q,
                    observation,
                    sigma: None,
                }
            })
            .collect(),
    }
}

/// The joint columns of a plan or candidates file: `q1..qK`, or for the paired kinds
/// (distance, relative-pose) `a_q1..a_qK,b_q1..b_qK` (docs/measurements.md).
pub fn joint_columns(robot: &Robot, kind: MeasurementKind) -> Vec<String> {
    let k = robot.num_joint_variables();
    let prefixes: &[&str] = if kind.is_paired() { &["a_", "b_"] } else { &[""] };
    prefixes
        .iter()
        .flat_map(|prefix| (1..=k).map(move |i| format!("{prefix}q{i}")))
        .collect()
}

/// The nominal tool positions a candidate puts in front of the tracker: the tip at
/// the posture (both tips of a distance pair), by `robot`'s forward kinematics.
pub fn candidate_tips(robot: &Robot, posture: &[f64]) -> Vec<Vector3<f64>> {
    let chain = Chain::new(robot);
    posture
        .chunks(robot.num_joint_variables().max(1))
        .map(|q| chain.tip(q).position)
        .collect()
}

/// The model of `spec` on the candidate `postures` (the setup layer, unseen fixed as
/// `spec` says) and the candidates' information blocks for noise σ_pos (m), σ_rot (rad).
pub fn design_model(
    robot: Robot,
    kind: MeasurementKind,
    postures: &[Vec<f64>],
    spec: &ModelSpec,
    sigma_pos: f64,
    sigma_rot: f64,
) -> Result<DesignModel, CliError> {
    let data = nominal_dataset(&robot, kind, postures, "candidates");
    let (problem, setup) = prepare_problem(robot, &data, spec)?;
    let n = problem.num_params();
    let jacobian = problem
        .jacobian(&Vector::zeros(n))
        .map_err(|e| CliError::Usage(format!("the candidates' Jacobian: {e}")))?;
    let sigma = row_noise(&problem, sigma_pos, sigma_rot);
    let rows = problem.rows_per_measurement();
    let blocks = (0..postures.len())
        .map(|i| Matrix::from_fn(rows, n, |r, c| jacobian[(i * rows + r, c)] / sigma[i * rows + r]))
        .collect();
    let candidates = Candidates::new(blocks).map_err(CliError::Usage)?;
    Ok(DesignModel {
        problem,
        setup,
        candidates,
    })
}

/// `model` with the I-criterion weight C = J_val/√N of the validation position rows
/// `validation` (3 per point): trace(C M⁻¹ Cᵀ) is then the predicted mean square
/// position error ([`predicted_rms_position`] squared).
pub fn with_validation_weight(model: DesignModel, validation: &Matrix) -> Result<DesignModel, CliError> {
    let points = (validation.nrows() / 3).max(1) as f64;
    Ok(DesignModel {
        candidates: model
            .candidates
            .with_weight(&(validation / points.sqrt()))
            .map_err(CliError::Usage)?,
        ..model
    })
}

/// The unweighted position rows (3 per posture) of `problem`'s model at `postures`.
pub fn position_jacobian(problem: &CalibrationProblem, postures: &[Vec<f64>]) -> Result<Matrix, CliError> {
    let data = nominal_dataset(problem.robot(), MeasurementKind::Position, postures, "validation");
    let p = CalibrationProblem::new(
        problem.robot().clone(),
        problem.layout().clone(),
        data,
        Weights::default(),
    )
    .map_err(CliError::Usage)?
    .with_gravity(*problem.gravity());
    p.jacobian(&Vector::zeros(p.num_params()))
        .map_err(|e| CliError::Usage(format!("the validation Jacobian: {e}")))
}

/// Predicted RMS position error of the calibrated model at the points of `validation`
/// (3 rows each): √((1/N) Σₖ trace(Jₖ M⁻¹ Jₖᵀ)) = √(‖J L⁻ᵀ‖²_F / N), M = LLᵀ; `None`
/// when M is singular.
pub fn predicted_rms_position(information: &Matrix, validation: &Matrix) -> Option<f64> {
    let l = Cholesky::new(information.clone())?.unpack();
    let x = l.solve_lower_triangular(&validation.transpose())?;
    Some((x.norm_squared() / (validation.nrows() / 3) as f64).sqrt())
}

/// An axis-aligned box [min, max] per coordinate (m): the tracker's visible volume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolBox {
    /// Lower corner.
    pub min: Vector3<f64>,
    /// Upper corner.
    pub max: Vector3<f64>,
}

impl ToolBox {
    /// Parse `xmin,xmax,ymin,ymax,zmin,zmax`: metres, or with the unit `mm` or `m`;
    /// each min < max.
    pub fn parse(text: &str) -> Result<Self, CliError> {
        let coordinate = |v: &str| {
            let v = v.trim();
            let (number, scale) = match (v.strip_suffix("mm"), v.strip_suffix('m')) {
                (Some(n), _) => (n, 1e-3),
                (None, Some(n)) => (n, 1.0),
                (None, None) => (v, 1.0),
            };
            match number.trim().parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x * scale),
                _ => Err(CliError::Usage(format!(
                    "--tool-box: '{v}' is not a coordinate such as -0.5, 0.2m or 150mm"
                ))),
            }
        };
        let values = text.split(',').map(coordinate).collect::<Result<Vec<_>, _>>()?;
        let [x0, x1, y0, y1, z0, z1] = values[..] else {
            return Err(CliError::Usage(format!(
                "--tool-box: '{text}' has {} values, not the six xmin,xmax,ymin,ymax,zmin,zmax",
                values.len()
            )));
        };
        let b = ToolBox {
            min: Vector3::new(x0, y0, z0),
            max: Vector3::new(x1, y1, z1),
        };
        if let Some(axis) = (0..3).find(|&a| b.min[a] >= b.max[a]) {
            return Err(CliError::Usage(format!(
                "--tool-box: the {} range [{}, {}] is empty (min must be below max)",
                ["x", "y", "z"][axis],
                b.min[axis],
                b.max[axis]
            )));
        }
        Ok(b)
    }

    /// Whether `p` lies in the box (boundary included).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|a| self.min[a] <= p[a] && p[a] <= self.max[a])
    }

    /// The candidates whose every tip ([`candidate_tips`] of `robot`) lies in the box;
    /// an error when none does.
    pub fn filter(&self, robot: &Robot, candidates: Vec<Vec<f64>>) -> Result<Vec<Vec<f64>>, CliError> {
        let total = candidates.len();
        let kept: Vec<Vec<f64>> = candidates
            .into_iter()
            .filter(|q| candidate_tips(robot, q).iter().all(|p| self.contains(p)))
            .collect();
        if kept.is_empty() {
            return Err(CliError::Usage(format!(
                "--tool-box: none of the {total} candidates puts the tool inside \
                 x [{}, {}], y [{}, {}], z [{}, {}] m",
                self.min.x, self.max.x, self.min.y, self.max.y, self.min.z, self.max.z
            )));
        }
        Ok(kept)
    }
}

/// `count` postures uniform within the limits of `robot`.
pub fn random_postures(robot: &Robot, count: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    (0..count).map(|_| random_joint_values(robot, rng)).collect()
}

/// `count` random candidates of `kind`: postures, or for the paired kinds pairs of
/// postures (each uniform within the limits), concatenated as [`nominal_dataset`] reads them.
pub fn random_candidates(
    robot: &Robot,
    kind: MeasurementKind,
    count: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    let per = if kind.is_paired() { 2 } else { 1 };
    (0..count)
        .map(|_| (0..per).flat_map(|_| random_joint_values(robot, rng)).collect())
        .collect()
}

/// A short visiting order of `postures`: nearest neighbour (Euclidean in joint
/// space, as given) from the posture nearest the zero posture; ties to the lowest index.
pub fn visiting_order(postures: &[Vec<f64>]) -> Vec<usize> {
    let distance = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>();
    let mut left: Vec<usize> = (0..postures.len()).collect();
    let mut order = Vec::with_capacity(postures.len());
    let mut at = vec![0.0; postures.first().map_or(0, |q| q.len())];
    while !left.is_empty() {
        let (k, _) = left
            .iter()
            .enumerate()
            .map(|(k, &i)| (k, distance(&at, &postures[i])))
            .fold((0, f64::INFINITY), |best, c| if c.1 < best.1 { c } else { best });
        let i = left.remove(k);
        at = postures[i].clone();
        order.push(i);
    }
    order
}

/// The postures in the file's units (docs/measurements.md: angles in degrees, slides in
/// metres), each configuration of a distance pair alike.
fn external(robot: &Robot, q: &[f64]) -> Vec<f64> {
    q.iter()
        .zip(robot.variable_kinds().into_iter().cycle())
        .map(|(v, kind)| match kind {
            VariableKind::Angle => v.to_degrees(),
            VariableKind::Length => *v,
        })
        .collect()
}

/// Read postures (a plan, `simulate --at`): [`read_candidates`] of the position kind,
/// columns q1..qK.
pub fn read_postures(path: &str, robot: &Robot) -> Result<Vec<Vec<f64>>, CliError> {
    read_candidates(path, robot, MeasurementKind::Position)
}

/// Read candidates of `kind`: a CSV with a header naming the [`joint_columns`] (other
/// columns ignored), angles in degrees. Errors name the file, line and column.
pub fn read_candidates(path: &str, robot: &Robot, kind: MeasurementKind) -> Result<Vec<Vec<f64>>, CliError> {
    let text = read_text(path)?;
    let bad = |line: usize, what: String| CliError::Usage(format!("{path}: line {line}: {what}"));
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or_else(|| bad(1, "no header row".into()))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let k = robot.num_joint_variables();
    let columns = joint_columns(robot, kind)
        .iter()
        .map(|name| {
            names.iter().position(|n| n == name).ok_or_else(|| {
                bad(
                    1,
                    format!(
                        "no column {name} (the robot has {k} joint variables; {} candidates)",
                        kind.as_str()
                    ),
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let kinds = robot.variable_kinds();
    let mut postures = Vec::new();
    for (index, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(bad(
                index + 1,
                format!("{} fields, the header has {}", fields.len(), names.len()),
            ));
        }
        let q = columns
            .iter()
            .zip(kinds.iter().cycle())
            .map(|(&c, kind)| match fields[c].parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(match kind {
                    VariableKind::Angle => v.to_radians(),
                    VariableKind::Length => v,
                }),
                _ => Err(bad(
                    index + 1,
                    format!("column {}: '{}' is not a finite number", names[c], fields[c]),
                )),
            })
            .collect::<Result<Vec<_>, _>>()?;
        postures.push(q);
    }
    if postures.is_empty() {
        return Err(bad(1, "no postures after the header".into()));
    }
    Ok(postures)
}

/// The numbers of a set of postures: a row of the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetNumbers {
    /// The criterion value (`None`: singular information).
    pub criterion: Option<f64>,
    /// Condition number κ of the column-scaled, noise-weighted J (as `mrrcal analyze`).
    pub condition: f64,
    /// The observability indices O1–O4 of the same J
    /// ([`mrrcal_solvers::identifiability`]).
    pub observability: Observability,
    /// Predicted RMS position error on the validation postures (m).
    pub rms: Option<f64>,
}

/// The numbers of the candidate set `chosen`: the criterion, κ and O1–O4 of the
/// identifiability analysis ([`analyze`]) of its stacked blocks, and the predicted RMS.
pub fn numbers(
    model: &DesignModel,
    criterion: Criterion,
    chosen: &[usize],
    validation: &Matrix,
) -> SetNumbers {
    let c = &model.candidates;
    let rows: usize = chosen.iter().map(|&i| c.block(i).nrows()).sum();
    let mut stacked = Matrix::zeros(rows, c.params());
    let mut at = 0;
    for &i in chosen {
        let b = c.block(i);
        stacked.rows_mut(at, b.nrows()).copy_from(b);
        at += b.nrows();
    }
    let names: Vec<String> = model.problem.parameters().into_iter().map(|p| p.name).collect();
    let id = analyze(&stacked, &names, DEFAULT_RANK_TOLERANCE);
    let full = id.rank == c.params();
    let m = c.information(chosen);
    SetNumbers {
        criterion: c.value(criterion, chosen),
        condition: if full { id.condition_number } else { f64::INFINITY },
        observability: id.observability,
        rms: predicted_rms_position(&m, validation),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The median numbers of [`RANDOM_SETS`] random sets of `k` of the first `pool`
/// candidates, each number's median apart (an unset criterion or RMS counts as +∞ or
/// −∞, whichever is worse).
pub fn random_numbers(
    model: &DesignModel,
    criterion: Criterion,
    (k, pool): (usize, usize),
    validation: &Matrix,
    rng: &mut ChaCha8Rng,
) -> SetNumbers {
    let worst = if matches!(criterion, Criterion::A | Criterion::I) {
        f64::INFINITY
    } else {
        f64::NEG_INFINITY
    };
    let all: Vec<SetNumbers> = (0..RANDOM_SETS)
        .map(|_| {
            numbers(
                model,
                criterion,
                &sample(rng, pool, k.min(pool)).into_vec(),
                validation,
            )
        })
        .collect();
    let finite = |x: f64| x.is_finite().then_some(x);
    let of = |f: fn(&SetNumbers) -> f64| median(all.iter().map(f).collect());
    SetNumbers {
        criterion: finite(median(all.iter().map(|s| s.criterion.unwrap_or(worst)).collect())),
        condition: of(|s| s.condition),
        observability: Observability {
            o1: of(|s| s.observability.o1),
            o2: of(|s| s.observability.o2),
            o3: of(|s| s.observability.o3),
            o4: of(|s| s.observability.o4),
        },
        rms: finite(of(|s| s.rms.unwrap_or(f64::INFINITY))),
    }
}

/// A row of the per-K table: the designed set of K and the median random set of K.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerK {
    /// Number of postures K.
    pub k: usize,
    /// The designed set's numbers.
    pub designed: SetNumbers,
    /// The median of the random sets' numbers.
    pub random: SetNumbers,
}

/// The per-K table: for each K of `ks` the design (greedy + exchange; for the largest
/// K, the `plan`) and the median random set.
pub fn per_k(
    model: &DesignModel,
    criterion: Criterion,
    ks: std::ops::RangeInclusive<usize>,
    plan: &[usize],
    validation: &Matrix,
    rng: &mut ChaCha8Rng,
) -> Vec<PerK> {
    ks.map(|k| {
        let chosen = if k == plan.len() {
            plan.to_vec()
        } else {
            model.candidates.design(criterion, k).chosen
        };
        PerK {
            k,
            designed: numbers(model, criterion, &chosen, validation),
            random: random_numbers(model, criterion, (k, model.candidates.len()), validation, rng),
        }
    })
    .collect()
}

/// The smallest K of `rows` whose designed and whose random predicted RMS reach
/// `target` (m).
pub fn poses_for_target(rows: &[PerK], target: f64) -> (Option<usize>, Option<usize>) {
    let first = |f: fn(&PerK) -> Option<f64>| {
        rows.iter()
            .find(|r| f(r).is_some_and(|rms| rms <= target))
            .map(|r| r.k)
    };
    (first(|r| r.designed.rms), first(|r| r.random.rms))
}

fn num(x: Option<f64>) -> String {
    x.filter(|v| v.is_finite())
        .map_or("—".into(), |v| format!("{v:.4e}"))
}

/// The sentence of `--target`: how many postures reach it, designed and random; for
/// `--evaluate` (one row, the plan's), whether the plan and random sets of its size do.
fn target_sentence(rows: &[PerK], target: f64, evaluate: bool) -> String {
    let last = rows.last().map_or(0, |r| r.k);
    let (designed, random) = poses_for_target(rows, target);
    let say = |k: Option<usize>| match (evaluate, k) {
        (true, Some(_)) => "reached".to_string(),
        (true, None) => "not reached".to_string(),
        (false, Some(k)) => format!("K = {k}"),
        (false, None) => format!("not reached with K ≤ {last} (raise --poses)"),
    };
    let what = if evaluate { "the plan" } else { "designed" };
    format!(
        "predicted RMS position error ≤ {target:e} m: {what} {}, random (median) {}",
        say(designed),
        say(random)
    )
}

/// The table's header and one line per row (Markdown).
fn table(rows: &[PerK]) -> String {
    let mut out = String::from(
        "| K | criterion | κ | O1 | O2 | O3 | O4 | predicted RMS (m) | random criterion | random κ | random predicted RMS (m) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let (d, x) = (&r.designed, &r.random);
        let o = &d.observability;
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.k,
            num(d.criterion),
            num(Some(d.condition)),
            num(Some(o.o1)),
            num(Some(o.o2)),
            num(Some(o.o3)),
            num(Some(o.o4)),
            num(d.rms),
            num(x.criterion),
            num(Some(x.condition)),
            num(x.rms)
        );
    }
    out
}

/// Random K-subsets the D exchange also starts from in [`plan`], beside greedy and
/// the relaxation's rounding: the exchange ends at a local optimum of single swaps,
/// and other starts reach other ones (validation/figaroh-design/README.md). D only:
/// its exchange by leverages is cheap; the others' exchange by gains is not.
pub const RANDOM_STARTS: usize = 4;

/// A plan and how it was found.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The chosen candidates: the best of the starts below by the criterion.
    pub chosen: Vec<usize>,
    /// Greedy + exchange.
    pub design: Design,
    /// The convex relaxation (D, A, I), rounded and exchanged.
    pub relaxation: Option<Relaxation>,
    /// The best value of the exchange from [`RANDOM_STARTS`] random subsets (D).
    pub random_starts: Option<f64>,
    /// Which start the plan is: "greedy + exchange", "relaxation" or "random start".
    pub kept: &'static str,
}

/// The plan of `k` candidates: the greedy + exchange design; for D, A and I the convex
/// relaxation's rounded and exchanged set; for D the exchange from [`RANDOM_STARTS`]
/// random subsets (seeded by `k`, so the plan depends only on the candidates and `k`).
/// The best by the criterion is the plan, ties to the earlier in that order.
pub fn plan(candidates: &Candidates, criterion: Criterion, k: usize) -> Plan {
    let design = candidates.design(criterion, k);
    let relaxation = candidates.relaxation(criterion, k);
    let (mut chosen, mut best, mut kept) = (design.chosen.clone(), design.value, "greedy + exchange");
    let mut consider = |set: &[usize], value: Option<f64>, what: &'static str, best: &mut Option<f64>| {
        if let Some(v) = value {
            if best.is_none_or(|b| criterion.better(v, b)) {
                (chosen, *best, kept) = (set.to_vec(), Some(v), what);
            }
        }
    };
    if let Some(r) = &relaxation {
        consider(&r.exchanged, r.exchanged_value, "relaxation", &mut best);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
    let mut random_starts = None::<f64>;
    let starts = if criterion == Criterion::D {
        RANDOM_STARTS
    } else {
        0
    };
    for _ in 0..starts {
        let start = sample(&mut rng, candidates.len(), k.min(candidates.len())).into_vec();
        let (set, _) = candidates.exchange(criterion, &start);
        let value = candidates.value(criterion, &set);
        if let Some(v) = value {
            if random_starts.is_none_or(|b| criterion.better(v, b)) {
                random_starts = Some(v);
            }
        }
        consider(&set, value, "random start", &mut best);
    }
    Plan {
        chosen,
        design,
        relaxation,
        random_starts,
        kept,
    }
}

/// The plot of the report, beside it: `design.md` → `design.svg`.
pub fn plot_path(report: &Path) -> PathBuf {
    report.with_extension("svg")
}

/// Write the plan (and the report), or with `--evaluate` the numbers of a given plan.
pub fn run(args: &DesignArgs) -> Result<(), CliError> {
    let robot = args.robot.source()?.load()?;
    let kind = MeasurementKind::parse(&args.kind).ok_or_else(|| {
        CliError::Usage(format!(
            "--kind: '{}' is not one of {}",
            args.kind,
            MeasurementKind::NAMES
        ))
    })?;
    let criterion = Criterion::parse(&args.criterion).ok_or_else(|| {
        CliError::Usage(format!(
            "--criterion: '{}' is not one of d, a, e, i",
            args.criterion
        ))
    })?;
    let sigma_pos = match &args.model.sigma_pos {
        Some(s) => parse_length(s, "--sigma-pos")?,
        None => DEFAULT_SIGMA,
    };
    let sigma_rot = match &args.model.sigma_rot {
        Some(s) => parse_angle(s, "--sigma-rot")?,
        None => DEFAULT_SIGMA,
    };
    if !(sigma_pos > 0.0 && sigma_rot > 0.0) {
        return Err(CliError::Usage("--sigma-pos and --sigma-rot must be > 0".into()));
    }
    let target = args
        .target
        .as_deref()
        .map(|t| parse_length(t, "--target"))
        .transpose()?;
    let tool_box = args.tool_box.as_deref().map(ToolBox::parse).transpose()?;
    let spec = args.model.spec(Defaults::MEASURED)?;
    let mut outputs = Outputs::new();
    for input in args
        .robot
        .robot
        .iter()
        .chain(&args.robot.urdf)
        .chain(&args.candidates_file)
        .chain(&args.evaluate)
    {
        outputs.input(input);
    }
    for path in args.out.iter().chain(&args.report) {
        outputs.output(path);
    }
    if let (Some(r), None) = (&args.report, &args.evaluate) {
        outputs.output(plot_path(r));
    }
    check_limits(&robot).map_err(CliError::Usage)?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let postures = match &args.candidates_file {
        Some(path) => read_candidates(path, &robot, kind)?,
        None => random_candidates(
            &robot,
            kind,
            count_in(args.candidates, "--candidates", 1, MAX_POSES)?,
            &mut rng,
        ),
    };
    let generated = postures.len();
    let mut postures = match &tool_box {
        Some(b) => b.filter(&robot, postures)?,
        None => postures,
    };
    let pool = postures.len();
    // The plan to evaluate joins the candidates (after them), so that both are seen by
    // the same model; the random sets are drawn from the candidates only.
    if let Some(path) = &args.evaluate {
        postures.extend(read_candidates(path, &robot, kind)?);
    }
    let validation_postures = random_postures(&robot, VALIDATION_POSTURES, &mut rng);
    outputs.check()?;
    let model = design_model(robot.clone(), kind, &postures, &spec, sigma_pos, sigma_rot)?;
    let p = model.candidates.params();
    let rows = model.problem.rows_per_measurement();
    let minimum = p.div_ceil(rows).max(1);
    crate::report::console::warn(&model.setup);
    for note in &model.setup.notes {
        crate::outln!("note: {note}");
    }
    if tool_box.is_some() {
        crate::outln!("note: --tool-box kept {pool} of {generated} candidates");
    }
    let validation = position_jacobian(&model.problem, &validation_postures)?;
    let model = with_validation_weight(model, &validation)?;
    let header = format!(
        "{pool} candidates, {} measurements, {p} identifiable parameters (unseen fixed: {}), \
         criterion {} ({}), σ_pos = {sigma_pos:e} m, σ_rot = {sigma_rot:e} rad, seed {}.\n\n\
         Predicted RMS: the Cramér–Rao RMS position error of the calibrated model on \
         {VALIDATION_POSTURES} random postures. Random: the median of {RANDOM_SETS} random sets \
         of the same size from the candidates. κ and O1–O4: condition number and observability \
         indices of the column-scaled, noise-weighted Jacobian (as `mrrcal analyze`).\n",
        kind.as_str(),
        if model.setup.fixed_unseen.is_empty() {
            "none".to_string()
        } else {
            model.setup.fixed_unseen.join(", ")
        },
        criterion.as_str(),
        match criterion {
            Criterion::D => "log det M",
            Criterion::A => "trace M⁻¹",
            Criterion::E => "λ_min M",
            Criterion::I => "predicted mean square position error, m²",
        },
        args.seed
    );
    if let Some(path) = &args.evaluate {
        let plan: Vec<usize> = (pool..postures.len()).collect();
        let row = PerK {
            k: plan.len(),
            designed: numbers(&model, criterion, &plan, &validation),
            random: random_numbers(&model, criterion, (plan.len(), pool), &validation, &mut rng),
        };
        let mut text = format!(
            "# Evaluation of the plan {path}\n\n{} postures; {header}\n{}",
            plan.len(),
            table(&[row])
        );
        if let Some(t) = target {
            let _ = writeln!(text, "\n{}", target_sentence(&[row], t, true));
        }
        crate::outln!("{text}");
        if let Some(r) = &args.report {
            outputs.add(r, text);
        }
        return outputs.commit();
    }
    let out = args
        .out
        .as_ref()
        .ok_or_else(|| CliError::Usage("--out: the plan's path is required without --evaluate".into()))?;
    let poses = count_in(args.poses, "--poses", minimum, pool).map_err(|e| {
        CliError::Usage(format!(
            "{e}: the model has {p} identifiable parameters and a {} candidate gives {rows} rows; \
             there are {pool} candidates",
            kind.as_str(),
        ))
    })?;
    let Plan {
        chosen: chosen_set,
        design,
        relaxation,
        random_starts,
        kept,
    } = plan(&model.candidates, criterion, poses);
    let relaxation_line = relaxation.as_ref().map(|r| {
        let (value, side) = if r.criterion == Criterion::D {
            ("log det", "upper")
        } else {
            ("trace", "lower")
        };
        let starts = random_starts.map_or(String::new(), |v| {
            format!(
                "; best of {RANDOM_STARTS} random starts + exchange {}",
                num(Some(v))
            )
        });
        format!(
            "convex relaxation ({}): {value} {} at the weights after {} multiplicative updates, \
             {side} bound for any {poses} candidates {}; rounded {}, rounded + exchange {}; \
             greedy + exchange {}{starts} — kept: {kept}",
            r.criterion.as_str().to_uppercase(),
            num(Some(r.value)),
            r.iterations,
            num(Some(r.bound)),
            num(r.rounded_value),
            num(r.exchanged_value),
            num(design.value),
        )
    });
    let chosen: Vec<Vec<f64>> = chosen_set
        .iter()
        .map(|&i| external(&robot, &postures[i]))
        .collect();
    let mut csv = joint_columns(&robot, kind).join(",") + "\n";
    for i in visiting_order(&chosen) {
        csv += &chosen[i]
            .iter()
            .map(|v| format_number(*v))
            .collect::<Vec<_>>()
            .join(",");
        csv.push('\n');
    }
    outputs.add(out, csv);
    let designed = numbers(&model, criterion, &chosen_set, &validation);
    crate::outln!(
        "chose {poses} of {pool} candidates ({} criterion {}: greedy {}, {} exchange swaps); \
         predicted RMS position error {} m on {VALIDATION_POSTURES} random postures",
        criterion.as_str(),
        num(design.value),
        num(design.greedy_value),
        design.swaps,
        num(designed.rms)
    );
    if let Some(line) = &relaxation_line {
        crate::outln!("{line}");
    }
    if args.report.is_some() || target.is_some() {
        let rows = per_k(
            &model,
            criterion,
            minimum..=poses,
            &chosen_set,
            &validation,
            &mut rng,
        );
        let sentence = target.map(|t| target_sentence(&rows, t, false));
        if let Some(s) = &sentence {
            crate::outln!("{s}");
        }
        if let Some(path) = &args.report {
            let svg = plot_path(path);
            let mut text = format!("# Measurement design\n\n{header}\n");
            if let Some(s) = &sentence {
                let _ = writeln!(text, "{s}.\n");
            }
            if let Some(line) = &relaxation_line {
                let _ = writeln!(text, "{line}.\n");
            }
            let _ = writeln!(
                text,
                "![Predicted RMS against K]({})\n\n{}",
                svg.file_name()
                    .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
                table(&rows)
            );
            let curves: Vec<(usize, Option<f64>, Option<f64>)> =
                rows.iter().map(|r| (r.k, r.designed.rms, r.random.rms)).collect();
            outputs.add(
                &svg,
                plots::predicted_rms_against_k(&curves).map_err(CliError::Output)?,
            );
            outputs.add(path, text);
        }
    }
    outputs.commit()?;
    for path in std::iter::once(out).chain(&args.report) {
        crate::outln!("wrote {}", path.display());
    }
    if let Some(r) = &args.report {
        crate::outln!("wrote {}", plot_path(r).display());
    }
    Ok(())
}
