//! # mrrcal
//!
//! Kinematic calibration of modular reconfigurable robots (Lin 2008) and a bench
//! that compares optimizers on it. This crate is the command line, the comparison
//! runs and the reports; the generic problem and back ends are in `mrrcal-solvers`,
//! the robot model and file formats in `mrrcal-problems`.
#![warn(missing_docs)]

/// `print!` to stdout that ignores a closed pipe (`mrrcal … | head`) instead of panicking.
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($arg)*);
    }};
}

/// `println!` to stdout that ignores a closed pipe.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

pub mod analysis;
pub mod args;
pub mod calibration_run;
pub mod cli;
pub mod commands;
pub mod compare;
pub mod error;
pub mod inputs;
pub mod noise;
pub mod output;
pub mod report;
pub mod setup;
