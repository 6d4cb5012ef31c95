//! The commands of the `robomach` binary as library functions returning the text they print
//! (so that tests and the Python plugin call exactly what the CLI runs).

use crate::atomic_write::write_atomic_bytes;
use crate::demo::{NOT_TO_STANDARD, TestPart, demo_gcode, demo_job_toml};
use crate::job::{Job, UrdfLoader};
use crate::simulate::{simulate as run_simulation, summary_text, write_outputs};
use crate::urdf::{UrdfOptions, read_urdf_file};
use nalgebra::Vector3;
use robomach::joint_compliance::static_stiffness;
use robomach::kinematics::Chain;
use robomach::milling_forces::Material;
use robomach::robot::{Frame, Joints, NJ, Robot};
use std::path::{Path, PathBuf};

pub use crate::modal_output::{frf, modes};

/// The URDF loader used by job files.
pub fn urdf_loader() -> impl Fn(&Path, Option<&str>, Option<[f64; NJ]>) -> Result<Robot, String> {
    |path: &Path, tip: Option<&str>, stiffness: Option<[f64; NJ]>| {
        let opts = UrdfOptions { tip_link: tip.map(str::to_string), stiffness, ..UrdfOptions::default() };
        read_urdf_file(path, &opts).map_err(|e| e.to_string())
    }
}

/// Load a job file with the standard URDF loader.
pub fn load_job(path: &Path) -> Result<Job, String> {
    let loader = urdf_loader();
    let l: UrdfLoader<'_> = &loader;
    Job::load(path, l).map_err(|e| e.to_string())
}

fn outputs_text(files: &[PathBuf]) -> String {
    let mut t = String::from("outputs:\n");
    for f in files {
        t.push_str(&format!("  {}\n", f.display()));
    }
    t
}

/// `robomach demo`: generate the demo program and job in `out`, run them, write the outputs.
pub fn demo(out: &Path, progress: bool) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let program = out.join("demo-part.nc");
    write_atomic_bytes(&program, demo_gcode(&TestPart::default(), 8.0).as_bytes())
        .map_err(|e| format!("{}: {e}", program.display()))?;
    let job_path = out.join("demo-job.toml");
    let toml = demo_job_toml("demo-part.nc");
    write_atomic_bytes(&job_path, toml.as_bytes()).map_err(|e| format!("{}: {e}", job_path.display()))?;
    let mut job = load_job(&job_path)?;
    job.notes.push(NOT_TO_STANDARD.to_string());
    let sim = run_simulation(&job, progress).map_err(|e| e.to_string())?;
    let mut files = vec![program, job_path];
    files.extend(write_outputs(&job, &sim, out, "demo-deviation").map_err(|e| e.to_string())?);
    Ok(format!("{}{}\n{}", summary_text(&job, &sim), NOT_TO_STANDARD, outputs_text(&files)))
}

/// `robomach simulate JOB [--dynamic time|harmonic]`: run a job file and write its outputs (with
/// `dynamic`, also the dynamic analysis beside the quasi-static one).
pub fn simulate(job_path: &Path, out: Option<&Path>, progress: bool, dynamic: Option<&str>) -> Result<String, String> {
    let mode = dynamic.map(crate::dynamic_simulation::DynamicMode::from_name).transpose()?;
    let job = load_job(job_path)?;
    let sim = run_simulation(&job, progress).map_err(|e| e.to_string())?;
    let dir = out.map(Path::to_path_buf).unwrap_or_else(|| job.output_dir.clone());
    let stem = job_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "robomach".into());
    let mut files = write_outputs(&job, &sim, &dir, &format!("{stem}-deviation")).map_err(|e| e.to_string())?;
    let mut text = summary_text(&job, &sim);
    if let Some(mode) = mode {
        let d = crate::dynamic_simulation::simulate_dynamics(&job, &sim, mode).map_err(|e| e.to_string())?;
        files.extend(
            crate::dynamic_simulation::write_dynamic_outputs(&job, &d, &dir, &format!("{stem}-deviation"))
                .map_err(|e| e.to_string())?,
        );
        text.push_str(&crate::dynamic_simulation::comparison_text(&sim, &d));
    }
    Ok(format!("{text}{}", outputs_text(&files)))
}

