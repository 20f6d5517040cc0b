//! Command-line options shared by several commands. They only convert into the
//! setup layer's clap-free types ([`crate::setup`]); docs/cli.md lists them.

use crate::error::CliError;
use crate::setup::{Knowledge, LossSpec, ModelPreset, ModelSpec, RobotSource, Unseen, WeightSpec};
use clap::Args;
use mrrcal_problems::gravity::Gravity;
use mrrcal_problems::io::measurements_csv::{AngleUnit, LengthUnit, ReadOptions, RotationFormat};
use mrrcal_problems::robot::Inertial;
use mrrcal_problems::three_point::ThreePointMethod;
use mrrcal_solvers::problem::{Loss, ScaledLoss};

/// Where the robot comes from: `--robot R` or `--urdf FILE [--base LINK] [--tip LINK]`.
#[derive(Args, Debug, Clone, Default)]
pub struct RobotArgs {
    /// Robot: a built-in name (mrr1, mrr1-reconfigured, arm6) or a robot TOML file.
    #[arg(long, conflicts_with = "urdf")]
    pub robot: Option<String>,
    /// Robot: the chain of a URDF file, imported in memory (see --base, --tip).
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<String>,
    /// With --urdf: the chain's first link (default: the URDF's root link).
    #[arg(long, value_name = "LINK", requires = "urdf")]
    pub base: Option<String>,
    /// With --urdf: the chain's last link (default: the only leaf reached through movable joints).
    #[arg(long, value_name = "LINK", requires = "urdf")]
    pub tip: Option<String>,
}

impl RobotArgs {
    /// The robot source, when one was given.
    pub fn given(&self) -> Option<RobotSource> {
        match (&self.robot, &self.urdf) {
            (Some(name), _) => Some(RobotSource::Named(name.clone())),
            (None, Some(file)) => Some(RobotSource::Urdf {
                file: file.clone(),
                base: self.base.clone(),
                tip: self.tip.clone(),
            }),
            (None, None) => None,
        }
    }

    /// The robot source; an error when neither `--robot` nor `--urdf` was given.
    pub fn source(&self) -> Result<RobotSource, CliError> {
        self.given()
            .ok_or_else(|| CliError::Usage("give the robot: --robot NAME|FILE.toml or --urdf FILE".into()))
    }
}

/// How measurement files are read (docs/measurements.md), shared by every command
/// that reads them.
#[derive(Args, Debug, Clone, Default)]
pub struct ColumnArgs {
    /// Joint columns, comma-separated, one per joint variable in q order, when they
    /// are named neither q1..qK nor by the robot's joint names.
    #[arg(long, value_delimiter = ',', value_name = "COLS")]
    pub joints: Option<Vec<String>>,
    /// The joint angles' unit: deg or rad. Default: deg for q1..qK, rad for joint names.
    #[arg(long, value_name = "deg|rad")]
    pub angles: Option<AngleUnit>,
    /// The unit of every length in the file (slides, positions, distances): m or mm. Default m.
    #[arg(long, value_name = "m|mm")]
    pub lengths: Option<LengthUnit>,
    /// The measured position's three columns, e.g. x1,y1,z1.
    #[arg(long, value_delimiter = ',', value_name = "X,Y,Z")]
    pub point: Option<Vec<String>>,
    /// The measured orientation's columns (9, 3 or 4, by --rotation-format).
    #[arg(long, value_delimiter = ',', value_name = "COLS")]
    pub rotation: Option<Vec<String>>,
    /// How --rotation and --relative-to orientations are written: matrix, rotvec,
    /// rpy (URDF's fixed-axis Rz·Ry·Rx, radians), quat-xyzw or quat-wxyz.
    #[arg(long, default_value = "matrix", value_name = "FORMAT")]
    pub rotation_format: RotationFormat,
    /// Express every measurement in the frame of a body measured in the same frame:
    /// its position columns, then its orientation in --rotation-format.
    #[arg(long, value_delimiter = ',', value_name = "COLS")]
    pub relative_to: Option<Vec<String>>,
    /// Drop rows with an empty field in a used column (named in a note) instead of refusing the file.
    #[arg(long)]
    pub skip_incomplete: bool,
    /// A column holding each row's σ of the measured position (weights w₁ = 1/σ per row).
    #[arg(long, value_name = "COL")]
    pub weight_column: Option<String>,
    /// The unit of --weight-column: m or mm. Default: that of --lengths.
    #[arg(long, value_name = "m|mm", requires = "weight_column")]
    pub weight_unit: Option<LengthUnit>,
}

