//! Craig-Bampton of a ~100,000-DOF hex-meshed box tube, 20 fixed-interface modes (issue 6 target:
//! <= 5 s). `cargo bench -p robomach --bench craig_bampton`. SciPy comparison: bench/scipy_eigsh/compare.py.
//! Per-stage timers: `cargo run --release -p robomach --example profile_craig_bampton`
//! (`RAYON_NUM_THREADS=1` for the one-core figure).
//!
//! Figures (2-core VM shared with other builds, load 5-7, so wall times are inflated; CPU is the
//! process total over all threads): the AMD-ordered, single-threaded version took 7.0-7.6 s CPU
//! (6.1 s wall when the machine was quiet), numeric factorization 1.1-1.3 s, Lanczos 3.7-4.3 s.
//! With the nested dissection ordering (nnz(L) 41.6 M -> 31.8 M) on one thread: 5.0-5.5 s CPU,
//! factorization 0.68 s, Lanczos 3.1-3.4 s (basis 100). On two threads the subtree-split
//! solves, the parallel M products and the overlap of constraint modes and Lanczos add 10-20 %
//! CPU and shorten the critical path (each half of a split solve took 0.19 s CPU of a 0.43 s
//! solve batch); under that load the two-thread wall time did not beat one thread.
//! SciPy 1.17 `eigsh(sigma=0)` on the same K_ii, M_ii in the same run: 81.6 s CPU against 4.7 s
//! for the Rust eigen-solution (ordering, factorization and Lanczos), frequencies equal to 6.5e-10.
//!
//! On the quiet 2-core machine (no other jobs, 2026-12-12 15:10 UTC): the whole reduction 3.9-4.5 s
//! wall on two threads (5.7-6.3 s CPU), 6.0 s on one thread; `python3 bench/scipy_eigsh/compare.py`
//! in one run: Rust Craig-Bampton 4.19 s wall, SciPy `eigsh(sigma=0)` alone 79.3 s wall (18.9x).

use criterion::{Criterion, criterion_group, criterion_main};
use robomach::craig_bampton::{CraigBamptonOptions, LinkModel, craig_bampton};

fn bench(c: &mut Criterion) {
    let link = LinkModel::benchmark_box_tube_100k().expect("benchmark link");
    let opts = CraigBamptonOptions { max_modes: 20, ..Default::default() };
    let mut g = c.benchmark_group("craig_bampton");
    g.sample_size(10);
    g.bench_function("box_tube_100k_dof_20_modes", |b| b.iter(|| craig_bampton(&link, &opts).expect("cb")));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
