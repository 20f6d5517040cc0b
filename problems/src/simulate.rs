//! Simulated calibration data, as in thesis §6 (Table 6.3): true errors drawn from
//! N(0, σ²) (σ = 0.003 m or rad in the thesis), joint values drawn uniformly within
//! the joint limits, measurements of the true robot with Gaussian noise on the
//! measured quantities themselves.
//!
//! The draws are made from one `ChaCha8Rng::seed_from_u64(seed)` in a fixed order —
//! errors, then identification poses, then validation poses — so that a seed gives
//! the same dataset on every machine.

use crate::gravity::{loaded_links, Gravity};
use crate::kinematics::Chain;
use crate::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use crate::params::ModelErrors;
use crate::robot::Robot;
use crate::rotation::exp_so3;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Measurement noise, standard deviations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Noise {
    /// On every measured coordinate (positions, sphere centres, distances), m.
    pub position: f64,
    /// On the measured rotation, as a random rotation vector of this σ per axis, rad.
    pub rotation: f64,
}

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSpec {
    /// Measurement kind.
    pub kind: MeasurementKind,
    /// Identification poses (rows of data.csv).
    pub poses: usize,
    /// Validation poses (rows of validation.csv), drawn after the identification poses.
    pub validation_poses: usize,
    /// σ of the injected errors (m for Δx, Δy, Δz; rad for Δp, Δr, Δs).
    pub error_sigma: f64,
    /// Whether the base gets errors too.
    pub base_errors: bool,
    /// Measurement noise.
    pub noise: Noise,
    /// Random seed.
    pub seed: u64,
}

/// The compliance model of a simulation (docs/model.md): compliances drawn into the
/// true robot and the gravity that loads it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ComplianceSpec {
    /// σ of the injected compliances c = |N(0, σ²)| (rad/N·m, m/N) on every revolute
    /// and prismatic joint with mass at or after it; 0: none.
    pub sigma: f64,
    /// Gravity and payload.
    pub gravity: Gravity,
}

/// A simulated calibration case.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The injected errors.
    pub errors: ModelErrors,
    /// The true robot: the nominal robot with the errors applied.
    pub truth: Robot,
    /// Identification measurements.
    pub data: Dataset,
    /// Validation measurements (poses not used for identification).
    pub validation: Dataset,
}

/// Gaussian with standard deviation σ ≥ 0 (σ = 0 gives 0).
fn gaussian(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma > 0.0 {
        Normal::new(0.0, sigma).map(|n| n.sample(rng)).unwrap_or(0.0)
    } else {
        0.0
    }
}

fn gaussian3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    Vector3::new(gaussian(rng, sigma), gaussian(rng, sigma), gaussian(rng, sigma))
}

/// Errors N(0, σ²) for every module parameter (and the base when `base_errors`).
pub fn random_errors(robot: &Robot, sigma: f64, base_errors: bool, rng: &mut ChaCha8Rng) -> ModelErrors {
    let mut errors = ModelErrors::zero(robot.modules.len());
    if base_errors {
        for e in errors.base.iter_mut() {
            *e = gaussian(rng, sigma);
        }
    }
    for module in errors.modules.iter_mut() {
        for e in module.iter_mut() {
            *e = gaussian(rng, sigma);
        }
    }
    errors
}

/// Joint values drawn uniformly within each variable's limits, which must have a
/// finite width ([`check_limits`]; `simulate` checks).
pub fn random_joint_values(robot: &Robot, rng: &mut ChaCha8Rng) -> Vec<f64> {
    robot
        .variable_limits()
        .iter()
        .map(|[lo, hi]| if hi > lo { rng.random_range(*lo..*hi) } else { *lo })
        .collect()
}

/// Every joint variable's limits are finite with a finite width, so that joint
/// values can be drawn uniformly within them.
pub fn check_limits(robot: &Robot) -> Result<(), String> {
    for (i, [lo, hi]) in robot.variable_limits().iter().enumerate() {
        if !(hi - lo).is_finite() {
            return Err(format!(
                "joint variable q{} has limits [{lo:e}, {hi:e}] whose width is not finite; \
                 joint values are drawn uniformly within the limits",
                i + 1
            ));
        }
    }
    Ok(())
}

