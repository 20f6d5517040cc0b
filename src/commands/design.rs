//! `mrrcal design`: choose the postures to measure before anyone measures
//! (docs/design.md). The candidates (random joint values within the limits, or a
//! user's file of reachable postures) become a dataset with dummy observations — the
//! nominal model's own tip — so that the setup layer ([`prepare_problem`]) makes the
//! same model as `calibrate` would, with the unseen parameters fixed; each
//! candidate's rows of the analytic Jacobian at x = 0, divided by their noise σ, are
//! its information block, and [`mrrcal_solvers::design`] picks K of them (greedy,
//! then Fedorov exchange). The report predicts the RMS position error of the
//! calibrated model on random validation postures from the Cramér–Rao bound
//! (`crate::analysis`, module doc): RMS = √((1/N) Σₖ trace(Jₖ M⁻¹ Jₖᵀ)).

use crate::analysis::row_noise;
use crate::args::{parse_angle, parse_length, Defaults, ModelArgs, RobotArgs};
use crate::commands::{count_in, MAX_POSES};
use crate::error::CliError;
use crate::inputs::read_text;
use crate::output::Outputs;
use crate::setup::{prepare_problem, ModelSpec, SetupRecord};
use clap::Args;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::io::format_number;
use mrrcal_problems::joint::VariableKind;
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use mrrcal_problems::robot::Robot;
use mrrcal_problems::simulate::{check_limits, random_joint_values};
use mrrcal_solvers::design::{Candidates, Criterion};
use mrrcal_solvers::problem::{Jacobian, Matrix, Residuals, Vector};
use nalgebra::{Cholesky, SymmetricEigen, Vector3};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write;
use std::path::PathBuf;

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
    /// Measurement kind: position | pose | three-point | distance (candidates are then
    /// pairs of postures, columns a_q1..a_qK,b_q1..b_qK).
    #[arg(long, default_value = "position")]
    pub kind: String,
    /// Random candidate postures, uniform within the joint limits.
    #[arg(long, default_value_t = 5000, conflicts_with = "candidates_file")]
    pub candidates: usize,
    /// Candidate postures from a CSV file with columns q1..qK, for the distance kind
    /// a_q1..a_qK,b_q1..b_qK (angles in degrees, slides in metres; other columns ignored).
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
    #[arg(long)]
    pub out: PathBuf,
    /// The report (Markdown): criterion, κ and predicted RMS against K.
    #[arg(long)]
    pub report: Option<PathBuf>,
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