/// Parse `n` comma-separated numbers.
pub fn parse_list<const N: usize>(what: &str, s: &str) -> Result<[f64; N], String> {
    let v: Vec<&str> = s.split(',').map(str::trim).filter(|x| !x.is_empty()).collect();
    if v.len() != N {
        return Err(format!("{what}: expected {N} comma-separated numbers, got {} in \"{s}\"", v.len()));
    }
    let mut out = [0.0; N];
    for (i, x) in v.iter().enumerate() {
        out[i] = x
            .parse::<f64>()
            .ok()
            .filter(|f| f.is_finite())
            .ok_or_else(|| format!("{what}: \"{x}\" (item {}) is not a number", i + 1))?;
    }
    Ok(out)
}

/// `robomach stiffness`: the Cartesian stiffness and Eq. 15 values at a pose.
pub fn stiffness(job: Option<&Path>, q_deg: &str, force_n: &str) -> Result<String, String> {
    let (robot, tcp) = match job {
        Some(p) => {
            let j = load_job(p)?;
            (j.robot, j.cell.tcp)
        }
        None => (Robot::gp225(), robomach::cell::tcp_along_flange_z(0.3)),
    };
    let qd = parse_list::<6>("--q-deg", q_deg)?;
    let f = parse_list::<3>("--force-n", force_n)?;
    let q = Joints::from_fn(|i, _| qd[i].to_radians());
    if !robot.within_limits(&q, 0.0) {
        return Err(format!("--q-deg: {q_deg} is outside the joint limits of {}", robot.name));
    }
    let chain = Chain::new(&robot);
    let tcp = Frame::from(&tcp);
    let force = Vector3::new(f[0], f[1], f[2]);
    let s = static_stiffness(&chain, &q, &tcp, &robot.stiffness(), &force);
    let pose = chain.tool_pose(&q, &tcp);
    let mut t = String::new();
    t.push_str(&format!("{} at q = [{}] deg, TCP {:.1} mm from the flange\n", robot.name, q_deg, tcp.p.norm() * 1e3));
    t.push_str(&format!(
        "tool tip [mm]: ({:.1}, {:.1}, {:.1}), tool axis (flange z): ({:.4}, {:.4}, {:.4})\n",
        pose.p.x * 1e3,
        pose.p.y * 1e3,
        pose.p.z * 1e3,
        pose.r[(0, 2)],
        pose.r[(1, 2)],
        pose.r[(2, 2)]
    ));
    t.push_str(&format!("force [N]: ({}, {}, {})\n", f[0], f[1], f[2]));
    let d = s.deflection * 1e3;
    t.push_str(&format!("deflection FK(q + dtheta) - FK(q) [mm]: ({:.4}, {:.4}, {:.4})\n", d.x, d.y, d.z));
    let k = s.axis_stiffness / 1e3;
    t.push_str(&format!("Eq. 15 stiffness |F_i / d_i| [N/mm]: K_x = {:.1}, K_y = {:.1}, K_z = {:.1}\n", k.x, k.y, k.z));
    let c = s.inverse_diagonal_compliance / 1e3;
    t.push_str(&format!("1/C_xx, 1/C_yy, 1/C_zz [N/mm]: {:.1}, {:.1}, {:.1}\n", c.x, c.y, c.z));
    let e = s.principal_stiffness / 1e3;
    t.push_str(&format!("principal translational stiffness [N/mm]: {:.1} / {:.1} / {:.1}\n", e.x, e.y, e.z));
    match s.stiffness {
        Some(m) => {
            t.push_str("Cartesian stiffness (6x6, base frame; rows/cols x y z rx ry rz; units N/m, N/rad, N m/m, N m/rad):\n");
            for i in 0..6 {
                t.push_str("  ");
                for j in 0..6 {
                    t.push_str(&format!("{:>13.5e}", m[(i, j)]));
                }
                t.push('\n');
            }
        }
        None => t.push_str("Cartesian stiffness: singular pose (the Jacobian is not invertible)\n"),
    }
    t.push_str("(joint stiffness: published Digital-Model values, x10^3 scale; an estimate, see data.md)\n");
    Ok(t)
}

/// `robomach materials`.
pub fn materials() -> Result<String, String> {
    let mut t = String::from("id            K_tc   K_rc   K_ac [N/mm^2]  K_te  K_re  K_ae [N/mm]  origin\n");
    for id in Material::preset_ids() {
        if let Some(m) = Material::preset(id) {
            t.push_str(&format!(
                "{:<12} {:6.1} {:6.1} {:6.1}          {:5.1} {:5.1} {:5.1}       {}\n",
                m.id,
                m.k_tc / 1e6,
                m.k_rc / 1e6,
                m.k_ac / 1e6,
                m.k_te / 1e3,
                m.k_re / 1e3,
                m.k_ae / 1e3,
                m.origin
            ));
        }
    }
    Ok(t)
}

