//! The free parameters the data cannot see, and the problem with them held fixed.

use super::model::{tool_module, zero_offset_components};
use mrrcal_problems::calibration::CalibrationProblem;
use mrrcal_problems::params::ParameterLayout;
use mrrcal_problems::robot::Robot;
use mrrcal_solvers::identifiability::{select_identifiable, DropReason, Selection, DEFAULT_RANK_TOLERANCE};
use mrrcal_solvers::problem::{Jacobian, Matrix, Vector};

/// A free parameter the data cannot see, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct UnseenParameter {
    /// Its position in the problem's vector.
    pub position: usize,
    /// How outputs name it, with why: `m1.ds (redundant with base.yaw)`,
    /// `m3.ds (invisible)`.
    pub label: String,
}

/// The preference class of full parameter index `index` of `robot` (lower is kept
/// first when parameters are redundant, docs/model.md): the frame and the tool first
/// — their redundancy with the first and last modules is exact (rigid transforms
/// compose), so the modules keep only what the frame and tool cannot absorb — then
/// every module parameter alike, chosen by the column-pivoted QR's largest norm.
/// Preferring joint offsets among module parameters as a class of the QR was measured
/// worse: on arm6 distance data it left the fit 5× above the noise floor (0.083
/// against 0.018 mm on validation), because a redundancy at the nominal geometry is
/// first order only, and the better-conditioned choice absorbs the second-order
/// remainder; and MRR-1's module corrections carried over to a reassembled robot
/// (`calibrate --from`, tests/reconfiguration.rs) much worse — 6.0 mm before
/// re-identification against 10.5 mm nominal. The preference is therefore applied after
/// the QR, only where it cannot change the fit ([`offset_exchange`]: exact redundancies)
/// and only for chains of named joints; exchanging exact redundancies on MRR-1 gives the
/// same 6.0 mm, so unnamed module chains keep the QR's choice.
/// Joint compliances come last: a compliance whose load barely varies over the
/// postures is redundant with its joint's offset (and any that geometry can explain is
/// geometry), so it is the compliance that is fixed, "redundant with m3.ds".
fn preference(robot: &Robot, index: usize) -> usize {
    if index < 6 {
        return 0;
    }
    if index >= 6 + 6 * robot.modules.len() {
        return 2;
    }
    if Some((index - 6) / 6) == tool_module(robot) {
        0
    } else {
        1
    }
}

/// Largest unexplained part of a dropped parameter's unit-scaled column (the
/// least-squares residual on the kept columns, [`mrrcal_solvers::identifiability::Dropped`])
/// for its redundancy to count as exact: round-off, not a direction the data barely see.
pub const EXACT_REDUNDANCY: f64 = 1e-10;

/// A kept term may be exchanged for a joint offset only if its effect |cᵢ|·‖Jᵢ‖ in the
/// offset's combination is at least this share of the largest term's, so the exchange
/// cannot make the kept set much worse conditioned.
pub const EXCHANGE_SHARE: f64 = 0.1;

/// The kind of a module parameter for the exchange toward joint offsets: 0 a joint's
/// zero offset, 1 a length (`dx`, `dy`, `dz` not an offset), 2 another angle; `None`
/// for the frame, the tool and compliances (never exchanged).
fn module_kind(robot: &Robot, index: usize) -> Option<usize> {
    if index < 6 || index >= 6 + 6 * robot.modules.len() || preference(robot, index) != 1 {
        return None;
    }
    let (module, component) = ((index - 6) / 6, (index - 6) % 6);
    Some(
        if zero_offset_components(robot.modules[module].joint).contains(&component) {
            0
        } else if component < 3 {
            1
        } else {
            2
        },
    )
}

/// One exchange toward joint offsets, or `None` when there is none to make: a dropped
/// joint offset whose redundancy is exact ([`EXACT_REDUNDANCY`]) — its column of J is
/// a combination Σ cᵢ·Jᵢ of kept columns at every measurement — takes the place of
/// one of those kept terms, another angle before a length, the one of largest effect
/// (at least [`EXCHANGE_SHARE`] of the largest). Replacing Jₖ by Σ cᵢ·Jᵢ with cₖ ≠ 0
/// leaves the column span unchanged, so the fit, its residuals and every prediction
/// on these postures are the same; only the names carrying the correction change, to
/// the joint offset a controller applies (issue 11's preference order; `export-offsets`).
/// Only for robots whose modules are named joints (a URDF chain or named TOML
/// modules): an unnamed module chain is a modular robot whose corrections are
/// carried to other assemblies (`calibrate --from`), where the best-conditioned
/// choice carries over better (docs/model.md). Returns the new kept set.
fn offset_exchange(
    robot: &Robot,
    full: &[usize],
    jacobian: &Matrix,
    selection: &Selection,
) -> Option<Vec<usize>> {
    if robot.modules.iter().any(|m| m.names.name.is_none()) {
        return None;
    }
    for dropped in &selection.dropped {
        let DropReason::RedundantWith(terms) = &dropped.reason else {
            continue;
        };
        if module_kind(robot, full[dropped.column]) != Some(0) || dropped.unexplained > EXACT_REDUNDANCY {
            continue;
        }
        let effect = |(k, c): &(usize, f64)| c.abs() * jacobian.column(*k).norm();
        let largest = terms.iter().map(effect).fold(0.0, f64::max);
        let candidate = terms
            .iter()
            .filter(|t| effect(t) >= EXCHANGE_SHARE * largest)
            .filter_map(|t| {
                module_kind(robot, full[t.0])
                    .filter(|&kind| kind > 0)
                    .map(|kind| (kind, effect(t), t.0))
            })
            .max_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        if let Some((_, _, replaced)) = candidate {
            let mut kept: Vec<usize> = selection
                .kept
                .iter()
                .copied()
                .filter(|&k| k != replaced)
                .collect();
            kept.push(dropped.column);
            kept.sort_unstable();
            return Some(kept);
        }
    }
    None
}

