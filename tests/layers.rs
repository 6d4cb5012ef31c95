//! The layers of `robomach-postproc` (see its `lib.rs`): readers turn files into values, the
//! pipeline turns values into values without touching the file system, writers turn values into
//! files, and nothing imports upward.
//!
//! - `pipeline_runs_on_loaded_values_without_files`: the job and every file it names are read,
//!   the folder they came from is deleted, and then every pipeline stage runs with a fresh, empty
//!   working directory: it succeeds (so it read nothing), and the working directory is still
//!   empty afterwards (so it wrote nothing there). The working directory is made read-only too;
//!   that binds only where the tests do not run as root (root ignores permission bits), which is
//!   why the empty-folder and deleted-inputs checks carry the proof.
//! - `no_module_imports_a_layer_above_it` and `the_pipeline_has_no_file_system_calls` read the
//!   sources (test modules left out).

#![allow(clippy::unwrap_used)]

use robomach_postproc::inputs::job::load_job;
use robomach_postproc::inputs::job_inputs::{OperationInput, load_job_inputs, load_operation};
use robomach_postproc::pipeline::NoProgress;
use robomach_postproc::pipeline::dynamic_simulation::{DynamicMode, simulate_dynamics};
use robomach_postproc::pipeline::interchange_export::export_program;
use robomach_postproc::pipeline::modal::{Sweep, pose_model, receptance_sweep};
use robomach_postproc::pipeline::optimize::optimize;
use robomach_postproc::pipeline::program_edits::{optimized_programs, rewrite_program};
use robomach_postproc::pipeline::report_maps::{optimization_maps, simulation_maps};
use robomach_postproc::pipeline::rewrite::{RewriteEdits, rewrite_edits};
use robomach_postproc::pipeline::simulate::simulate;
use robomach_postproc::pipeline::stiffness::{pose_stiffness, stiffness_map_run};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let target = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &target);
        } else {
            std::fs::copy(&p, &target).unwrap();
        }
    }
}

#[test]
fn pipeline_runs_on_loaded_values_without_files() {
    let base = std::env::temp_dir().join(format!("robomach-layers-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let samples = base.join("samples");
    copy_dir(&root().join("samples"), &samples);
    // Read everything: the job, its programs, and a second program for the per-program stages.
    let job = load_job(&samples.join("jobs/bracket.toml")).unwrap();
    let inputs = load_job_inputs(&job).unwrap();
    let inform = samples.join("inform/FINISH.JBI");
    let inform_input = load_operation(&inform, &job.nc_options).unwrap();
    let OperationInput::Program(inform_program) = inform_input.clone() else { panic!("a program") };
    // The files are gone; the working directory is new, empty and read-only.
    std::fs::remove_dir_all(&samples).unwrap();
    let cwd = base.join("cwd");
    std::fs::create_dir_all(&cwd).unwrap();
    let mut perm = std::fs::metadata(&cwd).unwrap().permissions();
    perm.set_readonly(true);
    std::fs::set_permissions(&cwd, perm).unwrap();
    std::env::set_current_dir(&cwd).unwrap();

    let sim = simulate(&job, &inputs, &NoProgress).unwrap();
    assert!(sim.summary.cutting_points > 100 && sim.summary.ok > 100);
    assert!(simulation_maps(&job, &sim).is_some());
    let dynamic = simulate_dynamics(&job, &inputs, &sim, DynamicMode::Harmonic).unwrap();
    assert_eq!(dynamic.points.len(), sim.points.len());
    let o = optimize(&job, &inputs, &NoProgress).unwrap();
    assert!(optimization_maps(&job, &o).is_some());
    let (scheduled, compensated) = optimized_programs(&job, &inputs, &o).unwrap();
    assert_eq!(scheduled.rewritten.len(), 1, "{:?}", scheduled.notes);
    let compensated = compensated.unwrap();
    assert_eq!(compensated.rewritten.len(), 1, "{:?}", compensated.notes);
    let export = export_program(&job, &inform, inform_input, 0).unwrap();
    assert!(export.table.len() > 10);
    let edits = RewriteEdits { feed_scale: Some(0.8), max_lines_per_page: Some(25), ..Default::default() };
    let e = rewrite_edits(&inform_program, &inform, Some(&job), &job.nc_options, &edits).unwrap();
    assert!(!e.edits.feeds.is_empty());
    assert!(rewrite_program(&inform_program, &e.edits, &job.nc_options).unwrap().len() > 1, "paged");
    let tcp = robomach::robot::Frame::from(&job.cell.tcp);
    let q = job.path.home;
    let pm = pose_model(&job.robot, &tcp, &job.dynamics, &inputs.user_links, &q, "home").unwrap();
    let (f, h) = receptance_sweep(&pm, &Sweep { f_min_hz: 1.0, f_max_hz: 50.0, points: 20, log: false }).unwrap();
    assert_eq!((f.len(), h.len()), (20, 20));
    let force = nalgebra::Vector3::new(-100.0, -100.0, 100.0);
    assert!(pose_stiffness(&job.robot, &tcp, &q, &force, "home").unwrap().stiffness.stiffness.is_some());
    let grid = robomach::stiffness_map::MapGrid {
        min: nalgebra::Vector3::new(-0.2, -0.2, 0.0),
        max: nalgebra::Vector3::new(0.2, 0.2, 0.2),
        spacing: 0.2,
    };
    assert_eq!(stiffness_map_run(&job.robot, &job.cell, &job.path, &grid, None, &NoProgress).unwrap().points.len(), 3 * 3 * 2);

    assert_eq!(std::fs::read_dir(&cwd).unwrap().count(), 0, "the pipeline wrote into the working directory");
    assert!(!samples.exists(), "the pipeline re-created an input folder");
    let names: Vec<_> = std::fs::read_dir(&base).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("cwd")], "nothing else appeared beside it");
    std::env::set_current_dir(root()).unwrap();
    let mut perm = std::fs::metadata(&cwd).unwrap().permissions();
    #[allow(clippy::permissions_set_readonly_false)]
    perm.set_readonly(false);
    std::fs::set_permissions(&cwd, perm).unwrap();
    let _ = std::fs::remove_dir_all(&base);
}