impl ColumnArgs {
    /// The reader's options.
    pub fn options(&self) -> Result<ReadOptions, CliError> {
        let point = match &self.point {
            None => None,
            Some(cols) => Some(<[String; 3]>::try_from(cols.clone()).map_err(|c| {
                CliError::Usage(format!(
                    "--point: {} columns given, a position has three",
                    c.len()
                ))
            })?),
        };
        Ok(ReadOptions {
            joints: self.joints.clone(),
            angles: self.angles,
            lengths: self.lengths,
            point,
            rotation: self.rotation.clone(),
            rotation_format: self.rotation_format,
            relative_to: self.relative_to.clone(),
            skip_incomplete: self.skip_incomplete,
            weight_column: self.weight_column.clone(),
            weight_unit: self.weight_unit,
        })
    }
}

/// A command's defaults for the model options a user did not give.
#[derive(Debug, Clone, Copy)]
pub struct Defaults {
    /// `--frame`.
    pub frame: Knowledge,
    /// `--unseen`.
    pub unseen: Unseen,
}

impl Defaults {
    /// Measurement files: a tracker's frame is never the robot's base, and only the
    /// identifiable parameters are free (`calibrate`, `evaluate`, `compare` on files).
    pub const MEASURED: Defaults = Defaults {
        frame: Knowledge::Unknown,
        unseen: Unseen::Fix,
    };
    /// `analyze`: as measured, but the unseen parameters stay free, for the analysis
    /// to show them.
    pub const ANALYZE: Defaults = Defaults {
        frame: Knowledge::Unknown,
        unseen: Unseen::Free,
    };
    /// Built-in studies: simulated in the robot's own frame, every parameter free
    /// (lm steps in the visible directions), as they always were.
    pub const STUDY: Defaults = Defaults {
        frame: Knowledge::Known,
        unseen: Unseen::Free,
    };
}

/// The gravity load of the compliance model (docs/model.md), shared by the model
/// options and `simulate`.
#[derive(Args, Debug, Clone, Default)]
pub struct GravityArgs {
    /// A payload for the compliance model: its mass in kg and centre of mass in the tip
    /// frame in metres, MASS@X,Y,Z (e.g. 1.5@0,0,0.05).
    #[arg(long, value_name = "MASS@X,Y,Z", allow_hyphen_values = true)]
    pub payload: Option<String>,
    /// Gravitational acceleration in the robot's base frame, m/s², X,Y,Z (default
    /// 0,0,-9.81; also with an unknown measurement frame).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub gravity: Option<String>,
}

/// Three finite numbers `X,Y,Z`.
fn triple(text: &str, option: &str, what: &str) -> Result<[f64; 3], CliError> {
    let bad = || CliError::Usage(format!("{option}: '{text}' is not {what}"));
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(bad)?;
    values.try_into().map_err(|_| bad())
}

impl GravityArgs {
    /// The gravity field and payload (default: 9.81 m/s² along −z of the base, no payload).
    pub fn gravity(&self) -> Result<Gravity, CliError> {
        let mut gravity = Gravity::default();
        if let Some(text) = &self.gravity {
            gravity.vector = triple(text, "--gravity", "X,Y,Z in m/s² (e.g. 0,0,-9.81)")?.into();
        }
        if let Some(text) = &self.payload {
            let what = "MASS@X,Y,Z: a mass in kg >= 0 and a centre of mass in the tip frame in m (e.g. 1.5@0,0,0.05)";
            let bad = || CliError::Usage(format!("--payload: '{text}' is not {what}"));
            let (mass, com) = text.split_once('@').ok_or_else(bad)?;
            let mass = mass
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|m| m.is_finite() && *m >= 0.0)
                .ok_or_else(bad)?;
            let com = triple(com, "--payload", what).map_err(|_| bad())?;
            gravity.payload = Some(Inertial {
                mass,
                com: com.into(),
            });
        }
        Ok(gravity)
    }
}

