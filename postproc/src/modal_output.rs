//! `robomach modes` and `robomach frf`: the robot's natural frequencies, mode shapes and 3x3
//! tool-point receptance at one pose (digital-model.md section 2, Eq. 6-7), as a printed table and
//! CSV / xlsx files. The models come from `robomach::multibody_assembly` (rigid or Craig-Bampton
//! flexible links, joint springs, motors locked or under computed-torque control); units at this
//! edge: deg, Hz, um/N, %, mm.

use crate::atomic_write::{OutputError, save_workbook_atomic, write_atomic};
use crate::cli::{load_job, parse_list};
use crate::dynamic_model::{DynamicsSettings, LinkModel, build_dynamic_model, parse_drives, parse_links};
use robomach::frequency_response::{C64, frequency_grid, tool_receptance};
use robomach::linearized_model::LinearizedModel;
use robomach::modal_analysis::{ModalAnalysis, modal_analysis};
use robomach::multibody_assembly::{ComputedTorqueGains, DriveModel};
use robomach::process_dynamics::ModelAtPose;
use robomach::robot::{Frame, Joints, Robot};
use rust_xlsxwriter::{Format, Workbook, XlsxError};
use std::io::Write;
use std::path::{Path, PathBuf};

/// How the dynamic model is built (the options both commands share). The model is the job's
/// `[dynamics]` (or the defaults without a job), with the options given here replacing its keys.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelOptions {
    /// Take robot, tool and `[dynamics]` from this job file (default: the GP225 preset, tool 300 mm).
    pub job: Option<PathBuf>,
    /// Controller joint values [deg], comma-separated.
    pub q_deg: String,
    /// "brakes" (or "locked") or "computed-torque" (Eq. 12-13).
    pub drives: Option<String>,
    /// Computed-torque loop bandwidth [Hz].
    pub bandwidth_hz: Option<f64>,
    /// "rigid" or "flexible" (GP225 beam-link estimates reduced by Craig-Bampton).
    pub links: Option<String>,
    /// Fixed-interface modes kept per flexible link.
    pub link_modes: Option<usize>,
}

/// The model at the requested pose and a description of it.
#[derive(Debug, Clone)]
pub struct PoseModel {
    /// The linear model.
    pub model: LinearizedModel,
    /// Lines describing robot, pose, model options and which data are estimates.
    pub description: Vec<String>,
    /// Joint spring stiffnesses [N m/rad] (of the first six coordinates).
    pub spring_stiffness: [f64; 6],
}

/// The job's (or the default) `[dynamics]` with the command-line options applied.
fn model_settings(opts: &ModelOptions, base: DynamicsSettings) -> Result<DynamicsSettings, String> {
    let mut s = base;
    let (modes, zeta) = match s.links {
        LinkModel::Flexible { modes, damping_ratio } => (modes, damping_ratio),
        LinkModel::Rigid => (4, 0.02),
    };
    if opts.links.is_some() || opts.link_modes.is_some() {
        let word = opts.links.as_deref().unwrap_or(if s.links == LinkModel::Rigid { "rigid" } else { "flexible" });
        s.links = parse_links(word, opts.link_modes.unwrap_or(modes), zeta).map_err(|e| format!("--links/--link-modes: {e}"))?;
    }
    if opts.drives.is_some() || opts.bandwidth_hz.is_some() {
        let (bw, dr, word) = match s.drives {
            DriveModel::ComputedTorque(g) => (g.bandwidth_hz, g.damping_ratio, "computed-torque"),
            _ => (ComputedTorqueGains::default().bandwidth_hz, ComputedTorqueGains::default().damping_ratio, "brakes"),
        };
        let word = opts.drives.as_deref().unwrap_or(word);
        s.drives =
            parse_drives(word, opts.bandwidth_hz.unwrap_or(bw), dr).map_err(|e| format!("--drives/--bandwidth-hz: {e}"))?;
    }
    Ok(s)
}