/// The `.rs` files below `dir` with their code: comments and test modules (`#[cfg(test)]` to
/// the end of the file, where this crate keeps them) left out.
fn sources(dir: &Path) -> Vec<(PathBuf, String)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") && p.file_name().is_some_and(|n| n != "tests.rs") {
                let text = std::fs::read_to_string(&p).unwrap();
                let code = text.split("#[cfg(test)]").next().unwrap_or("");
                // Comments (doc links may name any layer) are not imports.
                let code: String = code.lines().filter(|l| !l.trim_start().starts_with("//")).map(|l| format!("{l}\n")).collect();
                out.push((p, code));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn no_module_imports_a_layer_above_it() {
    let src = root().join("postproc/src");
    // Each layer and the layers it must not name.
    let rules: [(&str, &[&str]); 5] = [
        ("nc", &["inputs", "pipeline", "outputs", "cli"]),
        ("inputs", &["pipeline", "outputs", "cli"]),
        ("pipeline", &["outputs", "cli"]),
        ("outputs", &["cli"]),
        ("diagnostics.rs", &["inputs", "pipeline", "outputs", "cli", "nc"]),
    ];
    let mut bad = Vec::new();
    for (layer, above) in rules {
        let path = src.join(layer);
        let files = if path.is_dir() { sources(&path) } else { vec![(path.clone(), std::fs::read_to_string(&path).unwrap())] };
        assert!(!files.is_empty(), "{layer}");
        for (file, code) in files {
            for up in above {
                if code.contains(&format!("crate::{up}::")) || code.contains(&format!("crate::{up}}}")) {
                    bad.push(format!("{} names crate::{up}", file.strip_prefix(&src).unwrap().display()));
                }
            }
        }
    }
    assert!(bad.is_empty(), "imports that run upward:\n{}", bad.join("\n"));
}

#[test]
fn the_pipeline_has_no_file_system_calls() {
    let forbidden = [
        "std::fs",
        "File::",
        "OpenOptions",
        "read_to_string",
        "canonicalize",
        ".exists()",
        "write_atomic",
        "create_dir",
        "read_dir",
    ];
    let mut bad = Vec::new();
    for (file, code) in sources(&root().join("postproc/src/pipeline")) {
        for f in forbidden {
            if code.contains(f) {
                bad.push(format!("{}: {f}", file.display()));
            }
        }
    }
    assert!(bad.is_empty(), "file-system calls in the pipeline:\n{}", bad.join("\n"));
}
