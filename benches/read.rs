//! Reading measurement files (docs/measurements.md), 10⁵ rows: a simulated position file and a
//! pose file as `simulate` writes them (`q1..qK`, degrees, matrices), and a
//! motion-capture-style file (joints by name, rpy orientation, a base body for
//! `--relative-to`, extra columns); and the position file at 10⁶ rows. Goal: linear
//! time, 10⁶ position rows in under 2 s (issue 14). Quick mode (as CI runs it):
//! `cargo bench --workspace -- --warm-up-time 1 --measurement-time 2`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mrrcal_problems::builtin;
use mrrcal_problems::io::measurements_csv::{self, ReadOptions, RotationFormat};
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::robot::Robot;
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};
use std::fmt::Write;
use std::hint::black_box;
use std::time::Duration;

const ROWS: usize = 100_000;
/// The size of the goal: 10⁶ position rows.
const MILLION: usize = 1_000_000;

fn simulated(robot: &Robot, kind: MeasurementKind, rows: usize) -> String {
    let spec = SimulationSpec {
        kind,
        poses: rows,
        validation_poses: 0,
        error_sigma: 0.001,
        base_errors: false,
        noise: Noise {
            position: 1e-5,
            rotation: 1e-5,
        },
        seed: 7,
    };
    measurements_csv::write(
        &simulate(robot, None, &spec).expect("MRR-1 simulates").data,
        robot,
    )
}

/// MRR-1 with joint names, and a file in the shape of a motion-capture export.
fn motion_capture() -> (Robot, String, ReadOptions) {
    let mut robot = builtin::mrr1();
    for (i, m) in robot.modules.iter_mut().enumerate() {
        m.names.name = Some(format!("joint_{}", i + 1));
    }
    let mut text = String::from(
        "x1,y1,z1,phix1,phiy1,phiz1,joint_3,joint_1,joint_2,xb,yb,zb,phixb,phiyb,phizb,t,pose_std_mm\n",
    );
    for i in 0..ROWS {
        let a = i as f64 * 1e-4;
        writeln!(
            text,
            "{},{},{},{},{},{},{},{},{},1.06,0.384,0.05,3.13,0.02,1.2,{},0.4",
            0.5 + a.sin(),
            0.2 * a.cos(),
            0.8 - 0.1 * a,
            0.1 * a.sin(),
            -0.2,
            a.cos(),
            0.1 + 0.1 * (a * 3.0).sin(),
            (a * 7.0).sin(),
            (a * 5.0).cos(),
            1.7e9 + a
        )
        .expect("writes to a string");
    }
    let columns = |c: &[&str]| c.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let options = ReadOptions {
        point: Some(["x1", "y1", "z1"].map(String::from)),
        rotation: Some(columns(&["phix1", "phiy1", "phiz1"])),
        rotation_format: RotationFormat::Rpy,
        relative_to: Some(columns(&["xb", "yb", "zb", "phixb", "phiyb", "phizb"])),
        weight_column: Some("pose_std_mm".into()),
        ..ReadOptions::default()
    };
    (robot, text, options)
}

fn read(c: &mut Criterion) {
    let robot = builtin::mrr1();
    let mut group = c.benchmark_group("read");
    group.throughput(Throughput::Elements(ROWS as u64));
    for kind in [MeasurementKind::Position, MeasurementKind::Pose] {
        let text = simulated(&robot, kind, ROWS);
        group.bench_function(format!("{} 1e5 rows", kind.as_str()), |b| {
            b.iter(|| {
                black_box(measurements_csv::parse(black_box(&text), "data.csv", &robot).expect("reads"))
            })
        });
    }
    let (named, text, options) = motion_capture();
    group.bench_function("motion capture 1e5 rows (names, rpy, relative-to)", |b| {
        b.iter(|| {
            black_box(measurements_csv::read(black_box(&text), "data.csv", &named, &options).expect("reads"))
        })
    });
    group.finish();
    let text = simulated(&robot, MeasurementKind::Position, MILLION);
    let mut group = c.benchmark_group("read");
    group.throughput(Throughput::Elements(MILLION as u64));
    group.bench_function("position 1e6 rows", |b| {
        b.iter(|| black_box(measurements_csv::parse(black_box(&text), "data.csv", &robot).expect("reads")))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = read
}
criterion_main!(benches);
