//! `mrrcal simulate`: a seeded calibration dataset (thesis §6 set-up).

use crate::args::{GravityArgs, RobotArgs};
use crate::calibration_run::VERSION;
use crate::commands::design::read_postures;
use crate::commands::{count_in, non_negative, MAX_POSES};
use crate::error::CliError;
use crate::output::{display_path, today, Outputs};
use clap::Args;
use mrrcal_problems::builtin;
use mrrcal_problems::io::{measurements_csv, robot_toml};
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::robot::CalibrationInfo;
use mrrcal_problems::simulate::{measure_at, simulate_compliant, ComplianceSpec, Noise, SimulationSpec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Added to the seed for the noise of a plan's measurements (`--at`).
const PLAN_STREAM: u64 = 0x005e_ed0f_91a4;
use std::path::PathBuf;

/// Arguments of `simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// The robot.
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Measurement kind: position | pose | three-point | distance | relative-pose.
    #[arg(long, default_value = "pose")]
    pub kind: String,
    /// Identification poses (rows of data.csv).
    #[arg(long, default_value_t = 50)]
    pub poses: usize,
    /// Validation poses (rows of validation.csv, at least 1); default: as many as --poses.
    #[arg(long)]
    pub validation_poses: Option<usize>,
    /// σ of the injected errors N(0, σ²), metres and radians (thesis: 0.003).
    #[arg(long, default_value_t = 0.003)]
    pub error_sigma: f64,
    /// Use a named error set instead of random errors: table6.3 (thesis Table 6.3, MRR-1).
    #[arg(long)]
    pub errors: Option<String>,
    /// Inject errors in the base pose too.
    #[arg(long)]
    pub base_errors: bool,
    /// σ of the noise on measured coordinates (positions, sphere centres, distances,
    /// relative positions), m.
    #[arg(long, default_value_t = 0.0)]
    pub noise_pos: f64,
    /// σ of the noise on measured rotations (per axis of a random rotation vector), rad.
    #[arg(long, default_value_t = 0.0)]
    pub noise_rot: f64,
    /// σ of the joint compliances injected into the true robot, c = |N(0, σ²)| on every
    /// revolute and prismatic joint that carries a mass (rad/N·m, m/N; docs/model.md).
    #[arg(long, default_value_t = 0.0)]
    pub compliance_sigma: f64,
    /// Gravity and payload that load the true robot's compliant joints.
    #[command(flatten)]
    pub load: GravityArgs,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Measure at the postures of this plan (CSV with q1..qK in degrees, e.g. from
    /// `design`) instead of --poses random ones.
    #[arg(long, value_name = "PLAN.csv", conflicts_with = "poses")]
    pub at: Option<String>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// Write DIR/data.csv, DIR/validation.csv and DIR/truth.toml, as one set; DIR is
/// made if missing. `--validation-poses 0` is refused: the three files are one
/// dataset, and an old validation.csv left beside new data would not match it.
pub fn run(args: &SimulateArgs) -> Result<(), CliError> {
    let [data_path, validation_path, truth_path] =
        ["data.csv", "validation.csv", "truth.toml"].map(|name| args.out.join(name));
    let mut outputs = Outputs::new();
    for input in args.robot.robot.iter().chain(&args.robot.urdf).chain(&args.at) {
        outputs.input(input);
    }
    for path in [&data_path, &validation_path, &truth_path] {
        outputs.output(path);
    }
    let robot = args.robot.source()?.load()?;
    let kind = MeasurementKind::parse(&args.kind).ok_or_else(|| {
        CliError::Usage(format!(
            "--kind: '{}' is not one of {}",
            args.kind,
            MeasurementKind::NAMES
        ))
    })?;
    let plan = args
        .at
        .as_deref()
        .map(|path| read_postures(path, &robot))
        .transpose()?;
    let poses = match &plan {
        Some(p) => p.len(),
        None => count_in(args.poses, "--poses", 1, MAX_POSES)?,
    };
    let validation_poses = count_in(
        args.validation_poses.unwrap_or(poses),
        "--validation-poses",
        1,
        MAX_POSES,
    )?;
    let errors = match args.errors.as_deref() {
        None => None,
        Some("table6.3") => {
            if robot.modules.len() != 3 {
                return Err(CliError::Usage(format!(
                    "--errors table6.3 is for MRR-1's three modules; robot '{}' has {}",
                    robot.name,
                    robot.modules.len()
                )));
            }
            Some(builtin::table_6_3_errors())
        }
        Some(other) => {
            return Err(CliError::Usage(format!(
                "--errors: unknown error set '{other}' (known: table6.3)"
            )))
        }
    };
    let spec = SimulationSpec {
        kind,
        poses,
        validation_poses,
        error_sigma: non_negative(args.error_sigma, "--error-sigma")?,
        base_errors: args.base_errors,
        noise: Noise {
            position: non_negative(args.noise_pos, "--noise-pos")?,
            rotation: non_negative(args.noise_rot, "--noise-rot")?,
        },
        seed: args.seed,
    };
    let compliance = ComplianceSpec {
        sigma: non_negative(args.compliance_sigma, "--compliance-sigma")?,
        gravity: args.load.gravity()?,
    };
    let date = today()?;
    outputs.check()?;
    let mut sim = simulate_compliant(&robot, errors, &spec, &compliance).map_err(CliError::Usage)?;
    if let Some(postures) = &plan {
        // After the errors and validation poses: the plan's noise from a stream of its own.
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed.wrapping_add(PLAN_STREAM));
        let chain = Chain::new(&sim.truth);
        sim.data.measurements = postures
            .iter()
            .map(|q| {
                measure_at(
                    &sim.truth,
                    (&chain, &compliance.gravity),
                    kind,
                    spec.noise,
                    q.clone(),
                    &mut rng,
                )
            })
            .collect::<Result<_, _>>()
            .map_err(CliError::Usage)?;
    }
    let mut truth = sim.truth.clone();
    truth.name = format!("{} (truth)", robot.name);
    truth.calibration = Some(CalibrationInfo {
        solver: "simulate".into(),
        identified: sim.errors.named(args.base_errors).into_iter().collect(),
        statistics: [
            ("error_sigma".to_string(), spec.error_sigma),
            ("noise_pos".to_string(), spec.noise.position),
            ("noise_rot".to_string(), spec.noise.rotation),
            ("seed".to_string(), spec.seed as f64),
        ]
        .into_iter()
        .chain((compliance.sigma > 0.0).then(|| ("compliance_sigma".to_string(), compliance.sigma)))
        .collect(),
        date,
        dataset: format!(
            "simulate {} --kind {} --poses {} --seed {}{}",
            args.robot.source()?.flags(),
            kind.as_str(),
            spec.poses,
            spec.seed,
            args.errors
                .as_deref()
                .map(|e| format!(" --errors {e}"))
                .unwrap_or_default()
                + &args
                    .at
                    .as_deref()
                    .map(|a| format!(" --at {a}"))
                    .unwrap_or_default()
                + &if compliance.sigma > 0.0 {
                    format!(" --compliance-sigma {}", compliance.sigma)
                } else {
                    String::new()
                }
        ),
        version: VERSION.into(),
        frame: None,
    });
    outputs.add(&data_path, measurements_csv::write(&sim.data, &robot));
    outputs.add(&validation_path, measurements_csv::write(&sim.validation, &robot));
    outputs.add(&truth_path, robot_toml::write(&truth));
    outputs.commit()?;
    crate::outln!(
        "wrote {0}/data.csv ({1} {2} measurements), {0}/validation.csv ({3}), {0}/truth.toml",
        display_path(&args.out),
        spec.poses,
        kind.as_str(),
        spec.validation_poses
    );
    Ok(())
}
