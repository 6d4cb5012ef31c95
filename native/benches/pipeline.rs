//! The quasi-static deviation pipeline on a 100,000-point toolpath
//! (`cargo bench -p robomach --bench pipeline`; `RAYON_NUM_THREADS=1` for one core).
//!
//! Toolpath: a zig-zag raster of CL points 1 mm apart (lines along x, 0.9 mm step-over) over a
//! 300 x 300 mm area of a level table at (1.9, 0, 0.65) m in the GP225 base, tool vertical,
//! 0.3 m TCP along the flange z axis. Cut: Sandvik R390 D16 (2 teeth) in al7075-t6, a_p 10 mm,
//! a_e 1 mm, down milling, 11000 rpm, 1980 mm/min; force history of 32 samples per tooth period
//! and 16 axial slices.
//!
//! Benchmarks (10 samples each): `poses_along_path` alone (sequential), `deviations` alone
//! (rayon, the thread count is part of the id), and the whole analysis `force_history` +
//! `poses_along_path` + `deviations` + `summarize` (CL points are built directly, no resampling).
//! Target (issue): 100,000 points end to end <= 2 s on one core.

use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;
use robomach::cell::Cell;
use robomach::deviation::PointStatus;
use robomach::milling_forces::{CuttingConditions, Engagement, Material, MillingMode, Tool, force_history};
use robomach::quasi_static::{DeviationModel, OperationForces, PathSettings, deviations, poses_along_path, summarize};
use robomach::robot::{Joints, Robot};
use robomach::toolpath::{ClPoint, MotionKind};
use std::hint::black_box;
use std::time::Duration;

const N_POINTS: usize = 100_000;
const SPACING: f64 = 1e-3;
const STEP_OVER: f64 = 0.9e-3;
const SIDE: f64 = 0.3;
const RPM: f64 = 11000.0;
const FEED: f64 = 1.980 / 60.0; // 1980 mm/min [m/s]
const SAMPLES: usize = 32;
const SLICES: usize = 16;

/// Zig-zag raster centred on the part origin: lines along x of 300 segments of 1 mm, joined by
/// 0.9 mm step-overs along +y, cut at `N_POINTS` points (about 332 lines, 299 mm in y).
fn raster() -> Vec<ClPoint> {
    let per_line = (SIDE / SPACING).round() as usize; // segments per line
    let mut pts = Vec::with_capacity(N_POINTS);
    let mut s = 0.0;
    let mut line = 0usize;
    let mut last: Option<Vector3<f64>> = None;
    while pts.len() < N_POINTS {
        let y = -SIDE / 2.0 + line as f64 * STEP_OVER;
        let forward = line % 2 == 0;
        for k in 0..=per_line {
            if pts.len() == N_POINTS {
                break;
            }
            let t = k as f64 * SPACING;
            let x = if forward { -SIDE / 2.0 + t } else { SIDE / 2.0 - t };
            let position = Vector3::new(x, y, 0.0);
            // The first point of a line ends the step-over (+y), the rest move along the line.
            let dir = if k == 0 && line > 0 {
                Vector3::y()
            } else if forward {
                Vector3::x()
            } else {
                -Vector3::x()
            };
            if let Some(p) = last {
                s += (position - p).norm();
            }
            pts.push(ClPoint {
                position,
                tool_axis: Vector3::z_axis(),
                tool_x: None,
                feed_direction: dir,
                feed: FEED,
                kind: MotionKind::Feed,
                motion: line,
                line: line + 1,
                operation: 0,
                arc_length: s,
            });
            last = Some(position);
        }
        line += 1;
    }
    pts
}

fn conditions() -> CuttingConditions {
    let tool = Tool::r390_016();
    let teeth = tool.teeth as f64;
    let material = match Material::preset("al7075-t6") {
        Some(m) => m,
        None => panic!("al7075-t6 preset missing"),
    };
    let c = CuttingConditions {
        tool,
        material,
        engagement: Engagement { axial_depth: 10e-3, radial_depth: 1e-3, mode: MillingMode::Down },
        feed_per_tooth: FEED * 60.0 / (RPM * teeth),
    };
    if let Err(e) = c.validate() {
        panic!("cutting conditions: {e}");
    }
    c
}

fn operation(c: &CuttingConditions) -> OperationForces {
    OperationForces { history: force_history(c, SAMPLES, SLICES), spindle_rpm: RPM, teeth: c.tool.teeth }
}

fn pipeline(c: &mut Criterion) {
    let robot = Robot::gp225();
    let cell = Cell::default_demo();
    let model = match DeviationModel::new(&robot, &cell) {
        Ok(m) => m,
        Err(e) => panic!("model: {e}"),
    };
    // Home: the `docs/data.md` oracle posture (tool vertical, down), so the first point picks its branch.
    let home = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
    let settings = PathSettings { home, ..Default::default() };
    let points = raster();
    let cond = conditions();
    let ops = [Some(operation(&cond))];
    let threads = rayon::current_num_threads();

    // Sanity: every point reachable, inside the limits, one branch; print the result once.
    let poses = poses_along_path(&model, &points, &settings);
    let bad = poses.iter().filter(|p| !p.status.has_deviation()).count();
    assert_eq!(bad, 0, "{bad} of {} points unreachable or out of limits", points.len());
    assert!(poses.windows(2).all(|w| w[0].configuration == w[1].configuration), "branch changed along the path");
    let d = deviations(&model, &points, &poses, &ops, &|_, _| {});
    let s = summarize(&d, 0.1e-3, robomach::deviation::ToleranceMetric::PeriodMean);
    let near = poses.iter().filter(|p| p.status == PointStatus::NearSingularity).count();
    eprintln!(
        "pipeline: {} points, {} ok, {near} near singularity, branch {}, fz {:.3} mm; mean |d| {:.4} mm, max |d| {:.4} mm, SLE max {:.4} mm; rayon threads {threads}",
        s.points,
        s.ok,
        poses[0].configuration.label(),
        cond.feed_per_tooth * 1e3,
        s.base.mean_norm * 1e3,
        s.base.max_norm * 1e3,
        s.sle_max_abs * 1e3,
    );

    let mut g = c.benchmark_group("pipeline");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(15));
    g.throughput(Throughput::Elements(points.len() as u64));
    g.bench_function("poses_along_path", |b| b.iter(|| poses_along_path(&model, black_box(&points), &settings)));
    g.bench_function(format!("deviations/threads={threads}"), |b| {
        b.iter(|| deviations(&model, black_box(&points), black_box(&poses), &ops, &|_, _| {}))
    });
    g.bench_function(format!("end_to_end/threads={threads}"), |b| {
        b.iter(|| {
            let ops = [Some(operation(black_box(&cond)))];
            let poses = poses_along_path(&model, black_box(&points), &settings);
            let d = deviations(&model, &points, &poses, &ops, &|_, _| {});
            summarize(&d, 0.1e-3, robomach::deviation::ToleranceMetric::PeriodMean)
        })
    });
    g.finish();
}

criterion_group!(benches, pipeline);
criterion_main!(benches);
