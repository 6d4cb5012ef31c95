//! Chatter solvers on the stability benchmark (`docs/data.md` section 3), 2 DOF (x and y),
//! `cargo bench -p robomach --bench chatter` (one core: `RAYON_NUM_THREADS=1 taskset -c 0 ...`):
//! - `fd_lobes_2dof_ae005_down`, `fd_lobes_2dof_slotting`: the full-discretization lobe diagram
//!   (interval-averaged coefficients, m = 40, 200 speeds 5-25 krpm, depth scan 0.2 mm + bisection
//!   to 0.01 mm up to 10 mm), sequential on one thread (target < 0.1 s for the low immersion);
//! - `zoa_lobes_2dof_slotting`: the zero-order diagram on the same grid;
//! - `margin_100k_points`: the stability margin and nearest stable speed of 100,000 planned cuts
//!   (speed and depth varying along a path) against one diagram.
//!
//! The NumPy peer of the first case: `python3 bench/chatter_numpy/compare.py`.

use criterion::{Criterion, criterion_group, criterion_main};
use robomach::chatter::full_discretization::{self, DiscretizationSettings};
use robomach::chatter::stability_margin::{DEFAULT_SPEED_SAFETY, cut_stabilities};
use robomach::chatter::zero_order_lobes::{self, ZeroOrderSettings};
use robomach::chatter::{CutAxis, DirectionalMode, MillingCut, ToolPointModes, speed_grid};
use robomach::milling_forces::{MillingMode, Tool};
use std::hint::black_box;
use std::time::Duration;

fn benchmark() -> ToolPointModes {
    let m = |axis| DirectionalMode { frequency_hz: 922.0, damping_ratio: 0.011, stiffness: 1.34e6, axis };
    ToolPointModes::from_directional(&[m(CutAxis::X), m(CutAxis::Y)]).expect("valid modes")
}

fn cut(ae_over_d: f64, mode: MillingMode) -> MillingCut {
    MillingCut::new(&Tool::uniform("benchmark", 0.01, 2, 0.0), ae_over_d * 0.01, mode, 6e8, 2e8, 0.0).expect("valid cut")
}

fn chatter(c: &mut Criterion) {
    let modes = benchmark();
    let grid = speed_grid(5000.0, 25000.0, 200);
    let settings = DiscretizationSettings::default();
    let mut g = c.benchmark_group("chatter");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    for (name, ae, mode) in
        [("fd_lobes_2dof_ae005_down", 0.05, MillingMode::Down), ("fd_lobes_2dof_slotting", 1.0, MillingMode::Up)]
    {
        let c = cut(ae, mode);
        g.bench_function(name, |b| {
            b.iter(|| full_discretization::lobes_sequential(&modes, &c, black_box(&grid), &settings).expect("lobes"))
        });
    }
    let slot = cut(1.0, MillingMode::Up);
    g.bench_function("zoa_lobes_2dof_slotting", |b| {
        b.iter(|| zero_order_lobes::lobes(&modes, &slot, black_box(&grid), &ZeroOrderSettings::default()).expect("lobes"))
    });
    let diagram = full_discretization::lobes(&modes, &cut(0.05, MillingMode::Down), &grid, &settings).expect("lobes");
    let cuts: Vec<(f64, f64)> = (0..100_000)
        .map(|i| (6000.0 + 18000.0 * ((i as f64 * 0.001).sin() * 0.5 + 0.5), 1e-3 + 4e-3 * (i % 97) as f64 / 97.0))
        .collect();
    g.bench_function("margin_100k_points", |b| b.iter(|| cut_stabilities(&diagram, black_box(&cuts), DEFAULT_SPEED_SAFETY)));
    g.finish();
}

criterion_group!(benches, chatter);
criterion_main!(benches);
