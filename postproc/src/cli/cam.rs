//! `robomach cam FILES... [--settings robomach.toml] [--in-place]`: the program a CAM
//! post-processor starts after it wrote its files (SprutCAM X's external post runner, or any
//! post that can run a command; `installer/sprutcam/`). For each file: detect its dialect, take
//! the cell, tool, material and cutting conditions from the settings
//! ([`crate::inputs::cam_settings`]), run the quasi-static prediction and the optimization, and
//! write the results beside the original in `<stem>-robomach/`: the deviation workbook, CSV
//! files and report of the program as written, the optimized (re-placed, feed-scheduled) program
//! in its own dialect, the compensated program, the setup, the before/after table and its report.
//! The original is untouched unless `in_place`: then the optimized program replaces it and the
//! original is kept as `<file>.bak`. Prints a short summary for the CAM to show.

use crate::cli::progress::Bars;
use crate::cli::{Finished, feasibility_failure};
use crate::inputs::cam_settings::{find_settings, load_cam_job};
use crate::inputs::job_inputs::OperationInput;
use crate::inputs::load_job_inputs;
use crate::nc::registry::dialect_for;
use crate::outputs::optimize_files::write_optimize_files;
use crate::outputs::programs::{Destination, write_rewritten};
use crate::outputs::simulation_files::write_simulation_files;
use crate::outputs::text::{mm_or_na, verdict_text};
use crate::pipeline::optimize::optimize;
use crate::pipeline::program_edits::optimized_programs;
use crate::pipeline::report_maps::{optimization_maps, simulation_maps};
use crate::pipeline::verdict::optimization_verdict;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What `robomach cam` was asked.
#[derive(Debug, Clone, Default)]
pub struct CamRequest {
    /// The files the CAM wrote (main programs; called files are read beside them).
    pub files: Vec<PathBuf>,
    /// The settings file (default: `robomach.toml` beside each program or one folder up).
    pub settings: Option<PathBuf>,
    /// Replace each original by its optimized program (keeping `<file>.bak`).
    pub in_place: bool,
    /// Draw progress bars.
    pub progress: bool,
    /// Exit 0 even when the recommended plan has points the robot cannot follow.
    pub allow_unreachable: bool,
}

/// The results folder of `program`: `<stem>-robomach/` beside it.
pub fn results_dir(program: &Path) -> PathBuf {
    let stem = program.file_stem().map_or_else(|| "program".to_string(), |s| s.to_string_lossy().into_owned());
    program.with_file_name(format!("{stem}-robomach"))
}

/// Run `robomach cam`; returns the summary the CAM shows. An error is one line naming the file
/// (the full message goes to `<stem>-robomach/robomach-error.txt` when it has more lines).
/// A plan the robot cannot follow fails the run after its results are written (unless
/// `allow_unreachable`).
pub fn run(req: &CamRequest) -> Result<Finished, String> {
    if req.files.is_empty() {
        return Err("robomach cam: expected the program files the CAM wrote".into());
    }
    let mut text = String::new();
    let mut failures: Vec<String> = Vec::new();
    for (k, file) in req.files.iter().enumerate() {
        match one_program(req, file, k) {
            Ok((t, failure)) => {
                text.push_str(&t);
                failures.extend(failure);
            }
            Err(e) => {
                let first = e.lines().next().unwrap_or("failed").to_string();
                if e.lines().nth(1).is_some() {
                    let dir = results_dir(file);
                    let log = dir.join("robomach-error.txt");
                    if std::fs::create_dir_all(&dir).is_ok()
                        && crate::outputs::atomic_write::write_atomic_bytes(&log, e.as_bytes()).is_ok()
                    {
                        return Err(format!("{first} (details: {})", log.display()));
                    }
                }
                return Err(first);
            }
        }
    }
    Ok(Finished { text, failure: if failures.is_empty() { None } else { Some(failures.join("; ")) } })
}

