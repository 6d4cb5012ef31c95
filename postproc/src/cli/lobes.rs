//! `robomach lobes`: the stability lobe diagram of one operation at one pose (the tool-point
//! modes of the dynamic model at the pose with the job's `[[tool.modes]]` attached), with the
//! planned speed and depth marked; writes `lobes.csv`, `lobes.xlsx` (table + chart) and
//! `lobes.html` (the SVG drawing, the margin and the mode-coupling result).
//!
//! The pose is `--q-deg` (feed direction: the TCP x axis) or `--point N` (toolpath point N of the
//! job, 1-based as in the points CSV: its joint values from the quasi-static simulation and its
//! feed direction from the neighbouring points).

use crate::cli::dynamic_model_options::{ModelOptions, load_pose_model};
use crate::cli::{load_job, outputs_text, parse_list};
use crate::inputs::job::Job;
use crate::outputs::lobe_diagram::{study_lines, write_lobes_csv, write_lobes_html, write_lobes_workbook};
use crate::pipeline::stability_lobes::{PlannedCut, cut_frame, lobe_study, pose_modes, study_speeds};
use robomach::quasi_static::DeviationModel;
use robomach::robot::Joints;
use std::path::Path;

/// The job of `robomach lobes` without `--job`: the job-file defaults with one operation
/// (a_p 5 mm, a_e 1 mm, 10,000 rpm; the default tool preset and material).
pub const DEFAULT_JOB: &str =
    "[[operation]]\nprogram = \"none.nc\"\naxial_depth_mm = 5\nradial_depth_mm = 1\nspindle_rpm = 10000\n";

fn default_job() -> Result<Job, String> {
    let no_urdf = |_: &Path, _: Option<&str>, _: Option<[f64; 6]>| -> Result<robomach::robot::Robot, String> {
        Err("no URDF in the default job".into())
    };
    Job::from_toml(DEFAULT_JOB, Path::new("<default lobes job>"), Path::new("."), &no_urdf).map_err(|e| e.to_string())
}

/// `robomach lobes`; `operation` is 1-based; `point` (1-based) replaces the pose of `opts.q_deg`.
pub fn run(opts: &ModelOptions, point: Option<usize>, operation: usize, out: &Path) -> Result<String, String> {
    let job = match &opts.job {
        Some(p) => load_job(p)?,
        None => default_job()?,
    };
    let dm = DeviationModel::new(&job.robot, &job.cell).map_err(|e| e.to_string())?;
    let (opts, op_index, feed_base) = match point {
        None => {
            if operation == 0 || operation > job.operations.len() {
                return Err(format!("--operation: the job has {} operation(s), got {operation}", job.operations.len()));
            }
            let q = parse_list::<6>("--q-deg", &opts.q_deg, "deg")?;
            let qj = Joints::from_fn(|i, _| q[i].to_radians());
            let tool = dm.ik().chain().tool_pose(&qj, dm.tcp());
            (opts.clone(), operation - 1, tool.r.column(0).into_owned())
        }
        Some(n) => {
            if opts.job.is_none() {
                return Err("--point needs --job (the toolpath comes from the job's programs)".into());
            }
            let inputs = crate::inputs::job_inputs::load_job_inputs(&job).map_err(|e| e.to_string())?;
            let sim =
                crate::pipeline::simulate::simulate(&job, &inputs, &crate::pipeline::NoProgress).map_err(|e| e.to_string())?;
            if n == 0 || n > sim.points.len() {
                return Err(format!("--point: the toolpath has points 1 to {}, got {n}", sim.points.len()));
            }
            let k = n - 1;
            let p = &sim.points[k];
            if !p.q.iter().all(|v| v.is_finite()) {
                return Err(format!("--point {n} (program line {}) is unreachable: no pose", p.line));
            }
            let prev = &sim.points[k.saturating_sub(1)];
            let next = &sim.points[(k + 1).min(sim.points.len() - 1)];
            let feed = next.position_base - prev.position_base;
            let q_deg = p.q.iter().map(|v| format!("{:.9}", v.to_degrees())).collect::<Vec<_>>().join(",");
            (ModelOptions { q_deg, ..opts.clone() }, p.operation, feed)
        }
    };
    let q = parse_list::<6>("--q-deg", &opts.q_deg, "deg")?;
    let qj = Joints::from_fn(|i, _| q[i].to_radians());
    let pm = load_pose_model(&opts)?;
    let tcp_axes = dm.ik().chain().tool_pose(&qj, dm.tcp()).r;
    let pose = pose_modes(&pm.model, &tcp_axes, &job.tool_modes)?;
    let frame = cut_frame(&feed_base, &tcp_axes.column(2).into_owned())?;
    let op = &job.operations[op_index];
    let planned = PlannedCut { tool: &job.tool, material: &job.material, engagement: op.engagement, spindle_rpm: op.spindle_rpm };
    let study = lobe_study(&pose.modes, &frame, &planned, &study_speeds(op.spindle_rpm))?;
    let mut description = pm.description.clone();
    description.push(format!("operation {} \"{}\"", op_index + 1, op.name));
    description.extend(job.tool_modes.estimate.iter().cloned());
    if pose.dropped > 0 {
        description.push(format!(
            "{} modes left out (below {:.0e} of the static tool compliance or overdamped): {:.3} % of it",
            pose.dropped,
            robomach::chatter::tool_point_modes::MODE_SHARE_CUTOFF,
            pose.dropped_share * 100.0
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let files = [out.join("lobes.csv"), out.join("lobes.xlsx"), out.join("lobes.html")];
    write_lobes_csv(&files[0], &study).map_err(|e| e.to_string())?;
    write_lobes_workbook(&files[1], &study, &description).map_err(|e| e.to_string())?;
    write_lobes_html(&files[2], &study, &description).map_err(|e| e.to_string())?;
    let mut t = String::new();
    for l in description.iter().chain(&study_lines(&study)) {
        t.push_str(l);
        t.push('\n');
    }
    t.push_str(&outputs_text(&files));
    Ok(t)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn lobes_at_a_pose_write_the_files_and_name_bad_options() {
        let dir = crate::outputs::atomic_write::tests::test_dir("lobes-cli");
        let opts = ModelOptions { job: None, q_deg: "0,30,0,0,-60,0".into(), ..Default::default() };
        let text = run(&opts, None, 1, &dir).unwrap();
        assert!(text.contains("margin") && text.contains("mode coupling") && text.contains("estimated"), "{text}");
        let csv = std::fs::read_to_string(dir.join("lobes.csv")).unwrap();
        assert_eq!(csv.lines().count(), 201);
        assert!(csv.starts_with("spindle_rpm,zero_order_depth_mm,discretization_depth_mm\n"));
        let html = std::fs::read_to_string(dir.join("lobes.html")).unwrap();
        assert!(html.contains("<svg") && html.contains("planned 10000 rpm"), "{html}");
        assert!(dir.join("lobes.xlsx").is_file());
        assert!(run(&opts, None, 2, &dir).unwrap_err().contains("--operation"));
        assert!(run(&opts, Some(3), 1, &dir).unwrap_err().contains("--job"));
    }
}