/// `robomach optimize JOB`: re-place, schedule, compensate; write the outputs.
pub fn optimize(job_path: &Path, out: Option<&Path>, progress: bool) -> Result<String, String> {
    let job = load_job(job_path)?;
    let o = crate::optimize::optimize(&job, progress).map_err(|e| e.to_string())?;
    let dir = out.map(Path::to_path_buf).unwrap_or_else(|| job.output_dir.clone());
    let stem = job_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "robomach".into());
    let w = crate::optimize::write_optimize_outputs(&job, &o, &dir, &stem).map_err(|e| e.to_string())?;
    let notes: String = w.notes.iter().map(|n| format!("note: {n}\n")).collect();
    Ok(format!("{}\n{}{notes}{}", job.title, crate::optimize::before_after_text(&o), outputs_text(&w.files)))
}

/// `robomach rewrite`: offline NC edits (feeds, placement, pages) through the dialect writers.
pub fn rewrite(request: &crate::rewrite_command::RewriteRequest) -> Result<String, String> {
    crate::rewrite_command::rewrite(request, &load_job)
}

/// `robomach stiffness-map`: Eq. 15 maps on a grid above the table (table frame, mm).
pub fn stiffness_map(
    job: Option<&Path>,
    box_mm: &str,
    spacing_mm: f64,
    best_spin: Option<usize>,
    out: &Path,
    progress: bool,
) -> Result<String, String> {
    use robomach::stiffness_map::{MapGrid, MapModel, MapSettings, MapStatus, best_over_spin, stiffness_map as map};
    let (robot, cell, path) = match job {
        Some(p) => {
            let j = load_job(p)?;
            (j.robot, j.cell, j.path)
        }
        None => {
            let cell = robomach::cell::Cell::default_demo();
            let home = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
            (Robot::gp225(), cell, robomach::quasi_static::PathSettings { home, ..Default::default() })
        }
    };
    let b = parse_list::<6>("--box-mm", box_mm)?;
    let grid = MapGrid {
        min: Vector3::new(b[0], b[2], b[4]) * 1e-3,
        max: Vector3::new(b[1], b[3], b[5]) * 1e-3,
        spacing: spacing_mm * 1e-3,
    };
    grid.validate().map_err(|e| format!("--box-mm/--spacing-mm: {e}"))?;
    let model = MapModel::new(&robot, &cell).map_err(|e| e.to_string())?;
    let settings =
        MapSettings { force: robomach::joint_compliance::EQ15_FORCE, limit_margin: path.limit_margin, home: path.home };
    let bar = crate::progress::DelayedProgress::new("map", grid.len(), progress);
    let t0 = std::time::Instant::now();
    let points = match best_spin {
        Some(n) => best_over_spin(&model, &grid, &settings, n, &|d, t| bar.update(d, t)),
        None => map(&model, &grid, &settings, &|d, t| bar.update(d, t)),
    };
    bar.finish();
    let seconds = t0.elapsed().as_secs_f64();
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let csv = out.join("stiffness-map.csv");
    crate::stiffness_map_output::write_map_csv(&csv, &points).map_err(|e| e.to_string())?;
    let mut files = vec![csv];
    let [nx, ny, nz] = grid.counts();
    if nz <= 255 && nx * 3 < 16000 {
        let xlsx = out.join("stiffness-map.xlsx");
        crate::stiffness_map_output::write_map_workbook(&xlsx, &grid, &points).map_err(|e| e.to_string())?;
        files.push(xlsx);
    }
    let ok: Vec<&robomach::stiffness_map::MapPoint> = points.iter().filter(|p| p.status == MapStatus::Ok).collect();
    let min = |i: usize| ok.iter().map(|p| p.stiffness[i]).fold(f64::INFINITY, f64::min) / 1e3;
    let max = |i: usize| ok.iter().map(|p| p.stiffness[i]).fold(0.0, f64::max) / 1e3;
    let mut t = format!(
        "stiffness map: {} points ({nx} x {ny} x {nz}, {spacing_mm} mm), {} ok, {} out of limits, {} unreachable, {:.2} s\n",
        points.len(),
        ok.len(),
        points.iter().filter(|p| p.status == MapStatus::OutOfLimits).count(),
        points.iter().filter(|p| p.status == MapStatus::Unreachable).count(),
        seconds
    );
    if !ok.is_empty() {
        t.push_str(&format!(
            "  K_x {:.1} .. {:.1}, K_y {:.1} .. {:.1}, K_z {:.1} .. {:.1} N/mm\n",
            min(0),
            max(0),
            min(1),
            max(1),
            min(2),
            max(2)
        ));
    }
    t.push_str(&outputs_text(&files));
    Ok(t)
}