fn one_program(req: &CamRequest, file: &Path, k: usize) -> Result<(String, Option<String>), String> {
    if dialect_for(file).is_none() {
        return Err(format!(
            "{}: not a program robomach reads (expected INFORM .JBI, KRL .src, RAPID .mod/.modx/.prg, Fanuc .LS, G-code .nc/.ngc/.tap/.iso/.mpf/.cnc/.gcode, APT .cl/.cls/.apt/.cldata)",
            file.display()
        ));
    }
    let source = find_settings(file, req.settings.as_deref());
    let job = load_cam_job(file, &source, k)?;
    let inputs = load_job_inputs(&job)?;
    let dialect = match &inputs.operations[0] {
        OperationInput::Program(p) => format!("{:?}", p.dialect),
        OperationInput::Interchange(_) => "Excel interchange".to_string(),
    };
    let o = optimize(&job, &inputs, &Bars { enabled: req.progress })?;
    let (scheduled, compensated) = optimized_programs(&job, &inputs, &o)?;
    let dir = results_dir(file);
    let stem = file.file_stem().map_or_else(|| "program".to_string(), |s| s.to_string_lossy().into_owned());
    let (sim_maps, opt_maps) =
        if job.report { (simulation_maps(&job, &o.initial.simulation), optimization_maps(&job, &o)) } else { (None, None) };
    let mut files = write_simulation_files(&job, &o.initial.simulation, sim_maps, &dir, &format!("{stem}-deviation"))?;
    let w = write_optimize_files(&job, &inputs, &o, &scheduled, compensated.as_ref(), opt_maps, &dir, &stem)?;
    files.extend(w.files);
    let mut replaced = Vec::new();
    if req.in_place {
        let (Some((_, new)), OperationInput::Program(program)) = (scheduled.rewritten.first(), &inputs.operations[0]) else {
            return Err(format!(
                "{}: --in-place: the optimized program could not be written in its own dialect ({}); the results are in {}",
                file.display(),
                scheduled.notes.join("; "),
                dir.display()
            ));
        };
        replaced = write_rewritten(program, new, Destination::InPlace { force: false })?;
    }
    let (i, r) = (&o.initial, &o.ours);
    let mm = |v: f64| v * 1e3;
    let mut t = String::new();
    let _ = writeln!(t, "{}: {dialect} program, settings from {source}", file.display());
    let _ = writeln!(
        t,
        "  max |d| (period mean) {} -> {} mm, points above the {:.3} mm tolerance {} -> {}, feed-move time {:.1} -> {:.1} s",
        mm_or_na(i.summary.base.max_norm, 0, 3),
        mm_or_na(r.summary.base.max_norm, 0, 3),
        mm(job.optimize.upper),
        i.summary.above_tolerance,
        r.summary.above_tolerance,
        i.process_time,
        r.process_time
    );
    let pl = &r.cell.placement;
    let _ = writeln!(
        t,
        "  re-placed: x {:.1} mm, y {:.1} mm, rotation {:.2} deg, tool spin {:.2} deg",
        mm(pl.x),
        mm(pl.y),
        pl.rotation.to_degrees(),
        r.cell.tool_spin.to_degrees()
    );
    for n in job.notes.iter().chain(&w.notes) {
        let _ = writeln!(t, "  note: {n}");
    }
    for f in &replaced {
        let _ = writeln!(
            t,
            "  replaced {} by the optimized program (original kept as {})",
            f.path.display(),
            f.backup.as_ref().map_or_else(|| "-".to_string(), |b| b.display().to_string())
        );
    }
    let _ = writeln!(t, "  results: {} ({} files)", dir.display(), files.len());
    for line in verdict_text(&optimization_verdict(&job, &o)).lines() {
        let _ = writeln!(t, "  {line}");
    }
    let failure = feasibility_failure(&format!("{}: the optimized plan", file.display()), &o.ours.summary, req.allow_unreachable);
    Ok((t, failure))
}
