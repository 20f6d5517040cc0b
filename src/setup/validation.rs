//! Validation that tells the truth: a seeded hold-out split of the data when no
//! validation file is given (`--holdout 25%`), and the validation poses that lie
//! outside the joint ranges the identification data covered (extrapolation).

use mrrcal_problems::joint::VariableKind;
use mrrcal_problems::measurement::Dataset;
use mrrcal_problems::robot::Robot;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Parse a `--holdout` value: a percentage (`25%`) or a fraction (`0.25`), in (0, 1).
pub fn parse_fraction(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let value = match t.strip_suffix('%') {
        Some(p) => p.trim().parse::<f64>().map(|v| v / 100.0),
        None => t.parse::<f64>(),
    };
    match value {
        Ok(v) if v > 0.0 && v < 1.0 => Ok(v),
        _ => Err(format!(
            "--holdout: '{text}' is not a share of the data between 0 and 100 % (e.g. 25% or 0.25)"
        )),
    }
}

/// `data` split into identification and held-out measurements: a share `fraction`
/// (rounded up, at least one, leaving at least one) chosen by a shuffle from
/// `ChaCha8Rng::seed_from_u64(seed)`, both parts kept in file order.
pub fn holdout(data: &Dataset, fraction: f64, seed: u64) -> Result<(Dataset, Dataset), String> {
    let n = data.measurements.len();
    if n < 2 {
        return Err(format!(
            "--holdout: {} has {n} measurement(s); a split needs at least 2",
            data.name
        ));
    }
    let held = ((fraction * n as f64).ceil() as usize).clamp(1, n - 1);
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let mut is_held = vec![false; n];
    for &i in &order[..held] {
        is_held[i] = true;
    }
    let part = |keep: bool, suffix: &str| Dataset {
        kind: data.kind,
        name: format!("{} ({suffix})", data.name),
        measurements: data
            .measurements
            .iter()
            .zip(&is_held)
            .filter(|(_, h)| **h == keep)
            .map(|(m, _)| m.clone())
            .collect(),
    };
    Ok((
        part(false, &format!("{} of {n} kept for identification", n - held)),
        part(true, &format!("{held} of {n} held out, seed {seed}")),
    ))
}

/// Every joint configuration of a dataset (the second one of a pair too).
fn configurations(data: &Dataset) -> impl Iterator<Item = (usize, &[f64])> {
    data.measurements.iter().flat_map(|m| {
        let second = m.observation.second_configuration().map(|q_b| (m.line, q_b));
        std::iter::once((m.line, m.q.as_slice())).chain(second)
    })
}

/// The validation measurements within the joint ranges `data` covered, and a note
/// naming the others; `None` when every validation pose lies within them.
pub fn within_ranges(robot: &Robot, data: &Dataset, validation: &Dataset) -> Option<(Dataset, String)> {
    let k = robot.num_joint_variables();
    let mut low = vec![f64::INFINITY; k];
    let mut high = vec![f64::NEG_INFINITY; k];
    for (_, q) in configurations(data) {
        for (j, v) in q.iter().enumerate() {
            low[j] = low[j].min(*v);
            high[j] = high[j].max(*v);
        }
    }
    let names = variable_names(robot);
    let kinds = robot.variable_kinds();
    let show = |j: usize, v: f64| match kinds[j] {
        VariableKind::Angle => format!("{:.1}°", v.to_degrees()),
        VariableKind::Length => format!("{:.4} m", v),
    };
    let outside = |q: &[f64]| -> Option<String> {
        q.iter().enumerate().find_map(|(j, &v)| {
            let margin = 1e-9 * (1.0 + v.abs());
            if v > high[j] + margin {
                Some(format!("{} {} > {} seen", names[j], show(j, v), show(j, high[j])))
            } else if v < low[j] - margin {
                Some(format!("{} {} < {} seen", names[j], show(j, v), show(j, low[j])))
            } else {
                None
            }
        })
    };
    let mut kept = Vec::new();
    let mut flagged = Vec::new();
    for m in &validation.measurements {
        let second = m.observation.second_configuration().and_then(outside);
        match outside(&m.q).or(second) {
            Some(why) => flagged.push(format!("line {}, {why}", m.line)),
            None => kept.push(m.clone()),
        }
    }
    if flagged.is_empty() {
        return None;
    }
    let note = format!(
        "extrapolation: {} of {} validation poses lie outside the joint ranges of the identification data ({}{}); \
         the accuracy table also shows the error without them",
        flagged.len(),
        validation.measurements.len(),
        flagged.iter().take(5).cloned().collect::<Vec<_>>().join("; "),
        if flagged.len() > 5 { "; …" } else { "" }
    );
    Some((
        Dataset {
            kind: validation.kind,
            name: format!("{} (within the identification ranges)", validation.name),
            measurements: kept,
        },
        note,
    ))
}

/// A name per joint variable: the module's name (`name.1`, `name.2` for a module with
/// several variables), or `q<k>`.
pub fn variable_names(robot: &Robot) -> Vec<String> {
    let mut out = Vec::new();
    for module in &robot.modules {
        let count = module.joint.variables().len();
        for v in 0..count {
            let k = out.len() + 1;
            out.push(match (&module.names.name, count) {
                (Some(name), 1) => name.clone(),
                (Some(name), _) => format!("{name}.{}", v + 1),
                (None, _) => format!("q{k}"),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use mrrcal_problems::builtin;
    use mrrcal_problems::measurement::{Measurement, MeasurementKind, Observation};
    use nalgebra::Vector3;

    fn dataset(qs: &[[f64; 3]]) -> Dataset {
        Dataset {
            kind: MeasurementKind::Position,
            name: "d.csv".into(),
            measurements: qs
                .iter()
                .enumerate()
                .map(|(i, q)| Measurement {
                    line: i + 2,
                    q: q.to_vec(),
                    observation: Observation::Position(Vector3::zeros()),
                    sigma: None,
                })
                .collect(),
        }
    }

    #[test]
    fn holdout_is_seeded_disjoint_and_complete() {
        let qs: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 0.0, 0.0]).collect();
        let data = dataset(&qs);
        let (fit, held) = holdout(&data, 0.25, 7).unwrap();
        assert_eq!((fit.measurements.len(), held.measurements.len()), (7, 3));
        let mut lines: Vec<usize> = fit
            .measurements
            .iter()
            .chain(&held.measurements)
            .map(|m| m.line)
            .collect();
        lines.sort_unstable();
        assert_eq!(lines, (2..12).collect::<Vec<_>>());
        assert_eq!(holdout(&data, 0.25, 7).unwrap().1, held);
        assert_ne!(holdout(&data, 0.25, 8).unwrap().1, held);
        assert_eq!(parse_fraction("25%").unwrap(), 0.25);
        assert!(
            parse_fraction("100%").is_err() && parse_fraction("0").is_err() && parse_fraction("x").is_err()
        );
    }

    #[test]
    fn extrapolated_validation_poses_are_named() {
        let robot = builtin::mrr1();
        let data = dataset(&[[0.0, 0.0, 0.1], [0.5, 0.2, 0.2]]);
        let validation = dataset(&[[0.25, 0.1, 0.15], [0.6, 0.1, 0.15]]);
        let (inside, note) = within_ranges(&robot, &data, &validation).unwrap();
        assert_eq!(inside.measurements.len(), 1);
        assert!(note.contains("line 3, q1 34.4° > 28.6° seen"), "{note}");
        assert!(within_ranges(&robot, &data, &data).is_none());
    }
}