/// Builds the model described by `opts` ([`build_dynamic_model`]) at its pose.
pub fn pose_model(opts: &ModelOptions) -> Result<PoseModel, String> {
    let (robot, tcp, base) = match &opts.job {
        Some(p) => {
            let j = load_job(p)?;
            (j.robot, Frame::from(&j.cell.tcp), j.dynamics)
        }
        None => (Robot::gp225(), Frame::from(&robomach::cell::tcp_along_flange_z(0.3)), DynamicsSettings::default()),
    };
    let settings = model_settings(opts, base)?;
    let qd = parse_list::<6>("--q-deg", &opts.q_deg)?;
    let q = Joints::from_fn(|i, _| qd[i].to_radians());
    if !robot.within_limits(&q, 0.0) {
        return Err(format!("--q-deg: {} is outside the joint limits of {}", opts.q_deg, robot.name));
    }
    let (assembly, lines) = build_dynamic_model(&robot, &tcp, &settings)?;
    let model = assembly.model_at(&q);
    let mut description =
        vec![format!("{} at q = [{}] deg, TCP {:.1} mm from the flange", robot.name, opts.q_deg, tcp.p.norm() * 1e3)];
    description.extend(lines);
    description.push(format!("{} generalized coordinates", model.n_dof()));
    let spring_stiffness = std::array::from_fn(|j| robot.joints[j].stiffness);
    Ok(PoseModel { model, description, spring_stiffness })
}

fn outputs_text(files: &[PathBuf]) -> String {
    let mut t = String::from("outputs:\n");
    for f in files {
        t.push_str(&format!("  {}\n", f.display()));
    }
    t
}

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

