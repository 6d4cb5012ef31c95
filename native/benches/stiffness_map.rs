//! The Eq. 15 stiffness map on a 10 mm grid over a 1 m cube above the table (101^3 = 1,030,301
//! points; issue 4 target: < 10 s on the 2-core machine):
//! `cargo bench -p robomach --bench stiffness_map` (`RAYON_NUM_THREADS=1` for one core).
//!
//! Cell as the `robomach stiffness-map` default: GP225, level table at (1.9, 0, 0.65) m in the
//! base, 0.3 m TCP along the flange z, tool axis along robot z (tool down), F = (-100, -100, +100) N,
//! home posture (0, 30, 0, 0, -60, 0) deg; the cube spans x, y in [-0.5, 0.5] m and z in [0, 1] m
//! of the table frame. Before criterion, one run prints the point counts and its wall and
//! process CPU time (all threads), because the machine may be shared.

use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;
use robomach::cell::Cell;
use robomach::joint_compliance::EQ15_FORCE;
use robomach::robot::{Joints, Robot};
use robomach::stiffness_map::{MapGrid, MapModel, MapSettings, MapStatus, stiffness_map};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Process CPU time (user + system, all threads) [s] from /proc/self/stat (Linux; 0 elsewhere).
fn process_cpu_s() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    // fields after the ")" of the command name: state is field 3, utime 14, stime 15
    let rest = s.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0 // USER_HZ = 100 on Linux
}

fn bench(c: &mut Criterion) {
    let robot = Robot::gp225();
    let cell = Cell::default_demo();
    let model = match MapModel::new(&robot, &cell) {
        Ok(m) => m,
        Err(e) => panic!("map model: {e}"),
    };
    let settings = MapSettings {
        force: EQ15_FORCE,
        limit_margin: 0.0,
        home: Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians()),
    };
    let grid = MapGrid { min: Vector3::new(-0.5, -0.5, 0.0), max: Vector3::new(0.5, 0.5, 1.0), spacing: 0.01 };
    assert_eq!(grid.len(), 101 * 101 * 101);
    let threads = rayon::current_num_threads();

    let (t0, c0) = (Instant::now(), process_cpu_s());
    let map = stiffness_map(&model, &grid, &settings, &|_, _| {});
    let (wall, cpu) = (t0.elapsed().as_secs_f64(), process_cpu_s() - c0);
    let count = |s: MapStatus| map.iter().filter(|p| p.status == s).count();
    eprintln!(
        "stiffness_map: {} points, {} ok, {} out of limits, {} unreachable; one run {wall:.2} s wall, {cpu:.2} s CPU \
         (all threads; {threads} rayon threads; {:.2} us CPU per point)",
        map.len(),
        count(MapStatus::Ok),
        count(MapStatus::OutOfLimits),
        count(MapStatus::Unreachable),
        cpu / map.len() as f64 * 1e6
    );
    drop(map);

    let mut g = c.benchmark_group("stiffness_map");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(20));
    g.throughput(Throughput::Elements(grid.len() as u64));
    g.bench_function(format!("cube_1m_10mm/threads={threads}"), |b| {
        b.iter(|| stiffness_map(&model, black_box(&grid), &settings, &|_, _| {}))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