/// The calibration model, shared by `calibrate`, `analyze`, `compare` and `evaluate`.
#[derive(Args, Debug, Clone, Default)]
pub struct ModelArgs {
    /// The model: registration (frame and tool only), joint-offsets (plus one zero
    /// offset per joint), full (every parameter; the default) or auto (the simplest of
    /// the three within one standard error of the best cross-validated error).
    #[arg(long, value_name = "PRESET")]
    pub model: Option<String>,
    /// The measurement frame: known (as in the robot file) or unknown (identify its six
    /// parameters base.*, started from a closed-form registration). Default: unknown for
    /// measurement files, known for built-in studies.
    #[arg(long, value_name = "known|unknown")]
    pub frame: Option<String>,
    /// Same as --frame unknown (kept from earlier versions).
    #[arg(long)]
    pub base_errors: bool,
    /// The tool (the robot's last module when it is fixed): known or unknown (identify
    /// tool.*). Default: unknown when the robot ends with a fixed module.
    #[arg(long, value_name = "known|unknown")]
    pub tool: Option<String>,
    /// Parameters to hold fixed, comma-separated: names (m2.dz, base.yaw, arm_3_joint.ds)
    /// or patterns (m3.*, *.dz).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Parameters to free beyond the model's, comma-separated (same forms as --fix).
    #[arg(long, value_delimiter = ',')]
    pub free: Vec<String>,
    /// Position weight w1 of the residual and fitness (Eq. 5.4), per metre.
    #[arg(long, conflicts_with = "sigma_pos")]
    pub w1: Option<f64>,
    /// Orientation weight w2 of the residual and fitness (Eq. 5.4), per radian.
    #[arg(long, conflicts_with = "sigma_rot")]
    pub w2: Option<f64>,
    /// σ of a measured coordinate, e.g. 0.2mm or 2e-4 (metres): w1 = 1/σ; or three
    /// values for the x, y, z axes of the measurement frame (0.1mm,0.1mm,0.3mm).
    #[arg(long, value_name = "LENGTH")]
    pub sigma_pos: Option<String>,
    /// σ of a measured rotation per axis, e.g. 0.1deg or 1e-3 (radians): w2 = 1/σ; or
    /// three values for the rotation vector's x, y, z components.
    #[arg(long, value_name = "ANGLE")]
    pub sigma_rot: Option<String>,
    /// The parameters the data cannot see: fix (hold them at nominal; the default of
    /// calibrate, evaluate and compare on files) or free (lm steps in the visible
    /// directions; the default of analyze and built-in studies).
    #[arg(long, value_name = "fix|free")]
    pub unseen: Option<String>,
    /// Same as --unseen fix (kept from earlier versions).
    #[arg(long)]
    pub auto_fix: bool,
    /// How three-point data is used: points (residual on the nine measured
    /// coordinates; default), kabsch (each measurement to a pose, least-squares
    /// rotation) or line-vectors (to a pose, the thesis's R_m = D_f D_o⁻¹, Eq. 3.53).
    #[arg(long, value_name = "METHOD")]
    pub three_point: Option<String>,
    /// Robust loss of the fit on each measurement's residual: linear (least squares;
    /// the default), huber, soft-l1 or cauchy (docs/statistics.md).
    #[arg(long, value_name = "LOSS")]
    pub loss: Option<String>,
    /// Scale S of the robust loss, in the residual's units (metres under unit weights):
    /// residuals well below S count as in least squares. Default: σ̂·√χ²(k, 0.99), σ̂ a
    /// robust noise estimate from fits under the loss (docs/statistics.md).
    #[arg(long, value_name = "S", requires = "loss")]
    pub loss_scale: Option<f64>,
    /// Add the compliance c of every revolute and prismatic joint that carries a mass
    /// (names m3.c, arm_3_joint.c; docs/model.md): the joint deflects by c·τ under the
    /// gravity load τ of the masses after it (mass/com keys, URDF `<inertial>`, --payload).
    #[arg(long)]
    pub compliance: bool,
    /// Gravity and payload of the compliance model.
    #[command(flatten)]
    pub load: GravityArgs,
}

