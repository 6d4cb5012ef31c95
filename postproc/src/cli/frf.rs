//! `robomach frf`: the 3x3 tool-point receptance at one pose; writes `frf.csv` and `frf.xlsx`
//! (um/N, deg).

use crate::cli::dynamic_model_options::{ModelOptions, load_pose_model};
use crate::cli::outputs_text;
use crate::outputs::modal_tables::{AXES, write_frf_csv, write_frf_workbook};
use crate::pipeline::modal::{Sweep, receptance_sweep};
use std::path::Path;

/// `robomach frf`: `frf.csv` and `frf.xlsx` in `out` (magnitude [um/N] and phase [deg] of the nine
/// receptance components, force direction j to displacement direction i).
pub fn run(opts: &ModelOptions, sweep: &Sweep, out: &Path) -> Result<String, String> {
    let s = sweep;
    s.validate()?;
    let pm = load_pose_model(opts)?;
    let (f, h) = receptance_sweep(&pm, s)?;
    let mut t = String::new();
    for l in &pm.description {
        t.push_str(l);
        t.push('\n');
    }
    t.push_str(&format!("tool-point receptance H(f), {} frequencies from {} to {} Hz\n", f.len(), s.f_min_hz, s.f_max_hz));
    t.push_str("direct component  peak |H| [um/N]  at f [Hz]  |H| at the lowest frequency [um/N]\n");
    for i in 0..3 {
        let (k, peak) =
            h.iter().enumerate().map(|(k, m)| (k, m[(i, i)].norm())).fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        t.push_str(&format!(
            "H{0}{0}               {1:>15.4}  {2:>9.3}  {3:>35.4}\n",
            AXES[i],
            peak * 1e6,
            f[k],
            h[0][(i, i)].norm() * 1e6
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let files = [out.join("frf.csv"), out.join("frf.xlsx")];
    write_frf_csv(&files[0], &f, &h).map_err(|e| e.to_string())?;
    write_frf_workbook(&files[1], &pm, &f, &h).map_err(|e| e.to_string())?;
    t.push_str(&outputs_text(&files));
    Ok(t)
}
