//! `robomach export-excel`: a program of any dialect plus a job's settings (robot, cell, tool,
//! material, one operation's cutting conditions) -> the Excel interchange workbook of the
//! published workflow ([`crate::excel_interchange`], nc-formats.md "Excel interchange").
//!
//! The program is read and simulated exactly as by `simulate` ([`build_toolpath`],
//! [`simulate_toolpath`]): toolpath in the part frame, IK along the path, milling forces, and the
//! quasi-static deviation. Written per toolpath point:
//! - sheet `process` (the published layout, read back by
//!   [`read_interchange`](crate::excel_interchange::read_interchange)): `time [s]`, the six
//!   controller joint angles `S..T [deg]` and the mean cutting force on the tool over a tooth
//!   period in the robot base `Fx Fy Fz [N]`. The time advances along feed moves at their feed
//!   (`ds / v`); rapid and joint moves take no time (their duration depends on the controller).
//!   Points without an IK solution are left out (counted in the warnings).
//! - sheet `deviation` (added for the user; the reader ignores it): the same time, the
//!   predicted tool deviation in the robot base (period mean) `dx dy dz [mm]`, `|d| [mm]`, and
//!   the source motion and line of each row.
//!
//! Simulating the written `process` sheet gives the same deviations as simulating the program
//! (the forces are the ones the deviations were computed with).

use crate::atomic_write::OutputError;
use crate::excel_interchange::{DEFAULT_JOINT_NAMES, InterchangeTable, write_interchange_with_sheets};
use crate::job::Job;
use crate::simulate::{RunError, Simulation, build_toolpath, simulate_toolpath};
use robomach::toolpath::{ClPoint, MotionKind};
use rust_xlsxwriter::{Format, Workbook, XlsxError};
use std::path::{Path, PathBuf};

/// Name of the sheet with the predicted deviations.
pub const DEVIATION_SHEET: &str = "deviation";

/// The interchange rows of a simulated toolpath: for every point with joint values, the time
/// along the path at `feed` (per point, m/s), its joint angles and mean base-frame force; and the
/// indices of the points written. `sim.points[i]` belongs to `points[i]`.
pub fn interchange_from_simulation(points: &[ClPoint], feed: &[f64], sim: &Simulation) -> (InterchangeTable, Vec<usize>) {
    let mut t = InterchangeTable::default();
    let mut rows = Vec::new();
    let mut time = 0.0;
    for (i, d) in sim.points.iter().enumerate().take(points.len().min(feed.len())) {
        if i > 0 && points[i].kind == MotionKind::Feed && feed[i] > 0.0 {
            time += (points[i].position - points[i - 1].position).norm() / feed[i];
        }
        if !d.q.iter().all(|v| v.is_finite()) {
            continue;
        }
        t.time.push(time);
        t.q.push(d.q);
        t.force.push(d.force_base.mean);
        rows.push(i);
    }
    (t, rows)
}

/// An exported program.
#[derive(Debug, Clone)]
pub struct ExcelExport {
    /// The `process` rows.
    pub table: InterchangeTable,
    /// Index into `simulation.points` of each row.
    pub rows: Vec<usize>,
    /// The simulation the rows come from.
    pub simulation: Simulation,
}

/// Simulate `program` with the settings of `job` and its operation `operation` (0-based; the
/// operation's own program is replaced by `program`).
pub fn export_program(job: &Job, program: &Path, operation: usize) -> Result<ExcelExport, RunError> {
    let Some(op) = job.operations.get(operation) else {
        return Err(RunError(format!(
            "{}: operation {} does not exist: the job has {} operation(s)",
            job.source.display(),
            operation + 1,
            job.operations.len()
        )));
    };
    if program
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("xlsx") || e.eq_ignore_ascii_case("xlsm"))
    {
        return Err(RunError(format!(
            "{}: already an Excel interchange workbook: expected a robot program or toolpath",
            program.display()
        )));
    }
    let mut job = job.clone();
    job.operations = vec![crate::job::Operation { program: program.to_path_buf(), ..op.clone() }];
    let toolpath = build_toolpath(&job)?;
    let mut simulation = simulate_toolpath(&job, &job.cell, &toolpath, false)?;
    let feed: Vec<f64> = toolpath.points.iter().map(|p| p.feed).collect();
    let (table, rows) = interchange_from_simulation(&toolpath.points, &feed, &simulation);
    let dropped = toolpath.points.len() - rows.len();
    if dropped > 0 {
        simulation.warnings.push(format!("{dropped} toolpath points have no IK solution and are not in the interchange"));
    }
    if table.is_empty() {
        return Err(RunError(format!("{}: no reachable toolpath point to export", program.display())));
    }
    Ok(ExcelExport { table, rows, simulation })
}