fn choice<T>(
    value: Option<&str>,
    option: &str,
    parse: impl Fn(&str) -> Option<T>,
    names: &[&str],
) -> Result<Option<T>, CliError> {
    value
        .map(|v| {
            parse(v)
                .ok_or_else(|| CliError::Usage(format!("{option}: '{v}' is not one of {}", names.join(", "))))
        })
        .transpose()
}

/// A length with an optional unit (`0.2mm`, `2e-4m`, `2e-4`: metres), in metres.
pub fn parse_length(text: &str, option: &str) -> Result<f64, CliError> {
    parse_quantity(
        text,
        option,
        &[("mm", 1e-3), ("m", 1.0)],
        "a length such as 0.2mm or 2e-4 (m)",
    )
}

/// An angle with an optional unit (`0.1deg`, `1e-3rad`, `1e-3`: radians), in radians.
pub fn parse_angle(text: &str, option: &str) -> Result<f64, CliError> {
    parse_quantity(
        text,
        option,
        &[
            ("deg", std::f64::consts::PI / 180.0),
            ("mrad", 1e-3),
            ("rad", 1.0),
        ],
        "an angle such as 0.1deg or 1e-3 (rad)",
    )
}

/// `--sigma-pos` / `--sigma-rot`: one σ for every axis, or three (x, y, z of the
/// measurement frame).
#[derive(Debug, Clone, Copy, PartialEq)]
struct PerAxisSigma([f64; 3]);

impl PerAxisSigma {
    fn parse(
        text: &str,
        option: &str,
        one: fn(&str, &str) -> Result<f64, CliError>,
    ) -> Result<Self, CliError> {
        let values: Vec<f64> = text
            .split(',')
            .map(|v| one(v, option))
            .collect::<Result<_, _>>()?;
        match values[..] {
            [s] => Ok(PerAxisSigma([s; 3])),
            [x, y, z] => Ok(PerAxisSigma([x, y, z])),
            _ => Err(CliError::Usage(format!(
                "{option}: '{text}' has {} values; give one σ, or three (x, y, z)",
                values.len()
            ))),
        }
    }

    /// σ̄ = (σₓσ_yσ_z)^⅓: w = 1/σ̄, and the per-axis factors σ̄/σ make the rows 1/σ.
    fn geometric_mean(self) -> f64 {
        self.0.iter().product::<f64>().cbrt()
    }

    fn factors(self) -> [f64; 3] {
        self.0.map(|s| self.geometric_mean() / s)
    }

    /// The RMS σ per coordinate, √((σₓ² + σ_y² + σ_z²)/3): the noise floor's σ.
    fn rms(self) -> f64 {
        (self.0.iter().map(|s| s * s).sum::<f64>() / 3.0).sqrt()
    }
}

fn parse_quantity(text: &str, option: &str, units: &[(&str, f64)], what: &str) -> Result<f64, CliError> {
    let t = text.trim();
    let (number, scale) = units
        .iter()
        .find_map(|(unit, scale)| t.strip_suffix(unit).map(|n| (n, *scale)))
        .unwrap_or((t, 1.0));
    match number.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v * scale),
        _ => Err(CliError::Usage(format!("{option}: '{text}' is not {what} > 0"))),
    }
}

