//! # mrrcal-solvers
//!
//! Generic least-squares and scalar-cost problems, and interchangeable back ends that
//! solve them. This crate knows nothing of robots: a problem is a residual vector
//! r(x) with, as capabilities, its Jacobian, a merit function, residual blocks and a
//! linearised model (see [`problem`], [`problem::LinearModelSource`]).
//!
//! Every back end is a folder with a [`backend::Backend`] implementation (name,
//! options) and a [`backend::Solve`] implementation for the problems that have the
//! capabilities it uses; it evaluates the problem only through the counting
//! [`evaluation::Evaluator`] (which also keeps the time budget), and returns a
//! [`record::SolverOutcome`] that [`backend::run_backend`] turns into the common
//! [`record::RunRecord`]. Set-up errors are [`error::SolverError`]; numerical
//! outcomes are a [`record::TerminationStatus`].
#![warn(missing_docs)]

mod argmin_observer;
pub mod backend;
pub mod bounds;
pub mod design;
pub mod error;
pub mod evaluation;
pub mod identifiability;
pub mod linalg;
pub mod options;
pub mod problem;
pub mod record;
pub mod registry;

pub mod cmaes;
pub mod ga;
pub mod ga_lm;
pub mod linear;
pub mod lm;
pub mod nelder_mead;
pub mod pso;
pub mod qp;
