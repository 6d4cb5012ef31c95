//! Writing the Excel interchange of the published workflow (`docs/nc-formats.md` section 7):
//! sheet `process` with time, the six joint angles and the three forces (units in the headers),
//! and for exported programs a `deviation` sheet with the predicted deviations. Read back by
//! [`read_interchange`](crate::inputs::excel_interchange::read_interchange).

use crate::inputs::excel_interchange::{DEFAULT_JOINT_NAMES, InterchangeTable, MAX_DATA_ROWS, SHEET_NAME, normalize};
use crate::outputs::atomic_write::{OutputError, save_workbook_atomic};
use crate::pipeline::interchange_export::ExcelExport;
use rust_xlsxwriter::{Format, Workbook, XlsxError};
use std::path::{Path, PathBuf};

/// Name of the sheet with the predicted deviations.
pub const DEVIATION_SHEET: &str = "deviation";

/// Header texts as written for `joint_names`.
pub fn interchange_headers(joint_names: &[&str; 6]) -> [String; 10] {
    let j = |i: usize| format!("{} [deg]", joint_names[i]);
    ["time [s]".to_string(), j(0), j(1), j(2), j(3), j(4), j(5), "Fx [N]".to_string(), "Fy [N]".to_string(), "Fz [N]".to_string()]
}

fn check_joint_names(joint_names: &[&str; 6]) -> Result<(), String> {
    for (i, name) in joint_names.iter().enumerate() {
        let n = normalize(name);
        if n.is_empty() {
            return Err(format!("joint name {} is empty", i + 1));
        }
        if name.contains(['[', ']', '(', ')']) {
            return Err(format!("joint name `{name}` must not contain brackets or parentheses"));
        }
        if joint_names[..i].iter().any(|other| normalize(other) == n) {
            return Err(format!("joint name `{name}` is used twice"));
        }
    }
    Ok(())
}

/// Writes `t` as the interchange workbook at `path` (atomically): sheet `process`, header row
/// from [`interchange_headers`], angles in degrees, forces in newtons.
pub fn write_interchange(path: &Path, t: &InterchangeTable, joint_names: &[&str; 6]) -> Result<(), OutputError> {
    write_interchange_with_sheets(path, t, joint_names, &|_| Ok(()))
}

/// [`write_interchange`], then `more_sheets` adds further sheets after `process` (e.g. the
/// predicted deviations); the reader ignores them.
pub fn write_interchange_with_sheets(
    path: &Path,
    t: &InterchangeTable,
    joint_names: &[&str; 6],
    more_sheets: &dyn Fn(&mut Workbook) -> Result<(), XlsxError>,
) -> Result<(), OutputError> {
    t.validate().map_err(|m| OutputError::invalid(path, m))?;
    check_joint_names(joint_names).map_err(|m| OutputError::invalid(path, m))?;
    if t.len() > MAX_DATA_ROWS {
        return Err(OutputError::invalid(
            path,
            format!("{} samples do not fit one sheet (at most {MAX_DATA_ROWS} rows)", t.len()),
        ));
    }
    let mut workbook = Workbook::new();
    build_interchange(&mut workbook, t, joint_names).map_err(|e| OutputError::xlsx(path, e))?;
    more_sheets(&mut workbook).map_err(|e| OutputError::xlsx(path, e))?;
    save_workbook_atomic(path, &mut workbook)
}

