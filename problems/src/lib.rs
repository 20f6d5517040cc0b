//! # mrrcal-problems
//!
//! The robot side of mrrcal: the six-parameter kinematic model of modular
//! reconfigurable robots (Lin 2008, ch. 3), the error parameters Δg (ch. 4), the
//! measurement models, the calibration residual as a generic problem of
//! `mrrcal-solvers`, built-in robots, simulation, and the file formats of docs/robot-toml.md, docs/measurements.md.
#![warn(missing_docs)]

pub mod accuracy;
pub mod builtin;
pub mod calibration;
pub mod gravity;
pub mod io;
pub mod joint;
pub mod kinematics;
pub mod linear_model;
pub mod measurement;
pub mod params;
pub mod reconfiguration;
pub mod registration;
pub mod robot;
pub mod rotation;
pub mod simulate;
pub mod three_point;
pub mod urdf;