/// Most draws of the noise on one distance: a noisy distance is a distance, ≥ 0, so a
/// negative draw is drawn again (the noise is the normal distribution truncated at
/// −d); after this many draws the noise is far larger than the distance, an error.
const MAX_DISTANCE_DRAWS: usize = 64;

/// One measurement of the true chain at q (and, for the paired kinds, at a second
/// draw; a relative pose gets the position and rotation noise of a pose).
/// Fails only when `MAX_DISTANCE_DRAWS` noisy distances were all negative.
pub fn measure(
    truth: &Robot,
    (chain, gravity): (&Chain, &Gravity),
    kind: MeasurementKind,
    noise: Noise,
    rng: &mut ChaCha8Rng,
) -> Result<Measurement, String> {
    let q = random_joint_values(truth, rng);
    measure_at(truth, (chain, gravity), kind, noise, q, rng)
}

/// [`measure`] at the given joint values `q` (a measurement plan's posture); the
/// second configuration of a paired kind is still drawn. A compliant true robot is
/// measured with its joints deflected under `gravity` ([`Chain::loaded_tip`]).
pub fn measure_at(
    truth: &Robot,
    (chain, gravity): (&Chain, &Gravity),
    kind: MeasurementKind,
    noise: Noise,
    q: Vec<f64>,
    rng: &mut ChaCha8Rng,
) -> Result<Measurement, String> {
    let tip = chain.loaded_tip(&q, gravity);
    let observation = match kind {
        MeasurementKind::Position => Observation::Position(tip.position + gaussian3(rng, noise.position)),
        MeasurementKind::Pose => Observation::Pose {
            position: tip.position + gaussian3(rng, noise.position),
            rotation: exp_so3(&gaussian3(rng, noise.rotation)) * tip.rotation,
        },
        MeasurementKind::ThreePoint => {
            let target = truth
                .target
                .as_ref()
                .map(|t| t.points)
                .unwrap_or([Vector3::zeros(); 3]);
            let mut centres = [Vector3::zeros(); 3];
            for (c, t) in centres.iter_mut().zip(target.iter()) {
                *c = tip.position + tip.rotation * t + gaussian3(rng, noise.position);
            }
            Observation::ThreePoint(centres)
        }
        MeasurementKind::Distance => {
            let q_b = random_joint_values(truth, rng);
            let exact = (tip.position - chain.loaded_tip(&q_b, gravity).position).norm();
            let distance = (0..MAX_DISTANCE_DRAWS)
                .map(|_| exact + gaussian(rng, noise.position))
                .find(|d| *d >= 0.0)
                .ok_or_else(|| {
                    format!(
                        "{MAX_DISTANCE_DRAWS} noisy draws of a distance of {exact:.3e} m were all negative: \
                         the position noise σ {:e} m is too large",
                        noise.position
                    )
                })?;
            Observation::Distance { q_b, distance }
        }
        MeasurementKind::RelativePose => {
            let q_b = random_joint_values(truth, rng);
            let relative = chain.loaded_tip(&q_b, gravity).in_frame_of(&tip);
            Observation::RelativePose {
                position: relative.position + gaussian3(rng, noise.position),
                rotation: exp_so3(&gaussian3(rng, noise.rotation)) * relative.rotation,
                q_b,
            }
        }
    };
    Ok(Measurement {
        line: 0,
        q,
        observation,
        sigma: None,
    })
}

