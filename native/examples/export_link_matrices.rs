//! Writes the fixed-interface matrices K_ii and M_ii of the ~100,000-DOF benchmark box tube (the
//! eigenproblem inside Craig-Bampton) in Matrix Market format (symmetric, lower triangle) to a
//! directory, and times the Rust side on the same matrices:
//! `cargo run --release -p robomach --example export_link_matrices -- OUT_DIR`.
//! Prints one JSON line: DOF counts, times [s] of the full Craig-Bampton reduction and of the
//! eigen-solution alone (symbolic + numeric factorization + Lanczos, as SciPy's eigsh does), and the
//! 20 lowest fixed-interface frequencies [Hz].

use std::io::Write;
use std::time::Instant;

use faer::Par;
use robomach::craig_bampton::{CraigBamptonOptions, LinkModel, craig_bampton, interior_ordering, partition};
use robomach::fe::{DofMap, SparseMatrix, assemble};
use robomach::sparse_eigen::{EigenOptions, ModeSelection, ShiftedPencil, solve_with_pencil};

fn write_mm(path: &std::path::Path, a: &SparseMatrix) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let s = a.symbolic();
    let nnz_lower = (0..a.ncols()).map(|j| s.col_range(j).filter(|&p| s.row_idx()[p] >= j).count()).sum::<usize>();
    writeln!(f, "%%MatrixMarket matrix coordinate real symmetric")?;
    writeln!(f, "{} {} {}", a.nrows(), a.ncols(), nnz_lower)?;
    for j in 0..a.ncols() {
        for p in s.col_range(j) {
            let i = s.row_idx()[p];
            if i >= j {
                writeln!(f, "{} {} {:.17e}", i + 1, j + 1, a.val()[p])?;
            }
        }
    }
    f.flush()
}

/// CPU time of this process [s], all threads (Linux: sum of /proc/self/task/*/schedstat; the
/// rayon workers live as long as the process; wall clock elsewhere), so that the figures stay
/// meaningful on a loaded machine.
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

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| std::env::temp_dir().display().to_string()));
    std::fs::create_dir_all(&dir)?;
    let link = LinkModel::benchmark_box_tube_100k()?;
    let (t0, c0) = (Instant::now(), cpu_s());
    let se = craig_bampton(&link, &CraigBamptonOptions { max_modes: 20, ..Default::default() })?;
    let (t_cb, c_cb) = (t0.elapsed().as_secs_f64(), cpu_s() - c0);
    let map = DofMap::new(&link.mesh, &link.interfaces, &[])?;
    let (k, m) = assemble(&link.mesh, &map)?;
    let (kii, _, _) = partition(&k, map.n_boundary)?;
    let (mii, _, _) = partition(&m, map.n_boundary)?;
    let (t1, c1) = (Instant::now(), cpu_s());
    let pencil = ShiftedPencil::with_ordering(&kii, &mii, Some(&interior_ordering(&link.mesh, &map, &kii)))?;
    let fac = pencil.factor(0.0, Par::Seq)?;
    let c_fac = cpu_s() - c1;
    let pairs = solve_with_pencil(
        &pencil,
        &kii,
        &mii,
        &EigenOptions { selection: ModeSelection::Lowest(20), shift: 0.0, ..Default::default() },
        Some(&fac),
    )?;
    let (t_eig, c_eig) = (t1.elapsed().as_secs_f64(), cpu_s() - c1);
    write_mm(&dir.join("K.mtx"), &kii)?;
    write_mm(&dir.join("M.mtx"), &mii)?;
    let f: Vec<String> = pairs.frequencies_hz().iter().map(|v| format!("{v:.6}")).collect();
    println!(
        "{{\"full_dof\": {}, \"interior_dof\": {}, \"rust_craig_bampton_s\": {t_cb:.4}, \"rust_craig_bampton_cpu_s\": {c_cb:.4}, \"rust_eigen_s\": {t_eig:.4}, \"rust_eigen_cpu_s\": {c_eig:.4}, \"rust_factor_cpu_s\": {c_fac:.4}, \"lanczos_basis\": {}, \"max_residual\": {:.3e}, \"freqs_hz\": [{}], \"cb_freqs_hz_first\": {:.6}}}",
        map.n_equations,
        kii.nrows(),
        pairs.basis_size,
        pairs.residuals.iter().fold(0.0f64, |a, b| a.max(*b)),
        f.join(", "),
        se.modal_frequencies_hz.first().copied().unwrap_or(f64::NAN)
    );
    Ok(())
}