impl ModelArgs {
    /// The model spec, with the command's defaults for what was not given.
    pub fn spec(&self, defaults: Defaults) -> Result<ModelSpec, CliError> {
        let Defaults {
            frame: frame_default,
            unseen: unseen_default,
        } = defaults;
        let preset = choice(
            self.model.as_deref(),
            "--model",
            ModelPreset::parse,
            &ModelPreset::NAMES,
        )?
        .unwrap_or(ModelPreset::Full);
        let frame = choice(
            self.frame.as_deref(),
            "--frame",
            Knowledge::parse,
            &["known", "unknown"],
        )?;
        if self.base_errors && frame == Some(Knowledge::Known) {
            return Err(CliError::Usage("--base-errors contradicts --frame known".into()));
        }
        let frame = frame.unwrap_or(if self.base_errors {
            Knowledge::Unknown
        } else {
            frame_default
        });
        let tool = choice(
            self.tool.as_deref(),
            "--tool",
            Knowledge::parse,
            &["known", "unknown"],
        )?;
        let unseen = choice(
            self.unseen.as_deref(),
            "--unseen",
            |v| match v {
                "fix" => Some(Unseen::Fix),
                "free" => Some(Unseen::Free),
                _ => None,
            },
            &["fix", "free"],
        )?;
        if self.auto_fix && unseen == Some(Unseen::Free) {
            return Err(CliError::Usage("--auto-fix contradicts --unseen free".into()));
        }
        let unseen = unseen.unwrap_or(if self.auto_fix {
            Unseen::Fix
        } else {
            unseen_default
        });
        let three_point = choice(
            self.three_point.as_deref(),
            "--three-point",
            ThreePointMethod::parse,
            &ThreePointMethod::NAMES,
        )?
        .unwrap_or(ThreePointMethod::DEFAULT);
        let position = self
            .sigma_pos
            .as_deref()
            .map(|s| PerAxisSigma::parse(s, "--sigma-pos", parse_length))
            .transpose()?;
        let rotation = self
            .sigma_rot
            .as_deref()
            .map(|s| PerAxisSigma::parse(s, "--sigma-rot", parse_angle))
            .transpose()?;
        let weights = WeightSpec {
            position: position.map_or(self.w1.unwrap_or(1.0), |s| 1.0 / s.geometric_mean()),
            orientation: rotation.map_or(self.w2.unwrap_or(1.0), |s| 1.0 / s.geometric_mean()),
            sigma_position: position.map(|s| s.rms()),
            sigma_rotation: rotation.map(|s| s.rms()),
            position_axes: position.map_or([1.0; 3], |s| s.factors()),
            orientation_axes: rotation.map_or([1.0; 3], |s| s.factors()),
        };
        let loss = LossSpec {
            loss: self
                .loss
                .as_deref()
                .map(|l| {
                    l.parse::<Loss>()
                        .map_err(|e| CliError::Usage(format!("--loss: {e}")))
                })
                .transpose()?
                .unwrap_or(Loss::Linear),
            scale: self
                .loss_scale
                .map(|s| {
                    ScaledLoss::new(Loss::Linear, s)
                        .map(|l| l.scale)
                        .map_err(|e| CliError::Usage(format!("--loss-scale: {e}")))
                })
                .transpose()?,
        };
        let mut given = std::collections::BTreeSet::new();
        for (setting, present) in [
            ("model", self.model.is_some()),
            ("frame", self.frame.is_some() || self.base_errors),
            ("tool", self.tool.is_some()),
            ("unseen", self.unseen.is_some() || self.auto_fix),
            ("loss", self.loss.is_some()),
            ("compliance", self.compliance),
        ] {
            if present {
                given.insert(setting);
            }
        }
        Ok(ModelSpec {
            given,
            preset,
            frame,
            tool,
            fix: self.fix.clone(),
            free: self.free.clone(),
            weights,
            unseen,
            three_point,
            loss,
            compliance: self.compliance,
            gravity: self.load.gravity()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantities_with_units() {
        assert!((parse_length("0.2mm", "x").unwrap() - 2e-4).abs() < 1e-18);
        assert_eq!(parse_length("2e-4", "x").unwrap(), 2e-4);
        assert_eq!(parse_length("3m", "x").unwrap(), 3.0);
        assert!((parse_angle("0.1deg", "x").unwrap() - 0.1f64.to_radians()).abs() < 1e-18);
        assert_eq!(parse_angle("2mrad", "x").unwrap(), 2e-3);
        for bad in ["", "mm", "-1mm", "0", "nan", "1e400", "2 furlongs"] {
            assert!(parse_length(bad, "--sigma-pos").is_err(), "{bad}");
        }
    }
}
