//! What `calibrate` and `evaluate` print: the solver's brief line, the accuracy in mm
//! and degrees on every dataset with a verdict against the noise floor, and the
//! notes of the setup and of the back end.

use crate::calibration_run::{BeforeAfter, CalibrationRun};
use crate::setup::SetupRecord;
use mrrcal_problems::accuracy::Accuracy;
use mrrcal_problems::measurement::MeasurementKind;
use serde::Serialize;

/// The measurement noise a verdict is judged against.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NoiseFloor {
    /// σ of one measured coordinate (m).
    pub sigma_position: f64,
    /// Whether σ was given (`--sigma-pos`) or estimated from the residuals.
    pub estimated: bool,
    /// The kind of the measurements (sets the expected error of a noise-only model).
    #[serde(skip)]
    pub kind: MeasurementKind,
}

impl NoiseFloor {
    /// The RMS position error of a model that is exact, on held-out measurements:
    /// √3·σ for a 3-D point (positions, poses, three-point centres), σ for a distance.
    pub fn expected_rms(&self) -> f64 {
        match self.kind {
            MeasurementKind::Distance => self.sigma_position,
            _ => 3f64.sqrt() * self.sigma_position,
        }
    }

    /// Against a given σ: "at the noise floor" within 25 %, else how many times above
    /// it. Against an estimated σ̂ the same ratio says only how the held-out error
    /// compares with the fit's own residual level: σ̂ contains whatever the model
    /// leaves out, so it is the noise floor only when the model is complete.
    pub fn verdict(&self, rms_position: f64) -> String {
        let ratio = rms_position / self.expected_rms();
        let mm = self.sigma_position * 1e3;
        let (floor, sigma) = if self.estimated {
            (
                "the fit's residual level",
                format!("σ̂ {mm:.3} mm from the residuals; the noise floor only if the model is complete"),
            )
        } else {
            ("the noise floor", format!("σ given {mm:.3} mm"))
        };
        if !ratio.is_finite() {
            format!("no verdict ({sigma})")
        } else if ratio <= 1.25 {
            format!("at {floor} ({sigma})")
        } else {
            format!("{ratio:.1}× {floor} ({sigma})")
        }
    }
}

fn mm(v: f64) -> String {
    format!("{:>10.4}", v * 1e3)
}

fn deg(v: Option<f64>) -> String {
    v.map(|v| format!("{:>10.4}", v.to_degrees()))
        .unwrap_or_else(|| format!("{:>10}", "-"))
}

fn rows(label: &str, ba: &BeforeAfter) -> String {
    let line = |label: &str, when: &str, a: &Accuracy| {
        format!(
            "{label:<40}{when:<8}{}{}{}{}\n",
            mm(a.rms_position),
            mm(a.max_position),
            deg(a.rms_orientation),
            deg(a.max_orientation)
        )
    };
    line(label, "before", &ba.before) + &line("", "after", &ba.after)
}

/// The datasets of the accuracy table, labelled: the fit, the validation, and the
/// validation poses within the fit's ranges when some lie outside (the Markdown
/// report shows the same rows).
pub fn accuracy_rows(run: &CalibrationRun) -> Vec<(String, &BeforeAfter)> {
    let mut out = vec![(format!("fit, {} poses", run.data.after.count), &run.data)];
    if let Some(v) = &run.validation {
        out.push((format!("validation, {} held-out poses", v.after.count), v));
    }
    if let Some(v) = &run.validation_in_range {
        out.push((format!("  of which {} within the fit's ranges", v.after.count), v));
    }
    out
}

/// The verdict line under the accuracy table: the validation error against the noise
/// floor, or that the fit error is optimistic without held-out data; None with
/// validation data but no noise floor.
pub fn verdict(run: &CalibrationRun, noise: Option<&NoiseFloor>) -> Option<String> {
    match (noise, &run.validation) {
        (Some(n), Some(v)) => Some(format!(
            "validation: RMS {:.3} mm, max {:.3} mm, before {:.3} mm — {}",
            v.after.rms_position * 1e3,
            v.after.max_position * 1e3,
            v.before.rms_position * 1e3,
            n.verdict(v.after.rms_position)
        )),
        (_, None) => Some(
            "no held-out data: the fit error is optimistic (give --validation FILE, or --holdout 25% to hold out part \
             of --data)"
                .into(),
        ),
        (None, Some(_)) => None,
    }
}