/// `robomach modes`: the table, `modes.csv`, `mode-shapes.csv` and `modes.xlsx` in `out`.
pub fn modes(opts: &ModelOptions, count: usize, out: &Path) -> Result<String, String> {
    let pm = pose_model(opts)?;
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

const MODES_HEADER: [&str; 8] = [
    "mode",
    "frequency [Hz]",
    "damping ratio [%]",
    "static tool compliance share [%]",
    "tool x [mm per unit modal amplitude]",
    "tool y [mm per unit modal amplitude]",
    "tool z [mm per unit modal amplitude]",
    "modal tool compliance |D p|^2/w^2 [um/N]",
];

fn mode_row(modes: &ModalAnalysis, k: usize) -> [f64; 8] {
    let d = modes.tool_shapes[k];
    let w = 2.0 * std::f64::consts::PI * modes.frequencies_hz[k];
    [
        (k + 1) as f64,
        modes.frequencies_hz[k],
        100.0 * modes.damping_ratios[k],
        100.0 * modes.compliance_share[k],
        d.x * 1e3,
        d.y * 1e3,
        d.z * 1e3,
        d.norm_squared() / (w * w) * 1e6,
    ]
}

/// One row per mode (see [`MODES_HEADER`]); non-finite values (rigid-body modes) are left empty.
pub fn write_modes_csv(path: &Path, modes: &ModalAnalysis) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        writeln!(w, "{}", MODES_HEADER.join(","))?;
        for k in 0..modes.frequencies_hz.len() {
            let row: Vec<String> =
                mode_row(modes, k).iter().map(|v| if v.is_finite() { format!("{v:.9e}") } else { String::new() }).collect();
            writeln!(w, "{}", row.join(","))?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

/// Mode shapes: one row per generalized coordinate, one column per mode (M-normalised).
pub fn write_shapes_csv(path: &Path, model: &LinearizedModel, modes: &ModalAnalysis) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        let head: Vec<String> =
            (0..model.n_dof()).map(|k| format!("mode {} ({:.3} Hz)", k + 1, modes.frequencies_hz[k])).collect();
        writeln!(w, "coordinate,{}", head.join(","))?;
        for (j, name) in model.dof_names.iter().enumerate() {
            let row: Vec<String> = (0..model.n_dof()).map(|k| format!("{:.9e}", modes.shapes[(j, k)])).collect();
            writeln!(w, "{name},{}", row.join(","))?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

fn write_modes_workbook(path: &Path, pm: &PoseModel, modes: &ModalAnalysis) -> Result<(), OutputError> {
    let mut wb = Workbook::new();
    build_modes(&mut wb, pm, modes).map_err(|e| OutputError::xlsx(path, e))?;
    save_workbook_atomic(path, &mut wb)
}

fn build_modes(wb: &mut Workbook, pm: &PoseModel, modes: &ModalAnalysis) -> Result<(), XlsxError> {
    let bold = Format::new().set_bold();
    let ws = wb.add_worksheet();
    ws.set_name("Modes")?;
    for (r, l) in pm.description.iter().enumerate() {
        ws.write_string(r as u32, 0, l)?;
    }
    let r0 = pm.description.len() as u32 + 1;
    for (c, h) in MODES_HEADER.iter().enumerate() {
        ws.write_string_with_format(r0, c as u16, *h, &bold)?;
    }
    for k in 0..modes.frequencies_hz.len() {
        for (c, v) in mode_row(modes, k).iter().enumerate() {
            if v.is_finite() {
                ws.write_number(r0 + 1 + k as u32, c as u16, *v)?;
            }
        }
    }
    let ws = wb.add_worksheet();
    ws.set_name("Mode shapes")?;
    ws.write_string_with_format(0, 0, "coordinate", &bold)?;
    let n = pm.model.n_dof();
    for k in 0..n.min(16000) {
        ws.write_string_with_format(0, 1 + k as u16, format!("mode {} ({:.3} Hz)", k + 1, modes.frequencies_hz[k]), &bold)?;
    }
    for (j, name) in pm.model.dof_names.iter().enumerate() {
        ws.write_string(1 + j as u32, 0, name)?;
        for k in 0..n.min(16000) {
            ws.write_number(1 + j as u32, 1 + k as u16, modes.shapes[(j, k)])?;
        }
    }
    Ok(())
}

/// Frequency sweep of `robomach frf`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// Lowest frequency [Hz].
    pub f_min_hz: f64,
    /// Highest frequency [Hz].
    pub f_max_hz: f64,
    /// Number of frequencies.
    pub points: usize,
    /// Logarithmic spacing.
    pub log: bool,
}

const AXES: [char; 3] = ['x', 'y', 'z'];

/// `robomach frf`: `frf.csv` and `frf.xlsx` in `out` (magnitude [um/N] and phase [deg] of the nine
/// receptance components, force direction j to displacement direction i).
pub fn frf(opts: &ModelOptions, sweep: &Sweep, out: &Path) -> Result<String, String> {
    let s = sweep;
    if !(s.f_min_hz.is_finite() && s.f_max_hz.is_finite() && s.f_min_hz >= 0.0 && s.f_max_hz > s.f_min_hz) {
        return Err(format!("frequency range: need 0 <= --f-min-hz < --f-max-hz, got {} .. {}", s.f_min_hz, s.f_max_hz));
    }
    if s.log && s.f_min_hz <= 0.0 {
        return Err("--log needs --f-min-hz > 0".into());
    }
    if !(2..=100_000).contains(&s.points) {
        return Err(format!("--points: expected 2 to 100000, got {}", s.points));
    }
    let pm = pose_model(opts)?;
    let f = frequency_grid(s.f_min_hz, s.f_max_hz, s.points, s.log);
    let h = tool_receptance(&pm.model, &f).map_err(|e| e.to_string())?;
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

fn frf_header() -> Vec<String> {
    let mut head = vec!["frequency [Hz]".to_string()];
    for i in AXES {
        for j in AXES {
            head.push(format!("|H{i}{j}| [um/N]"));
            head.push(format!("phase H{i}{j} [deg]"));
        }
    }
    head
}

fn frf_row(f: f64, h: &nalgebra::Matrix3<C64>) -> Vec<f64> {
    let mut row = vec![f];
    for i in 0..3 {
        for j in 0..3 {
            row.push(h[(i, j)].norm() * 1e6);
            row.push(h[(i, j)].arg().to_degrees());
        }
    }
    row
}

/// One row per frequency: magnitude [um/N] and phase [deg] of H_xx, H_xy, ..., H_zz.
pub fn write_frf_csv(path: &Path, f: &[f64], h: &[nalgebra::Matrix3<C64>]) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        writeln!(w, "{}", frf_header().join(","))?;
        for (fk, hk) in f.iter().zip(h) {
            let row: Vec<String> = frf_row(*fk, hk).iter().map(|v| format!("{v:.9e}")).collect();
            writeln!(w, "{}", row.join(","))?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

fn write_frf_workbook(path: &Path, pm: &PoseModel, f: &[f64], h: &[nalgebra::Matrix3<C64>]) -> Result<(), OutputError> {
    let mut wb = Workbook::new();
    build_frf(&mut wb, pm, f, h).map_err(|e| OutputError::xlsx(path, e))?;
    save_workbook_atomic(path, &mut wb)
}

fn build_frf(wb: &mut Workbook, pm: &PoseModel, f: &[f64], h: &[nalgebra::Matrix3<C64>]) -> Result<(), XlsxError> {
    let bold = Format::new().set_bold();
    let ws = wb.add_worksheet();
    ws.set_name("FRF")?;
    for (r, l) in pm.description.iter().enumerate() {
        ws.write_string(r as u32, 0, l)?;
    }
    let r0 = pm.description.len() as u32 + 1;
    ws.write_string(r0 - 1, 0, "receptance H_ij: tool displacement along i per unit force along j (robot base)")?;
    for (c, name) in frf_header().iter().enumerate() {
        ws.write_string_with_format(r0, c as u16, name, &bold)?;
    }
    for (k, (fk, hk)) in f.iter().zip(h).enumerate() {
        for (c, v) in frf_row(*fk, hk).iter().enumerate() {
            ws.write_number(r0 + 1 + k as u32, c as u16, *v)?;
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn opts() -> ModelOptions {
        ModelOptions { job: None, q_deg: "0,30,0,0,-60,0".into(), ..Default::default() }
    }

    #[test]
    fn bad_options_are_named() {
        let e = pose_model(&ModelOptions { drives: Some("brake".into()), ..opts() }).unwrap_err();
        assert!(e.contains("--drives") && e.contains("brake"), "{e}");
        let e = pose_model(&ModelOptions { links: Some("soft".into()), ..opts() }).unwrap_err();
        assert!(e.contains("--links"), "{e}");
        let e = pose_model(&ModelOptions { links: Some("flexible".into()), link_modes: Some(0), ..opts() }).unwrap_err();
        assert!(e.contains("--link-modes") && e.contains("1 to 50"), "{e}");
        let e = pose_model(&ModelOptions { q_deg: "0,200,0,0,0,0".into(), ..opts() }).unwrap_err();
        assert!(e.contains("outside the joint limits"), "{e}");
        let dir = std::env::temp_dir().join(format!("robomach-frf-bad-{}", std::process::id()));
        let e = frf(&opts(), &Sweep { f_min_hz: 10.0, f_max_hz: 1.0, points: 10, log: false }, &dir).unwrap_err();
        assert!(e.contains("frequency range"), "{e}");
    }

    #[test]
    fn static_end_of_the_sweep_is_the_oracle_compliance() {
        // data.md oracle pose: 1/C_yy = 156.4 N/mm, i.e. |H_yy(0)| = 6.394 um/N
        let pm = pose_model(&opts()).unwrap();
        let h = tool_receptance(&pm.model, &[0.0]).unwrap();
        assert!((h[0][(1, 1)].norm() * 1e6 - 1e3 / 156.4).abs() < 4e-4 * 1e3 / 156.4);
        let row = frf_row(0.0, &h[0]);
        assert_eq!(row.len(), 19);
        assert!((row[9] - h[0][(1, 1)].norm() * 1e6).abs() < 1e-12, "|H_yy| is column 9");
    }
}