fn build_interchange(workbook: &mut Workbook, t: &InterchangeTable, joint_names: &[&str; 6]) -> Result<(), XlsxError> {
    let bold = Format::new().set_bold();
    let sheet = workbook.add_worksheet_with_constant_memory()?;
    sheet.set_name(SHEET_NAME)?;
    for col in 0..10u16 {
        sheet.set_column_width(col, 13)?;
    }
    sheet.set_freeze_panes(1, 0)?;
    for (col, h) in interchange_headers(joint_names).iter().enumerate() {
        sheet.write_string_with_format(0, col as u16, h.as_str(), &bold)?;
    }
    for i in 0..t.len() {
        let row = (i + 1) as u32;
        sheet.write_number(row, 0, t.time[i])?;
        for j in 0..6 {
            sheet.write_number(row, 1 + j as u16, t.q[i][j].to_degrees())?;
        }
        for k in 0..3 {
            sheet.write_number(row, 7 + k as u16, t.force[i][k])?;
        }
    }
    Ok(())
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
            sheet.write_number(row, 5, crate::outputs::one_based(p.motion) as f64)?;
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
    use crate::inputs::excel_interchange::read_interchange;
    use crate::inputs::excel_interchange::read_interchange_with_names;
    use crate::outputs::atomic_write::tests::test_dir;
    use approx::assert_relative_eq;
    use calamine::{Data, Reader, open_workbook_auto};
    use nalgebra::Vector3;
    use robomach::robot::Joints;

    fn sample_table(n: usize) -> InterchangeTable {
        let mut t = InterchangeTable::default();
        for i in 0..n {
            let s = i as f64;
            t.time.push(0.004 * s);
            t.q.push(Joints::new(
                0.1 + 0.01 * s,
                -0.7 + 0.003 * s,
                1.2345678901234 - 0.002 * s,
                -3.1,
                std::f64::consts::FRAC_PI_3 * (s * 0.1).sin(),
                2.0e-7 * s,
            ));
            t.force.push(Vector3::new(120.5 + s, -33.25 * s, 1e-3 * s - 80.0));
        }
        t
    }

    #[test]
    fn interchange_round_trip() {
        let dir = test_dir("ic-roundtrip");
        let path = dir.join("process.xlsx");
        let t = sample_table(50);
        write_interchange(&path, &t, &DEFAULT_JOINT_NAMES).unwrap();
        let back = read_interchange(&path).unwrap();
        assert_eq!(back.len(), t.len());
        for i in 0..t.len() {
            assert_relative_eq!(back.time[i], t.time[i], epsilon = 1e-12);
            for j in 0..6 {
                assert_relative_eq!(back.q[i][j], t.q[i][j], epsilon = 1e-12);
            }
            for k in 0..3 {
                assert_relative_eq!(back.force[i][k], t.force[i][k], epsilon = 1e-12);
            }
        }
        // The file holds degrees and the documented headers.
        let mut wb = open_workbook_auto(&path).unwrap();
        assert_eq!(wb.sheet_names(), vec!["process".to_string()]);
        let r = wb.worksheet_range("process").unwrap();
        let headers: Vec<String> = (0..10).map(|c| r.get((0, c)).unwrap().to_string()).collect();
        assert_eq!(
            headers,
            ["time [s]", "S [deg]", "L [deg]", "U [deg]", "R [deg]", "B [deg]", "T [deg]", "Fx [N]", "Fy [N]", "Fz [N]"]
        );
        match r.get((1, 1)) {
            Some(Data::Float(v)) => assert_relative_eq!(*v, 0.1f64.to_degrees(), epsilon = 1e-12),
            other => panic!("unexpected {other:?}"),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn interchange_round_trip_custom_joint_names() {
        let dir = test_dir("ic-names");
        let path = dir.join("p.xlsx");
        let t = sample_table(5);
        let names = ["Base", "Shoulder", "Elbow", "Wrist1", "Wrist2", "Flange"];
        write_interchange(&path, &t, &names).unwrap();
        // Positional fallback without the names, and by name with them.
        for back in [read_interchange(&path).unwrap(), read_interchange_with_names(&path, &names).unwrap()] {
            for i in 0..t.len() {
                assert_relative_eq!(back.q[i], t.q[i], epsilon = 1e-12);
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn interchange_write_rejects_bad_tables() {
        let dir = test_dir("ic-bad");
        let path = dir.join("p.xlsx");
        let mut t = sample_table(3);
        t.force.pop();
        let e = write_interchange(&path, &t, &DEFAULT_JOINT_NAMES).unwrap_err();
        assert!(e.to_string().contains("different lengths"), "{e}");
        let mut t = sample_table(3);
        t.time[2] = 0.0;
        assert!(write_interchange(&path, &t, &DEFAULT_JOINT_NAMES).is_err());
        let mut t = sample_table(3);
        t.q[1][3] = f64::NAN;
        assert!(write_interchange(&path, &t, &DEFAULT_JOINT_NAMES).is_err());
        let t = sample_table(3);
        assert!(write_interchange(&path, &t, &["S", "L", "U", "R", "B", "s"]).is_err());
        assert!(!path.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod export_tests {
    use super::*;
    use crate::inputs::excel_interchange::{SHEET_NAME, read_interchange};
    use crate::inputs::job::Job;
    use crate::inputs::job_inputs::{OperationInput, load_operation};
    use crate::pipeline::interchange_export::{already_interchange, export_program};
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
        let e = export_program(&job, &program, load_operation(&program, &job.nc_options).unwrap(), 0).unwrap();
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
        std::fs::write(dir.join("part.nc"), "G1 X10 F600\n").unwrap();
        let input = || load_operation(&dir.join("part.nc"), &job.nc_options).unwrap();
        let e = export_program(&job, &dir.join("part.nc"), input(), 3).unwrap_err().to_string();
        assert!(e.contains("operation 4 does not exist"), "{e}");
        let table = OperationInput::Interchange(Default::default());
        let e = export_program(&job, &dir.join("process.xlsx"), table, 0).unwrap_err().to_string();
        assert!(e.contains("already an Excel interchange"), "{e}");
        assert!(already_interchange(&dir.join("process.xlsx")).to_string().contains("process.xlsx: already"));
        let e = load_operation(&dir.join("missing.nc"), &job.nc_options).unwrap_err().to_string();
        assert!(e.contains("missing.nc"), "{e}");
    }
}
