//! How a measurement file is to be read (docs/measurements.md options `--joints`, `--angles`,
//! `--lengths`, `--point`, `--rotation`, `--rotation-format`, `--relative-to`,
//! `--skip-incomplete`, `--weight-column`). Free of any command-line parser: the
//! values parse from the option texts with [`std::str::FromStr`].

use std::fmt;
use std::str::FromStr;

/// The unit of the joint angles in a file (`--angles deg|rad`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AngleUnit {
    /// Degrees (docs/measurements.md default for `q1..qK` columns).
    Degrees,
    /// Radians (default for columns named by joint, the ROS convention).
    Radians,
}

impl AngleUnit {
    /// Radians per unit.
    pub fn to_radians(self) -> f64 {
        match self {
            AngleUnit::Degrees => std::f64::consts::PI / 180.0,
            AngleUnit::Radians => 1.0,
        }
    }

    /// The other unit (for the "angles look like …" check).
    pub fn other(self) -> Self {
        match self {
            AngleUnit::Degrees => AngleUnit::Radians,
            AngleUnit::Radians => AngleUnit::Degrees,
        }
    }

    /// Name as on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            AngleUnit::Degrees => "deg",
            AngleUnit::Radians => "rad",
        }
    }

    /// Name in prose ("degrees").
    pub fn word(self) -> &'static str {
        match self {
            AngleUnit::Degrees => "degrees",
            AngleUnit::Radians => "radians",
        }
    }
}

/// The unit of lengths in a file (`--lengths m|mm`): joint slides, measured positions,
/// sphere centres, distances, the body of `--relative-to` and the weight column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthUnit {
    /// Metres (docs/measurements.md default).
    Metres,
    /// Millimetres.
    Millimetres,
}

impl LengthUnit {
    /// Metres per unit.
    pub fn to_metres(self) -> f64 {
        match self {
            LengthUnit::Metres => 1.0,
            LengthUnit::Millimetres => 1e-3,
        }
    }

    /// The other unit (for the "slides look like …" check).
    pub fn other(self) -> Self {
        match self {
            LengthUnit::Metres => LengthUnit::Millimetres,
            LengthUnit::Millimetres => LengthUnit::Metres,
        }
    }

    /// Name as on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            LengthUnit::Metres => "m",
            LengthUnit::Millimetres => "mm",
        }
    }

    /// Name in prose ("metres").
    pub fn word(self) -> &'static str {
        match self {
            LengthUnit::Metres => "metres",
            LengthUnit::Millimetres => "millimetres",
        }
    }
}

/// How an orientation is written in a file (`--rotation-format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RotationFormat {
    /// Nine columns, the rotation matrix row-major (`r11,r12,…,r33`).
    #[default]
    Matrix,
    /// Three columns, the rotation vector φ (R = exp(φ̃), radians).
    RotationVector,
    /// Three columns `phix,phiy,phiz`, URDF's fixed-axis roll-pitch-yaw in radians:
    /// R = Rz(phiz)·Ry(phiy)·Rx(phix).
    Rpy,
    /// Four columns `qx,qy,qz,qw` (a unit quaternion, scalar last).
    QuatXyzw,
    /// Four columns `qw,qx,qy,qz` (a unit quaternion, scalar first).
    QuatWxyz,
}

impl RotationFormat {
    /// Every format, in the order of the command line's help.
    pub const ALL: [RotationFormat; 5] = [
        RotationFormat::Matrix,
        RotationFormat::RotationVector,
        RotationFormat::Rpy,
        RotationFormat::QuatXyzw,
        RotationFormat::QuatWxyz,
    ];

    /// Number of columns an orientation takes.
    pub fn columns(self) -> usize {
        match self {
            RotationFormat::Matrix => 9,
            RotationFormat::RotationVector | RotationFormat::Rpy => 3,
            RotationFormat::QuatXyzw | RotationFormat::QuatWxyz => 4,
        }
    }

    /// Name as on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            RotationFormat::Matrix => "matrix",
            RotationFormat::RotationVector => "rotvec",
            RotationFormat::Rpy => "rpy",
            RotationFormat::QuatXyzw => "quat-xyzw",
            RotationFormat::QuatWxyz => "quat-wxyz",
        }
    }
}

/// An option value that is not one of the accepted names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownValue {
    /// The text given.
    pub given: String,
    /// The accepted names.
    pub expected: &'static str,
}

impl fmt::Display for UnknownValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "'{}' is not one of {}", self.given, self.expected)
    }
}

impl std::error::Error for UnknownValue {}

fn unknown(given: &str, expected: &'static str) -> UnknownValue {
    UnknownValue {
        given: given.to_string(),
        expected,
    }
}

impl FromStr for AngleUnit {
    type Err = UnknownValue;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "deg" => Ok(AngleUnit::Degrees),
            "rad" => Ok(AngleUnit::Radians),
            _ => Err(unknown(s, "deg, rad")),
        }
    }
}

impl FromStr for LengthUnit {
    type Err = UnknownValue;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "m" => Ok(LengthUnit::Metres),
            "mm" => Ok(LengthUnit::Millimetres),
            _ => Err(unknown(s, "m, mm")),
        }
    }
}

impl FromStr for RotationFormat {
    type Err = UnknownValue;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RotationFormat::ALL
            .into_iter()
            .find(|f| f.as_str() == s)
            .ok_or_else(|| unknown(s, "matrix, rotvec, rpy, quat-xyzw, quat-wxyz"))
    }
}

/// How to read a measurement file. `Default` reads as docs/measurements.md says without options.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadOptions {
    /// `--joints a,b,c`: the column of each joint variable, in q order (all K of them).
    pub joints: Option<Vec<String>>,
    /// `--angles`: the joints' angle unit; `None` = degrees for `q1..qK` columns,
    /// radians for columns named by joint or mapped by `--joints`.
    pub angles: Option<AngleUnit>,
    /// `--lengths`: the unit of every length in the file; `None` = metres.
    pub lengths: Option<LengthUnit>,
    /// `--point x,y,z`: the measured position columns (makes the file a position file,
    /// or with `rotation` a pose file).
    pub point: Option<[String; 3]>,
    /// `--rotation COLS`: the measured orientation, `rotation_format.columns()`
    /// columns (makes the file a pose file).
    pub rotation: Option<Vec<String>>,
    /// `--rotation-format`: how `rotation` and the orientation of `relative_to` are
    /// written (the default `r11..r33` columns are always a matrix).
    pub rotation_format: RotationFormat,
    /// `--relative-to COLS`: the pose of a body (three position columns, then the
    /// orientation in `rotation_format`) in the same frame as the measurements;
    /// every measurement is expressed in that body's frame, row by row.
    pub relative_to: Option<Vec<String>>,
    /// `--skip-incomplete`: drop rows with an empty field in a used column (with a
    /// note) instead of refusing the file.
    pub skip_incomplete: bool,
    /// `--weight-column NAME`: the standard deviation σ of each row's measured
    /// position.
    pub weight_column: Option<String>,
    /// `--weight-unit`: the unit of the weight column; `None` = that of `lengths`
    /// (tracker exports often give positions in metres and their spread in mm).
    pub weight_unit: Option<LengthUnit>,
}