/// Write `export` to `path` (atomically): sheets `process` and `deviation`.
pub fn write_excel_export(path: &Path, export: &ExcelExport) -> Result<(), OutputError> {
    let deviation = |wb: &mut Workbook| -> Result<(), XlsxError> {
        let bold = Format::new().set_bold();
        let sheet = wb.add_worksheet_with_constant_memory()?;
        sheet.set_name(DEVIATION_SHEET)?;
        let headers =
            ["time [s]", "dx base mean [mm]", "dy base mean [mm]", "dz base mean [mm]", "|d| mean [mm]", "motion", "line"];
        for (c, h) in headers.iter().enumerate() {
            sheet.set_column_width(c as u16, 16)?;
            sheet.write_string_with_format(0, c as u16, *h, &bold)?;
        }
        for (r, (&i, &time)) in export.rows.iter().zip(&export.table.time).enumerate() {
            let p = &export.simulation.points[i];
            let d = p.deviation_base.mean * 1e3;
            let row = r as u32 + 1;
            sheet.write_number(row, 0, time)?;
            for k in 0..3 {
                sheet.write_number(row, 1 + k as u16, d[k])?;
            }
            sheet.write_number(row, 4, d.norm())?;
            sheet.write_number(row, 5, p.motion as f64)?;
            sheet.write_number(row, 6, p.line as f64)?;
        }
        Ok(())
    };
    write_interchange_with_sheets(path, &export.table, &DEFAULT_JOINT_NAMES, &deviation)
}

/// Default output path: `PROGRAM-interchange.xlsx` beside the program.
pub fn default_output(program: &Path) -> PathBuf {
    let stem = program.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "program".into());
    program.with_file_name(format!("{stem}-interchange.xlsx"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::excel_interchange::{SHEET_NAME, read_interchange};
    use calamine::{Reader, Xlsx, open_workbook};
    use robomach::kinematics::Chain;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("robomach-excel-export-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn job(dir: &Path) -> Job {
        let no_urdf =
            |_: &Path, _: Option<&str>, _: Option<[f64; 6]>| -> Result<robomach::robot::Robot, String> { Err("no URDF".into()) };
        let toml = "[tool]\nlength_mm = 300\n[path]\nsample_spacing_mm = 5\n[[operation]]\nprogram = \"other.nc\"\naxial_depth_mm = 5\nradial_depth_mm = 1\nspindle_rpm = 10000\n";
        Job::from_toml(toml, &dir.join("job.toml"), dir, &no_urdf).unwrap()
    }

    #[test]
    fn export_reads_back_with_the_times_joints_and_forces_written() {
        let dir = scratch("roundtrip");
        let job = job(&dir);
        // 60 mm at 600 mm/min (6 s), then 30 mm at 1200 mm/min (1.5 s); the rapids take no time.
        let program = dir.join("part.nc");
        std::fs::write(&program, "G21 G90 G94\nG0 X0 Y0 Z5\nG1 Z0 F600\nG1 X60\nG1 Y30 F1200\nG0 Z20\nM30\n").unwrap();
        let e = export_program(&job, &program, 0).unwrap();
        let out = dir.join("part-interchange.xlsx");
        write_excel_export(&out, &e).unwrap();
        let back = read_interchange(&out).unwrap();
        assert_eq!(back.len(), e.table.len());
        assert!(back.len() > 15, "{} rows", back.len());
        // Time: the plunge is 5 mm at 10 mm/s (0.5 s), then 6 s and 1.5 s.
        assert!((back.time.last().unwrap() - 8.0).abs() < 1e-9, "{:?}", back.time.last());
        for i in 0..back.len() {
            assert_eq!(back.time[i], e.table.time[i]);
            for j in 0..6 {
                // Written in degrees (f64, shortest round-trip text), read back in radians.
                assert!((back.q[i][j] - e.table.q[i][j]).abs() < 1e-13, "row {i} joint {j}");
            }
            assert_eq!(back.force[i], e.table.force[i], "row {i}");
        }
        // The joint angles put the tool tip on the programmed path (FK, independent of the IK).
        let chain = Chain::new(&job.robot);
        let part = job.cell.part_in_base();
        for (r, &i) in e.rows.iter().enumerate() {
            let tip = chain.tool_pose(&back.q[r], &job.cell.tcp_frame()).p;
            let expected = part.transform_point(&e.simulation.points[i].position_part);
            assert!((tip - expected).norm() < 1e-6, "row {r}: {tip} vs {expected}");
        }
        // Cutting rows carry a force, rapids none.
        assert!(e.rows.iter().zip(&back.force).any(|(&i, f)| e.simulation.points[i].cutting && f.norm() > 1.0));
        assert!(e.rows.iter().zip(&back.force).all(|(&i, f)| e.simulation.points[i].cutting || f.norm() == 0.0));
        // The deviation sheet has a row per process row.
        let mut wb: Xlsx<_> = open_workbook(&out).unwrap();
        assert_eq!(wb.sheet_names(), [SHEET_NAME, DEVIATION_SHEET]);
        assert_eq!(wb.worksheet_range(DEVIATION_SHEET).unwrap().height(), back.len() + 1);
    }

    #[test]
    fn bad_requests_are_errors() {
        let dir = scratch("bad");
        let job = job(&dir);
        let e = export_program(&job, &dir.join("part.nc"), 3).unwrap_err().to_string();
        assert!(e.contains("operation 4 does not exist"), "{e}");
        let e = export_program(&job, &dir.join("process.xlsx"), 0).unwrap_err().to_string();
        assert!(e.contains("already an Excel interchange"), "{e}");
        let e = export_program(&job, &dir.join("missing.nc"), 0).unwrap_err().to_string();
        assert!(e.contains("missing.nc"), "{e}");
    }
}
