//! Stage timers of the Craig-Bampton reduction of the ~100,000-DOF benchmark box tube, 20 modes
//! (issue 6 performance): `cargo run --release -p robomach --example profile_craig_bampton`.
//! Runs the same steps as [`robomach::craig_bampton::craig_bampton`] one by one (sequentially
//! here, where the library overlaps the constraint modes with the Lanczos iteration) and prints
//! the process CPU time (all threads) and the wall time of each, then the whole `craig_bampton`
//! call. On a shared machine wall times are inflated: compare CPU times, and wall times only
//! from a quiet machine.

use std::time::Instant;

use faer::Par;
use robomach::craig_bampton::{CraigBamptonOptions, LinkModel, craig_bampton, interior_ordering, partition};
use robomach::fe::{DofMap, assemble};
use robomach::sparse_eigen::{EigenOptions, ModeSelection, ShiftedPencil, solve_with_pencil, symmetric_times_dense};

/// CPU time of this process [s], all threads (Linux: sum of /proc/self/task/*/schedstat; the
/// rayon workers live as long as the process, so none is lost; wall clock elsewhere).
fn cpu_s() -> f64 {
    let tasks = std::fs::read_dir("/proc/self/task").ok().map(|dir| {
        dir.flatten()
            .filter_map(|t| std::fs::read_to_string(t.path().join("schedstat")).ok())
            .filter_map(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
            .sum::<f64>()
            * 1e-9
    });
    tasks.unwrap_or_else(|| std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64()))
}

struct Stopwatch {
    cpu: f64,
    wall: Instant,
}

impl Stopwatch {
    fn start() -> Self {
        Stopwatch { cpu: cpu_s(), wall: Instant::now() }
    }
    fn lap(&mut self, what: &str) {
        let (c, w) = (cpu_s(), Instant::now());
        println!("{what:<44} {:8.3} s CPU {:8.3} s wall", c - self.cpu, (w - self.wall).as_secs_f64());
        self.cpu = c;
        self.wall = w;
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut sw = Stopwatch::start();
    let link = LinkModel::benchmark_box_tube_100k()?;
    sw.lap("mesh (not part of the reduction)");
    let map = DofMap::new(&link.mesh, &link.interfaces, &[])?;
    sw.lap("DofMap");
    let mut acc = 0.0;
    for e in 0..link.mesh.elements.len() {
        let (ke, _, _) = link.mesh.element_matrices(e)?;
        acc += ke[0];
    }
    sw.lap(&format!("  element matrices alone ({} elements, {acc:.1e})", link.mesh.elements.len()));
    let (k, m) = assemble(&link.mesh, &map)?;
    sw.lap("assemble K, M");
    let nb = map.n_boundary;
    let (kp, mp) = rayon::join(|| partition(&k, nb), || partition(&m, nb));
    let ((k_ii, k_ib, _), (m_ii, _, _)) = (kp?, mp?);
    sw.lap("partition (K, M in parallel)");
    println!("  n = {}, interior {}, nnz(K) = {}", map.n_equations, k_ii.nrows(), k.val().len());
    let order = interior_ordering(&link.mesh, &map, &k_ii);
    sw.lap("nested dissection ordering");
    let pencil = ShiftedPencil::with_ordering(&k_ii, &m_ii, Some(&order))?;
    sw.lap("pencil: union pattern + symbolic");
    println!("  nnz(L) = {} (AMD: {})", pencil.factor_nnz(), ShiftedPencil::new(&k_ii, &m_ii)?.factor_nnz());
    sw.lap("  (AMD symbolic, for comparison only)");
    let fac = pencil.factor(0.0, Par::Seq)?;
    sw.lap("numeric LDL' of K_ii");
    let mut psi = -&k_ib;
    fac.solve_in_place(psi.as_mut());
    sw.lap("constraint modes (12 RHS)");
    let mut x = faer::Mat::<f64>::ones(k_ii.nrows(), 5);
    for _ in 0..5 {
        fac.solve_in_place(x.as_mut());
    }
    sw.lap("5 solves with 5 RHS (Lanczos unit cost)");
    let eo = EigenOptions { selection: ModeSelection::Lowest(20), shift: 0.0, ..EigenOptions::default() };
    let pairs = solve_with_pencil(&pencil, &k_ii, &m_ii, &eo, Some(&fac))?;
    sw.lap(&format!("Lanczos (basis {})", pairs.basis_size));
    let phi = pairs.vectors;
    let _kp = symmetric_times_dense(k_ii.as_ref(), psi.as_ref());
    let _mp = symmetric_times_dense(m_ii.as_ref(), psi.as_ref());
    let _kf = symmetric_times_dense(k_ii.as_ref(), phi.as_ref());
    let _mf = symmetric_times_dense(m_ii.as_ref(), phi.as_ref());
    sw.lap("sparse x dense products (Psi, Phi)");
    let t0 = Instant::now();
    let c0 = cpu_s();
    let se = craig_bampton(&link, &CraigBamptonOptions { max_modes: 20, ..Default::default() })?;
    println!(
        "{:<44} {:8.3} s CPU {:8.3} s wall  (f1 = {:.3} Hz, f20 = {:.3} Hz)",
        "craig_bampton (whole)",
        cpu_s() - c0,
        t0.elapsed().as_secs_f64(),
        se.modal_frequencies_hz.first().copied().unwrap_or(f64::NAN),
        se.modal_frequencies_hz.last().copied().unwrap_or(f64::NAN)
    );
    Ok(())
}