/// The joint columns of a plan or candidates file: `q1..qK`, or for the distance kind
/// `a_q1..a_qK,b_q1..b_qK` (docs/measurements.md).
pub fn joint_columns(robot: &Robot, kind: MeasurementKind) -> Vec<String> {
    let k = robot.num_joint_variables();
    let prefixes: &[&str] = match kind {
        MeasurementKind::Distance => &["a_", "b_"],
        _ => &[""],
    };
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
    .map_err(CliError::Usage)?;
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

/// Condition number √(λ_max/λ_min) of J from its information M = JᵀJ (∞ when singular).
pub fn condition_number(information: &Matrix) -> f64 {
    let e = SymmetricEigen::new(information.clone()).eigenvalues;
    let max = e.iter().copied().fold(0.0, f64::max);
    let min = e.iter().copied().fold(f64::INFINITY, f64::min);
    if min > 0.0 {
        (max / min).sqrt()
    } else {
        f64::INFINITY
    }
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

/// `count` random candidates of `kind`: postures, or for the distance kind pairs of
/// postures (each uniform within the limits), concatenated as [`nominal_dataset`] reads them.
pub fn random_candidates(
    robot: &Robot,
    kind: MeasurementKind,
    count: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    let per = if kind == MeasurementKind::Distance { 2 } else { 1 };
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

/// One row of the report: the numbers of a set of postures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetNumbers {
    /// The criterion value (`None`: singular information).
    pub criterion: Option<f64>,
    /// Condition number of the noise-weighted J.
    pub condition: f64,
    /// Predicted RMS position error on the validation postures (m).
    pub rms: Option<f64>,
}

/// The numbers of the candidate set `chosen`.
pub fn numbers(
    model: &DesignModel,
    criterion: Criterion,
    chosen: &[usize],
    validation: &Matrix,
) -> SetNumbers {
    let m = model.candidates.information(chosen);
    SetNumbers {
        criterion: model.candidates.value(criterion, chosen),
        condition: condition_number(&m),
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

/// The median numbers of `sets` random sets of `k` candidates (an unset criterion or
/// RMS counts as +∞ or −∞, whichever is worse).
pub fn random_numbers(
    model: &DesignModel,
    criterion: Criterion,
    k: usize,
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
                &sample(rng, model.candidates.len(), k).into_vec(),
                validation,
            )
        })
        .collect();
    let finite = |x: f64| x.is_finite().then_some(x);
    SetNumbers {
        criterion: finite(median(all.iter().map(|s| s.criterion.unwrap_or(worst)).collect())),
        condition: median(all.iter().map(|s| s.condition).collect()),
        rms: finite(median(
            all.iter().map(|s| s.rms.unwrap_or(f64::INFINITY)).collect(),
        )),
    }
}

fn num(x: Option<f64>) -> String {
    x.filter(|v| v.is_finite())
        .map_or("—".into(), |v| format!("{v:.4e}"))
}

/// Write the plan (and the report).
pub fn run(args: &DesignArgs) -> Result<(), CliError> {
    let robot = args.robot.source()?.load()?;
    let kind = MeasurementKind::parse(&args.kind).ok_or_else(|| {
        CliError::Usage(format!(
            "--kind: '{}' is not one of position, pose, three-point, distance",
            args.kind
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
    let spec = args.model.spec(Defaults::MEASURED)?;
    let mut outputs = Outputs::new();
    for input in args
        .robot
        .robot
        .iter()
        .chain(&args.robot.urdf)
        .chain(&args.candidates_file)
    {
        outputs.input(input);
    }
    outputs.output(&args.out);
    if let Some(r) = &args.report {
        outputs.output(r);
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
    let postures = match &args.tool_box {
        Some(text) => ToolBox::parse(text)?.filter(&robot, postures)?,
        None => postures,
    };
    let validation_postures = random_postures(&robot, VALIDATION_POSTURES, &mut rng);
    outputs.check()?;
    let model = design_model(robot.clone(), kind, &postures, &spec, sigma_pos, sigma_rot)?;
    let p = model.candidates.params();
    let rows = model.problem.rows_per_measurement();
    let minimum = p.div_ceil(rows);
    let poses = count_in(args.poses, "--poses", minimum.max(1), postures.len()).map_err(|e| {
        CliError::Usage(format!(
            "{e}: the model has {p} identifiable parameters and a {} posture gives {rows} rows; \
             there are {} candidates",
            kind.as_str(),
            postures.len()
        ))
    })?;
    for note in &model.setup.notes {
        crate::outln!("note: {note}");
    }
    if args.tool_box.is_some() {
        crate::outln!(
            "note: --tool-box kept {} of {generated} candidates",
            postures.len()
        );
    }
    let validation = position_jacobian(&model.problem, &validation_postures)?;
    let model = with_validation_weight(model, &validation)?;
    let design = model.candidates.design(criterion, poses);
    let chosen: Vec<Vec<f64>> = design
        .chosen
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
    outputs.add(&args.out, csv);
    let designed = numbers(&model, criterion, &design.chosen, &validation);
    crate::outln!(
        "chose {poses} of {} candidates ({} criterion {}: greedy {}, {} exchange swaps); \
         predicted RMS position error {} m on {VALIDATION_POSTURES} random postures",
        postures.len(),
        criterion.as_str(),
        num(design.value),
        num(design.greedy_value),
        design.swaps,
        num(designed.rms)
    );
    if let Some(path) = &args.report {
        let text = report(
            &model,
            criterion,
            minimum..=poses,
            &validation,
            &mut rng,
            args,
            sigma_pos,
            sigma_rot,
        );
        outputs.add(path, text);
    }
    outputs.commit()?;
    crate::outln!("wrote {}", args.out.display());
    if let Some(r) = &args.report {
        crate::outln!("wrote {}", r.display());
    }
    Ok(())
}

/// The report: for each K the designed set's and the median random set's numbers.
#[allow(clippy::too_many_arguments)]
fn report(
    model: &DesignModel,
    criterion: Criterion,
    ks: std::ops::RangeInclusive<usize>,
    validation: &Matrix,
    rng: &mut ChaCha8Rng,
    args: &DesignArgs,
    sigma_pos: f64,
    sigma_rot: f64,
) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Measurement design\n\n{} candidates, {} measurements, {} identifiable parameters \
         (unseen fixed: {}), criterion {} ({}), σ_pos = {sigma_pos:e} m, σ_rot = {sigma_rot:e} rad, seed {}.\n\n\
         Predicted RMS: the Cramér–Rao RMS position error of the calibrated model on \
         {VALIDATION_POSTURES} random postures. Random: the median of {RANDOM_SETS} random sets \
         of the same size. κ: condition number of the noise-weighted Jacobian.\n",
        model.candidates.len(),
        model.problem.dataset().kind.as_str(),
        model.candidates.params(),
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
    let _ = writeln!(
        out,
        "| K | criterion | κ | predicted RMS (m) | random criterion | random κ | random predicted RMS (m) |\n|---|---|---|---|---|---|---|"
    );
    for k in ks {
        let d = model.candidates.design(criterion, k);
        let designed = numbers(model, criterion, &d.chosen, validation);
        let random = random_numbers(model, criterion, k, validation, rng);
        let _ = writeln!(
            out,
            "| {k} | {} | {} | {} | {} | {} | {} |",
            num(designed.criterion),
            num(Some(designed.condition)),
            num(designed.rms),
            num(random.criterion),
            num(Some(random.condition)),
            num(random.rms)
        );
    }
    out
}
