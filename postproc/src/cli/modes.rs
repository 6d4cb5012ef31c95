//! `robomach modes`: natural frequencies and mode shapes at one pose (Eq. 7): a table, and
//! `modes.csv`, `mode-shapes.csv`, `modes.xlsx`.

use crate::cli::dynamic_model_options::{ModelOptions, load_pose_model};
use crate::cli::outputs_text;
use crate::outputs::modal_tables::{write_modes_csv, write_modes_workbook, write_shapes_csv};
use crate::pipeline::modal::PoseModel;
use robomach::modal_analysis::{ModalAnalysis, modal_analysis};
use std::path::Path;

/// Unit direction and magnitude of a tool shape, for the table.
fn direction(v: &nalgebra::Vector3<f64>) -> String {
    let n = v.norm();
    if n == 0.0 { "(0, 0, 0)".into() } else { format!("({:+.2}, {:+.2}, {:+.2})", v.x / n, v.y / n, v.z / n) }
}

/// Where a mode's strain energy `p' K p = w^2` sits: the joint spring with the largest share
/// `k_j s_j^2 / w^2` (the spring coordinates come first in every model), or the rest (servo
/// loops and link flexibility) if that is larger.
fn dominant(pm: &PoseModel, modes: &ModalAnalysis, k: usize) -> String {
    let p = modes.shapes.column(k);
    let w2 = (2.0 * std::f64::consts::PI * modes.frequencies_hz[k]).powi(2);
    if w2 <= 0.0 {
        return "rigid-body mode".into();
    }
    let shares: Vec<f64> = (0..6).map(|j| pm.spring_stiffness[j] * p[j] * p[j] / w2).collect();
    let (best, share) = shares.iter().enumerate().fold((0, f64::MIN), |a, (j, &v)| if v > a.1 { (j, v) } else { a });
    let rest = 1.0 - shares.iter().sum::<f64>();
    if rest > share {
        format!("servo loops / links ({:.0} %)", 100.0 * rest)
    } else {
        format!("{} ({:.0} %)", pm.model.dof_names[best], 100.0 * share)
    }
}

/// The table (the first `count` modes), `modes.csv`, `mode-shapes.csv` and `modes.xlsx` in `out`.
pub fn run(opts: &ModelOptions, count: usize, out: &Path) -> Result<String, String> {
    let pm = load_pose_model(opts)?;
    let modes = modal_analysis(&pm.model).map_err(|e| e.to_string())?;
    let n = pm.model.n_dof();
    let shown = count.min(n);
    let mut t = String::new();
    for l in &pm.description {
        t.push_str(l);
        t.push('\n');
    }
    t.push_str(
        "mode  f [Hz]    zeta [%]  static tool compliance share [%]  tool direction (base)  largest strain-energy share\n",
    );
    for k in 0..shown {
        t.push_str(&format!(
            "{:>4}  {:>8.3}  {:>8.3}  {:>33.2}  {:>21}  {}\n",
            k + 1,
            modes.frequencies_hz[k],
            100.0 * modes.damping_ratios[k],
            100.0 * modes.compliance_share[k],
            direction(&modes.tool_shapes[k]),
            dominant(&pm, &modes, k)
        ));
    }
    if shown < n {
        t.push_str(&format!("({} higher modes in the files)\n", n - shown));
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let files = [out.join("modes.csv"), out.join("mode-shapes.csv"), out.join("modes.xlsx")];
    write_modes_csv(&files[0], &modes).map_err(|e| e.to_string())?;
    write_shapes_csv(&files[1], &pm.model, &modes).map_err(|e| e.to_string())?;
    write_modes_workbook(&files[2], &pm, &modes).map_err(|e| e.to_string())?;
    t.push_str(&outputs_text(&files));
    Ok(t)
}