/// The accuracy table and verdicts of a run.
pub fn accuracy_table(run: &CalibrationRun, noise: Option<&NoiseFloor>) -> String {
    let mut out = format!(
        "{:<48}{:>10}{:>10}{:>10}{:>10}\n",
        "accuracy (mm, degrees)", "RMS pos", "max pos", "RMS rot", "max rot"
    );
    for (label, ba) in accuracy_rows(run) {
        out.push_str(&rows(&label, ba));
    }
    if let Some(line) = verdict(run, noise) {
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// The warning for a fit with no degree of freedom left: `values` measured values
/// (residual rows) for `parameters` free parameters from `measurements` measurements.
/// The data can see at most as many parameters as they have values, so the fit passes
/// through every measurement, its error is 0 whatever the model, σ cannot be estimated
/// (σ̂² = ‖r‖²/(m − p)), and which parameters are kept is decided by the count of the
/// data as much as by the robot. The advice is m = 2p, where the fit error is √½ of the
/// noise σ (E‖r‖² = (m − p)σ²).
pub fn interpolation_warning(values: usize, parameters: usize, measurements: usize) -> String {
    let per_measurement = values / measurements.max(1);
    format!(
        "{values} measured values ({measurements} measurements) for {parameters} free parameters: the fit passes \
         through every measurement, so its error says nothing about the model and no standard error can be \
         estimated, and the data could see no more parameters than they have values. Measure \
         more postures (about {} for {parameters} parameters, twice as many values as parameters) or choose a \
         smaller --model",
        (2 * parameters).div_ceil(per_measurement.max(1))
    )
}

/// Say the setup's warnings loudly: one `warning:` line each on stderr (the summary
/// and notes go to stdout).
pub fn warn(setup: &SetupRecord) {
    for w in &setup.warnings {
        eprintln!("warning: {w}");
    }
}

/// The warning for validation data that are probably in another measurement frame
/// than the identification data (another session: the tracker or the robot moved),
/// with the frame identified from the identification data only: the validation error
/// is more than [`FOREIGN_FRAME_RATIO`] times the fit's, before calibration as after.
pub fn foreign_frame_warning(run: &CalibrationRun) -> Option<String> {
    let v = run.validation.as_ref()?;
    let d = &run.data;
    let ratio = |v: &Accuracy, d: &Accuracy| v.rms_position / d.rms_position;
    (ratio(&v.after, &d.after) > FOREIGN_FRAME_RATIO && ratio(&v.before, &d.before) > FOREIGN_FRAME_RATIO).then(|| {
        format!(
            "the validation error ({:.3} mm RMS) is {:.0}× the fit's ({:.3} mm), and {:.0}× before calibration: the \
             validation measurements are probably in another frame (the tracker or the robot moved between sessions). \
             Express both files in a body fixed to the robot's base (--relative-to), or check the model with \
             `mrrcal evaluate`, which registers the frame again",
            v.after.rms_position * 1e3,
            ratio(&v.after, &d.after),
            d.after.rms_position * 1e3,
            ratio(&v.before, &d.before)
        )
    })
}

/// See [`foreign_frame_warning`].
pub const FOREIGN_FRAME_RATIO: f64 = 5.0;

/// The whole console summary of a calibration run.
pub fn summary(run: &CalibrationRun, noise: Option<&NoiseFloor>) -> String {
    let r = &run.record;
    let mut out = format!("solver {}\n\n", r.brief());
    out.push_str(&accuracy_table(run, noise));
    let setup_notes = run.setup.iter().flat_map(|s| &s.notes);
    for note in setup_notes.chain(&r.notes) {
        out.push_str(&format!("note: {note}\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts_against_the_noise_floor() {
        let floor = NoiseFloor {
            sigma_position: 1e-5,
            estimated: true,
            kind: MeasurementKind::Position,
        };
        assert!(floor
            .verdict(1.8e-5)
            .starts_with("at the fit's residual level (σ̂ 0.010 mm from the residuals"));
        assert!(floor
            .verdict(1.732e-4)
            .starts_with("10.0× the fit's residual level"));
        let given = NoiseFloor {
            estimated: false,
            ..floor
        };
        assert_eq!(given.verdict(1.8e-5), "at the noise floor (σ given 0.010 mm)");
        assert!(given.verdict(1.732e-4).starts_with("10.0× the noise floor"));
        let distance = NoiseFloor {
            kind: MeasurementKind::Distance,
            ..floor
        };
        assert_eq!(distance.expected_rms(), 1e-5);
    }
}