/// `robomach export-excel PROGRAM --job JOB`: the Excel interchange of a program with the job's
/// settings (operation 1-based).
pub fn export_excel(program: &Path, job_path: &Path, out: Option<&Path>, operation: usize) -> Result<String, String> {
    if operation == 0 {
        return Err("--operation: expected the 1-based number of an [[operation]] of the job, got 0".into());
    }
    let job = load_job(job_path)?;
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| crate::excel_export::default_output(program));
    if out.canonicalize().ok().is_some_and(|o| program.canonicalize().ok() == Some(o)) {
        return Err(format!("{}: the output would overwrite the program: expected another -o", out.display()));
    }
    let e = crate::excel_export::export_program(&job, program, operation - 1).map_err(|e| e.to_string())?;
    crate::excel_export::write_excel_export(&out, &e).map_err(|e| e.to_string())?;
    let mut t =
        format!("{}: {} rows over {:.3} s\n", program.display(), e.table.len(), e.table.time.last().copied().unwrap_or(0.0));
    for w in &e.simulation.warnings {
        t.push_str(&format!("  warning: {w}\n"));
    }
    t.push_str(&outputs_text(&[out]));
    Ok(t)
}

/// Options of `robomach reduce-link` as typed (see [`reduce_link`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ReduceLinkOptions {
    /// Proximal and distal physical groups, "A,B".
    pub interfaces: String,
    /// Interface positions in mesh units, "x,y,z;x,y,z".
    pub positions: Option<String>,
    /// "mm" or "m".
    pub units: String,
    /// Material name or "E_GPa,poisson,density".
    pub material: String,
    /// Most fixed-interface modes.
    pub modes: usize,
    /// Highest kept mode [Hz].
    pub f_max_hz: Option<f64>,
}

/// `robomach reduce-link`: Craig-Bampton reduction of a meshed link into a superelement file
/// ([`crate::link_meshes`]).
pub fn reduce_link(mesh: &Path, o: &ReduceLinkOptions, out: Option<&Path>) -> Result<String, String> {
    use crate::link_meshes::{
        LinkMeshSettings, mesh_unit_scale, reduce_mesh_file, save_superelement, structural_material, superelement_summary,
    };
    use robomach::craig_bampton::MeshInterface;
    let groups: Vec<&str> = o.interfaces.split(',').map(str::trim).collect();
    let [proximal, distal] = groups[..] else {
        return Err(format!("--interfaces: expected two physical groups \"PROXIMAL,DISTAL\", got '{}'", o.interfaces));
    };
    let positions: [Option<[f64; 3]>; 2] = match &o.positions {
        None => [None, None],
        Some(text) => {
            let v: Vec<[f64; 3]> = text.split(';').map(|p| parse_list::<3>("--positions", p)).collect::<Result<_, _>>()?;
            let [a, b] = v[..] else {
                return Err(format!("--positions: expected two points \"x,y,z;x,y,z\", got {}", v.len()));
            };
            [Some(a), Some(b)]
        }
    };
    let f_max_hz = o.f_max_hz.unwrap_or(f64::INFINITY);
    if f_max_hz.is_nan() || f_max_hz <= 0.0 {
        return Err(format!("--f-max-hz: expected a positive frequency, got {f_max_hz}"));
    }
    let name = mesh.file_stem().map_or_else(|| "link".to_string(), |s| s.to_string_lossy().into_owned());
    let settings = LinkMeshSettings {
        name,
        material: structural_material(&o.material)?,
        scale: mesh_unit_scale(&o.units)?,
        interfaces: [
            MeshInterface { group: proximal.into(), position: positions[0] },
            MeshInterface { group: distal.into(), position: positions[1] },
        ],
        max_modes: o.modes,
        f_max_hz,
    };
    let se = reduce_mesh_file(mesh, &settings)?;
    let out = out.map_or_else(|| mesh.with_extension("superelement.json"), Path::to_path_buf);
    save_superelement(&out, &se)?;
    Ok(format!("{}wrote {}\n", superelement_summary(&se), out.display()))
}