/// The free parameters of `problem` the data cannot see: the identifiability analysis
/// of the Jacobian at x = 0 (QR with column pivoting of the column-scaled J in
/// preference order, rank tolerance [`DEFAULT_RANK_TOLERANCE`], `select_identifiable`)
/// keeps a subset of full numerical rank; these are the others, each invisible (no
/// measured quantity changes with it) or redundant with kept ones.
pub fn unseen_parameters(problem: &CalibrationProblem) -> Result<Vec<UnseenParameter>, String> {
    let layout = problem.layout();
    let x0 = Vector::zeros(layout.len());
    let jacobian = problem
        .jacobian(&x0)
        .map_err(|e| format!("identifiability analysis: {e}"))?;
    let full: Vec<usize> = layout.free_indices().to_vec();
    let priority: Vec<usize> = full.iter().map(|&i| preference(problem.robot(), i)).collect();
    let not_finite = || {
        format!(
            "{}: the Jacobian at the start is not finite",
            problem.dataset().name
        )
    };
    let mut selection =
        select_identifiable(&jacobian, DEFAULT_RANK_TOLERANCE, Some(&priority)).ok_or_else(not_finite)?;
    // Each exchange keeps one more joint offset and never drops one, so this ends.
    while let Some(kept) = offset_exchange(problem.robot(), &full, &jacobian, &selection) {
        // The same selection with this kept set first: the reasons of the dropped
        // parameters are those of the new set.
        let first: Vec<usize> = (0..full.len()).map(|k| usize::from(!kept.contains(&k))).collect();
        let exchanged =
            select_identifiable(&jacobian, DEFAULT_RANK_TOLERANCE, Some(&first)).ok_or_else(not_finite)?;
        if exchanged.kept != kept {
            break;
        }
        selection = exchanged;
    }
    if selection.kept.is_empty() {
        return Err(format!(
            "{}: the data cannot see any of the free parameters",
            problem.dataset().name
        ));
    }
    let name = |k: usize| layout.label(k);
    Ok(selection
        .dropped
        .iter()
        .map(|d| UnseenParameter {
            position: d.column,
            label: match &d.reason {
                DropReason::Invisible => format!("{} (invisible)", name(d.column)),
                DropReason::RedundantWith(terms) => {
                    let with: Vec<String> = terms.iter().map(|(k, _)| name(*k)).collect();
                    format!("{} (redundant with {})", name(d.column), with.join(", "))
                }
            },
        })
        .collect())
}

/// The problem with the parameters at `positions` held fixed at zero.
pub fn without(problem: &CalibrationProblem, positions: &[usize]) -> Result<CalibrationProblem, String> {
    let layout = problem.layout();
    let kept = layout
        .free_indices()
        .iter()
        .enumerate()
        .filter(|(k, _)| !positions.contains(k))
        .map(|(_, &i)| i);
    let layout = ParameterLayout::from_indices(layout.space().clone(), kept);
    CalibrationProblem::new(
        problem.robot().clone(),
        layout,
        problem.dataset().clone(),
        problem.weights(),
    )
    .map(|p| p.with_gravity(*problem.gravity()))
}

/// The note for parameters fixed because the data cannot see them.
pub fn fixed_note(labels: &[String]) -> String {
    format!(
        "fixed {} parameters the data cannot see (identifiability analysis of the Jacobian at the start in \
         preference order frame and tool, then the best-seen module parameters, a named joint's zero offset kept \
         where its redundancy is exact; rank tolerance {DEFAULT_RANK_TOLERANCE:e}): {}",
        labels.len(),
        labels.join(", ")
    )
}

/// The note for a run that leaves parameters the data cannot see free.
pub fn free_note(labels: &[String]) -> String {
    format!(
        "the data cannot see {} of the free parameters (e.g. {}; identifiability analysis at the start): their share of \
         the corrections is arbitrary, so this model fits these data but its modules may not carry over to another \
         assembly (calibrate --from); --unseen fix holds them at nominal",
        labels.len(),
        labels.join(", ")
    )
}