/// Whether every number of a simulated case is finite (huge σ overflow the kinematics).
fn finite(sim: &Simulation) -> bool {
    let all = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let errors = all(&sim.errors.base) && sim.errors.modules.iter().all(|m| all(m));
    let measurement = |m: &Measurement| {
        all(&m.q)
            && match &m.observation {
                Observation::Position(p) => all(p.as_slice()),
                Observation::Pose { position, rotation } => {
                    all(position.as_slice()) && all(rotation.as_slice())
                }
                Observation::ThreePoint(c) => c.iter().all(|p| all(p.as_slice())),
                Observation::Distance { q_b, distance } => all(q_b) && distance.is_finite(),
                Observation::RelativePose {
                    q_b,
                    position,
                    rotation,
                } => all(q_b) && all(position.as_slice()) && all(rotation.as_slice()),
            }
    };
    errors
        && all(&sim.errors.compliance)
        && [&sim.data, &sim.validation]
            .iter()
            .all(|d| d.measurements.iter().all(measurement))
}

/// Simulate a calibration case for `nominal`. With `errors = None` they are drawn
/// from N(0, σ²); given errors (e.g. Table 6.3) are used as they are. Limits whose
/// width is not finite, and a case with a number that is not finite (σ so large that
/// the kinematics overflow), are errors. A rigid truth ([`simulate_compliant`] adds
/// compliances).
pub fn simulate(
    nominal: &Robot,
    errors: Option<ModelErrors>,
    spec: &SimulationSpec,
) -> Result<Simulation, String> {
    simulate_compliant(nominal, errors, spec, &ComplianceSpec::default())
}

/// [`simulate`] with compliances c = |N(0, σ²)| drawn (after the geometric errors,
/// from the same generator) for every revolute and prismatic joint that carries a
/// mass, and every compliant joint of the truth deflected under `compliance.gravity`.
/// A σ > 0 on a robot whose joints carry no mass is an error.
pub fn simulate_compliant(
    nominal: &Robot,
    errors: Option<ModelErrors>,
    spec: &SimulationSpec,
    compliance: &ComplianceSpec,
) -> Result<Simulation, String> {
    if spec.kind == MeasurementKind::ThreePoint && nominal.target.is_none() {
        return Err("three-point measurements need a [target] in the robot file".into());
    }
    if let Some(e) = &errors {
        if e.modules.len() != nominal.modules.len() {
            return Err(format!(
                "the error set is for {} modules, the robot has {}",
                e.modules.len(),
                nominal.modules.len()
            ));
        }
    }
    check_limits(nominal)?;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut errors = match errors {
        Some(e) => e,
        None => random_errors(nominal, spec.error_sigma, spec.base_errors, &mut rng),
    };
    if compliance.sigma > 0.0 {
        let chain = Chain::new(nominal);
        let loaded = loaded_links(&chain, &compliance.gravity);
        let mut any = false;
        for (link, carries) in chain.links.iter().zip(loaded) {
            if link.joint.has_compliance() && carries {
                errors.compliance[link.module] = gaussian(&mut rng, compliance.sigma).abs();
                any = true;
            }
        }
        if !any {
            return Err(format!(
                "robot '{}' has no mass properties on its revolute or prismatic joints (mass/com keys in the \
                 robot TOML, <inertial> in the URDF) or payload: no gravity load for compliances",
                nominal.name
            ));
        }
    }
    let truth = errors.apply(nominal);
    let chain = Chain::new(&truth);
    let gravity = &compliance.gravity;
    let draw = |count: usize, name: &str, rng: &mut ChaCha8Rng| -> Result<Dataset, String> {
        Ok(Dataset {
            kind: spec.kind,
            name: name.to_string(),
            measurements: (0..count)
                .map(|_| measure(&truth, (&chain, gravity), spec.kind, spec.noise, rng))
                .collect::<Result<_, _>>()?,
        })
    };
    let data = draw(spec.poses, "data.csv", &mut rng)?;
    let validation = draw(spec.validation_poses, "validation.csv", &mut rng)?;
    let sim = Simulation {
        errors,
        truth,
        data,
        validation,
    };
    if !finite(&sim) {
        return Err(format!(
            "the simulated data are not finite: errors of σ {:e} or noise of σ {:e} m, {:e} rad \
             overflow the kinematics",
            spec.error_sigma, spec.noise.position, spec.noise.rotation
        ));
    }
    Ok(sim)
}
