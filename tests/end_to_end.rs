//! End-to-end tests: run the `robomach` binary on the files in `samples/` and check its outputs
//! with independent readers (calamine for the workbook, plain text parsing for CSV).

#![allow(clippy::unwrap_used)]

use calamine::{Data, DataType as _, Reader, Xlsx, open_workbook};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn robomach(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robomach")).args(args).arg("--quiet").output().expect("the robomach binary runs")
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("robomach-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Rows of a CSV file as strings (header first).
fn csv(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| l.split(',').map(str::to_string).collect()).collect()
}

fn column(rows: &[Vec<String>], name: &str) -> usize {
    rows[0].iter().position(|h| h == name).unwrap_or_else(|| panic!("column {name} in {:?}", rows[0]))
}

#[test]
fn demo_runs_without_files_and_writes_readable_outputs() {
    let out = scratch("demo");
    let o = robomach(&["demo", "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("tool deviation [mm]") && stdout.contains("NOT to the standard"), "{stdout}");
    assert!(stdout.contains("demo-deviation.xlsx"), "says where the outputs are: {stdout}");
    let rows = csv(&out.join("demo-deviation-points.csv"));
    assert!(rows.len() > 500, "a dense toolpath: {} rows", rows.len());
    let status = column(&rows, "status");
    assert!(rows[1..].iter().all(|r| r[status] == "ok"), "the demo part is reachable everywhere");
    // The workbook opens with calamine and holds the same points.
    let mut wb: Xlsx<_> = open_workbook(out.join("demo-deviation.xlsx")).unwrap();
    let names = wb.sheet_names();
    assert_eq!(names[0], "Summary");
    let points = wb.worksheet_range("Points").unwrap();
    assert_eq!(points.height(), rows.len());
    // Deviations are physical: tenths of a millimetre at most for a finishing cut, y softest.
    let dy = column(&rows, "dy base mean [mm]");
    let max_dy = rows[1..].iter().filter_map(|r| r[dy].parse::<f64>().ok()).fold(0.0, |m: f64, v| m.max(v.abs()));
    assert!(max_dy > 0.005 && max_dy < 1.0, "max |dy| = {max_dy} mm");
}

#[test]
fn simulate_sample_job_and_urdf_robot_agree() {
    let out = scratch("bracket");
    let job = root().join("samples/jobs/bracket.toml");
    let o = robomach(&["simulate", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    // G-code is read by the NC reader: the G54 work offset is the part frame, not ignored.
    assert!(!stdout.contains("warning"), "no reader warning for this program: {stdout}");
    let preset = csv(&out.join("bracket-deviation-points.csv"));
    // The same job with the robot loaded from the URDF sample gives the same deviations.
    let urdf_job = std::fs::read_to_string(&job).unwrap().replace(
        "preset = \"gp225\"",
        "urdf = \"../robots/gp225.urdf\"\nstiffness = [8.8525e5, 1.9915e6, 1.9944e6, 1.6663e5, 3.0243e5, 4.85e3]",
    );
    let urdf_path = root().join("samples/jobs").join(format!("bracket-urdf-{}.toml", std::process::id()));
    std::fs::write(&urdf_path, urdf_job).unwrap();
    let out2 = scratch("bracket-urdf");
    let o = robomach(&["simulate", urdf_path.to_str().unwrap(), "--out", out2.to_str().unwrap()]);
    let _ = std::fs::remove_file(&urdf_path);
    assert!(o.status.success(), "{:?}", text(&o));
    let stem = urdf_path.file_stem().unwrap().to_string_lossy().into_owned();
    let urdf = csv(&out2.join(format!("{stem}-deviation-points.csv")));
    assert_eq!(preset.len(), urdf.len());
    let dy = column(&preset, "dy base mean [mm]");
    for (a, b) in preset[1..].iter().zip(&urdf[1..]) {
        let (x, y): (f64, f64) = (a[dy].parse().unwrap(), b[dy].parse().unwrap());
        assert!((x - y).abs() < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn stiffness_command_prints_the_oracle() {
    let o = robomach(&["stiffness"]);
    let (stdout, _) = text(&o);
    assert!(o.status.success());
    // `docs/data.md` oracle: 1/C = 707.6, 156.4, 428.0 N/mm; Eq. 15 K = 1054, 156.4, 534 N/mm
    assert!(stdout.contains("707.6, 156.4, 428.0"), "{stdout}");
    assert!(stdout.contains("K_y = 156.4"), "{stdout}");
    assert!(stdout.contains("156.4 / 395.3 / 819.7"), "{stdout}");
    let o = robomach(&["stiffness", "--q-deg", "0,100,0,0,0,0"]);
    assert!(!o.status.success() && text(&o).1.contains("outside the joint limits"));
}

#[test]
fn bad_inputs_are_clear_errors_not_panics() {
    let dir = scratch("bad");
    let job = dir.join("job.toml");
    std::fs::write(&job, "[[operation]]\nprogram = \"p.nc\"\naxial_depth_mm = 5\nradial_dept_mm = 1\nspindle_rpm = 9000\n")
        .unwrap();
    let o = robomach(&["simulate", job.to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success());
    assert!(stderr.contains("job.toml:4:1") && stderr.contains("radial_dept_mm"), "{stderr}");
    assert!(!stderr.contains("panicked"));
    // A bad program line: file:line:col of the G-code.
    std::fs::write(&job, "[[operation]]\nprogram = \"p.nc\"\naxial_depth_mm = 5\nradial_depth_mm = 1\nspindle_rpm = 9000\n")
        .unwrap();
    std::fs::write(dir.join("p.nc"), "G21 G90\nG1 X10 Y5 F1000\nG1 X1 Y\n").unwrap();
    let o = robomach(&["simulate", job.to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success());
    assert!(stderr.contains("p.nc:3:"), "{stderr}");
    // A missing program names the file.
    std::fs::remove_file(dir.join("p.nc")).unwrap();
    let o = robomach(&["simulate", job.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).1.contains("p.nc"));
}

#[test]
fn excel_interchange_rows_are_simulated() {
    use nalgebra::Vector3;
    use robomach::robot::Joints;
    use robomach_postproc::inputs::excel_interchange::InterchangeTable;
    use robomach_postproc::outputs::interchange_workbook::write_interchange;
    let dir = scratch("interchange");
    // Two rows at the `docs/data.md` oracle pose: no force, then the Eq. 15 force in the base.
    let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
    let t = InterchangeTable {
        time: vec![0.0, 0.01],
        q: vec![q, q],
        force: vec![Vector3::zeros(), Vector3::new(-100.0, -100.0, 100.0)],
    };
    write_interchange(&dir.join("process.xlsx"), &t, &["S", "L", "U", "R", "B", "T"]).unwrap();
    std::fs::write(dir.join("job.toml"), "[tool]\nlength_mm = 300\n[[operation]]\nprogram = \"process.xlsx\"\naxial_depth_mm = 5\nradial_depth_mm = 1\nspindle_rpm = 9000\n").unwrap();
    let o = robomach(&["simulate", dir.join("job.toml").to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let rows = csv(&dir.join("job-deviation-points.csv"));
    assert_eq!(rows.len(), 3);
    let c = ["dx base mean [mm]", "dy base mean [mm]", "dz base mean [mm]"].map(|n| column(&rows, n));
    let d: Vec<f64> = c.iter().map(|&i| rows[2][i].parse().unwrap()).collect();
    // `docs/data.md`: deflection (-0.0949, -0.6395, +0.1872) mm
    assert!((d[0] + 0.0949).abs() < 1e-4 && (d[1] + 0.6395).abs() < 1e-4 && (d[2] - 0.1872).abs() < 1e-4, "{d:?}");
    let d0: f64 = rows[1][c[1]].parse().unwrap();
    assert_eq!(d0, 0.0);
}

#[test]
fn help_lists_the_commands() {
    let o = Command::new(env!("CARGO_BIN_EXE_robomach")).arg("--help").output().unwrap();
    let (stdout, _) = text(&o);
    for c in ["demo", "simulate", "stiffness", "materials"] {
        assert!(stdout.contains(c), "{stdout}");
    }
    let _ = Data::Empty;
}

/// Whether a G-code program's last block is its `M30` and its N numbers increase (inserted
/// blocks renumber the file where no number is free between their neighbours).
fn ends_with_m30_numbered_in_order(g: &str) -> bool {
    let blocks: Vec<&str> = g.lines().map(str::trim).filter(|l| !l.is_empty() && *l != "%").collect();
    let numbers: Vec<u64> = blocks
        .iter()
        .filter_map(|l| l.strip_prefix('N').map(|r| r.chars().take_while(char::is_ascii_digit).collect::<String>()))
        .filter_map(|d| d.parse().ok())
        .collect();
    blocks.last().is_some_and(|l| l.starts_with('N') && l.ends_with(" M30")) && numbers.windows(2).all(|w| w[0] < w[1])
}

#[test]
fn optimize_writes_setup_programs_and_a_before_after_table() {
    let out = scratch("optimize");
    let job = root().join("samples/jobs/bracket.toml");
    let o = robomach(&["optimize", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("points above the upper tolerance") && stdout.contains("robomach"), "{stdout}");
    let table = csv(&out.join("bracket-before-after.csv"));
    let row = |name: &str| table.iter().find(|r| r[0] == name).unwrap_or_else(|| panic!("row {name}")).clone();
    let max_d = row("max |d| (period mean)");
    let (initial, ours): (f64, f64) = (max_d[2].parse().unwrap(), max_d[5].parse().unwrap());
    // The scheduled plan meets the tolerance wherever the tool's minimum feed allows it and is
    // never worse than the initial plan.
    assert!(ours <= initial + 1e-9, "{ours} vs {initial}");
    let setup = std::fs::read_to_string(out.join("bracket-setup.toml")).unwrap();
    assert!(setup.contains("[placement]") && setup.contains("rotation_deg"));
    // The scheduled program is the job's G-code program rewritten in place of its feeds (and
    // the new placement): readable by our reader, the same blocks outside the edits.
    let g = std::fs::read_to_string(out.join("bracket-scheduled/bracket-finish.nc")).unwrap();
    assert!(g.contains("O1001 (BRACKET FINISH - ROBOMACH SAMPLE)") && ends_with_m30_numbered_in_order(&g), "{g}");
    assert!(!out.join("bracket-scheduled.nc").exists(), "no G-code fallback when the program is rewritten in its dialect");
    // ... and valid G-code for our own reader.
    let files = vec![robomach_postproc::nc::SourceFile { name: "bracket-finish.nc".into(), path: None, text: g }];
    let p = robomach_postproc::nc::NcDialect::parse(&robomach_postproc::nc::gcode_program::Gcode, files, &Default::default())
        .unwrap();
    assert!(p.motions.len() > 10);
    assert!(out.join("bracket-scheduled-interchange.xlsx").exists());
    // The compensated program is the job's G-code program too: the same header and end, every
    // cut a straight move (the arcs' G2/G3 are gone), readable by our reader; no G-code fallback.
    let c = std::fs::read_to_string(out.join("bracket-compensated/bracket-finish.nc")).unwrap();
    assert!(c.contains("O1001 (BRACKET FINISH - ROBOMACH SAMPLE)") && ends_with_m30_numbered_in_order(&c), "{c}");
    assert!(!c.lines().any(|l| l.contains(" G2 ") || l.contains(" G3 ")), "{c}");
    assert!(!out.join("bracket-compensated.nc").exists(), "no G-code fallback when the program is written in its dialect");
    let files = vec![robomach_postproc::nc::SourceFile { name: "bracket-finish.nc".into(), path: None, text: c }];
    let q = robomach_postproc::nc::NcDialect::parse(&robomach_postproc::nc::gcode_program::Gcode, files, &Default::default())
        .unwrap();
    assert!(q.motions.len() > p.motions.len(), "{} vs {}", q.motions.len(), p.motions.len());
    let mut wb: Xlsx<_> = open_workbook(out.join("bracket-optimize.xlsx")).unwrap();
    assert_eq!(wb.sheet_names()[0], "Before-After");
    let feeds = wb.worksheet_range("Feeds").unwrap();
    assert!(feeds.height() > 100);
    // The feed schedule a planner accepts (issue 13): never below the minimum chip thickness
    // (R390 preset 0.010 mm; a_e 0.5 of D16 thins the chip to sin(phi_ex) = 0.348 f_z, so
    // f_z >= 0.0287 mm, F >= 632 mm/min at 11000 rpm, 2 teeth; it used to drop to F220), and the
    // feed moves at most 1.5 times longer than programmed (they used to be 5.4 times).
    let floor = 0.010 / (1.0f64 - (1.0 - 2.0 * 0.5 / 16.0f64).powi(2)).sqrt() * 11000.0 * 2.0;
    assert!((floor - 632.2).abs() < 0.1, "{floor}");
    let mut scheduled = 0;
    for r in feeds.rows().skip(1) {
        let (programmed, ours) = (r[4].get_float().unwrap_or(0.0), r[6].get_float().unwrap_or(0.0));
        if programmed > 0.0 && ours != programmed {
            scheduled += 1;
            assert!(ours >= floor * (1.0 - 1e-9), "F{ours} below the chip-thickness floor F{floor:.1}");
        }
    }
    assert!(scheduled > 0, "the schedule changed some feeds");
    let time = row("process time");
    let (t0, t1): (f64, f64) = (time[2].parse().unwrap(), time[5].parse().unwrap());
    assert!(t1 <= 1.5 * t0 * (1.0 + 1e-9), "cycle time {t1} s vs {t0} s: within the default bound 1.5");
    assert!(stdout.contains("schedules tried") && stdout.contains("<- chosen"), "{stdout}");
    // The user's bound (CLI) holds too.
    let tight = scratch("optimize-tight");
    let o = robomach(&["optimize", job.to_str().unwrap(), "--out", tight.to_str().unwrap(), "--max-cycle-time-ratio", "1.1"]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let table = csv(&tight.join("bracket-before-after.csv"));
    let time = table.iter().find(|r| r[0] == "process time").unwrap();
    let (t0, t1): (f64, f64) = (time[2].parse().unwrap(), time[5].parse().unwrap());
    assert!(t1 <= 1.1 * t0 * (1.0 + 1e-9), "cycle time {t1} s vs {t0} s: within --max-cycle-time-ratio 1.1");
    let o = robomach(&["optimize", job.to_str().unwrap(), "--max-cycle-time-ratio", "0.5"]);
    assert!(!o.status.success() && text(&o).1.contains("--max-cycle-time-ratio"), "{:?}", text(&o));
}

#[test]
fn stiffness_map_marks_unreachable_points() {
    let out = scratch("map");
    let o = robomach(&[
        "stiffness-map",
        "--box-mm",
        "-200,1400,-200,200,0,200",
        "--spacing-mm",
        "200",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let rows = csv(&out.join("stiffness-map.csv"));
    assert_eq!(rows.len(), 1 + 9 * 3 * 2);
    let status = column(&rows, "status");
    assert!(rows[1..].iter().any(|r| r[status] == "unreachable"));
    let ky = column(&rows, "K_y [N/mm]");
    assert!(rows[1..].iter().filter(|r| r[status] == "ok").all(|r| r[ky].parse::<f64>().unwrap() > 10.0));
    let mut wb: Xlsx<_> = open_workbook(out.join("stiffness-map.xlsx")).unwrap();
    assert_eq!(wb.sheet_names().len(), 2, "one sheet per z slice");
    let _ = wb.worksheet_range("z=0").unwrap();
}

#[test]
fn robot_programs_feed_the_digital_model() {
    let dir = scratch("robot-programs");
    for (prog, stem) in [
        ("inform/POCKET.JBI", "inform"),
        ("fanuc/POCKET_FINISH.LS", "fanuc"),
        ("apt/bracket-5axis.cl", "apt"),
        ("rapid/PocketMill.mod", "rapid"),
        ("krl/POCKET_MILL.src", "krl"),
        ("gcode/impeller-5axis.nc", "gcode-5axis"),
    ] {
        let job = dir.join(format!("{stem}.toml"));
        let program = root().join("samples").join(prog);
        std::fs::write(
            &job,
            format!(
                "[[operation]]\nprogram = \"{}\"\naxial_depth_mm = 5\nradial_depth_mm = 1\nspindle_rpm = 10000\n",
                program.display()
            ),
        )
        .unwrap();
        // The samples' approach moves may leave the joint limits in this ad-hoc cell (the run
        // says so and would exit 1): this test is about the readers feeding the model.
        let o = robomach(&["simulate", job.to_str().unwrap(), "--out", dir.to_str().unwrap(), "--allow-unreachable"]);
        assert!(o.status.success(), "{prog}: {:?}", text(&o));
        let rows = csv(&dir.join(format!("{stem}-deviation-points.csv")));
        let cutting = column(&rows, "cutting");
        assert!(rows[1..].iter().filter(|r| r[cutting] == "TRUE").count() > 100, "{prog}");
    }
    // G-code with a G10 L2 work offset, G93 inverse-time and G95 feeds (a short blade tip).
    let job = dir.join("g93.toml");
    let program = root().join("samples/gcode/blade-g93.nc");
    std::fs::write(
        &job,
        format!(
            "[[operation]]\nprogram = \"{}\"\naxial_depth_mm = 5\nradial_depth_mm = 1\nspindle_rpm = 10000\n",
            program.display()
        ),
    )
    .unwrap();
    let o = robomach(&["simulate", job.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let rows = csv(&dir.join("g93-deviation-points.csv"));
    let cutting = column(&rows, "cutting");
    assert!(rows[1..].iter().filter(|r| r[cutting] == "TRUE").count() > 50);
}

#[test]
fn export_excel_writes_the_interchange_that_simulates_like_the_program() {
    let dir = scratch("export-excel");
    let job = root().join("samples/jobs/bracket.toml");
    let program = root().join("samples/fanuc/POCKET_FINISH.LS");
    let xlsx = dir.join("pocket.xlsx");
    let o = robomach(&["export-excel", program.to_str().unwrap(), "--job", job.to_str().unwrap(), "-o", xlsx.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(text(&o).0.contains("pocket.xlsx"));
    let t = robomach_postproc::inputs::excel_interchange::read_interchange(&xlsx).unwrap();
    assert!(t.len() > 100 && t.time.last().unwrap() > &1.0, "{} rows", t.len());
    // The same job on the program and on the exported interchange predicts the same deviations.
    let jobs = |name: &str, prog: &Path| {
        let j = std::fs::read_to_string(&job).unwrap().replace("../gcode/bracket-finish.nc", &prog.display().to_string());
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(&p, j).unwrap();
        let o = robomach(&["simulate", p.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
        assert!(o.status.success(), "{:?}", text(&o));
        csv(&dir.join(format!("{name}-deviation-points.csv")))
    };
    let (a, b) = (jobs("from-program", &program), jobs("from-excel", &xlsx));
    assert_eq!(a.len(), b.len());
    let values = |rows: &[Vec<String>], name: &str| -> Vec<f64> {
        let c = column(rows, name);
        rows[1..].iter().map(|r| r[c].parse().unwrap()).collect()
    };
    // Same joint angles and mean forces (to the CSV's 6 decimals).
    for name in
        ["q1 [deg]", "q2 [deg]", "q3 [deg]", "q4 [deg]", "q5 [deg]", "q6 [deg]", "Fx mean [N]", "Fy mean [N]", "Fz mean [N]"]
    {
        for (x, y) in values(&a, name).iter().zip(values(&b, name)) {
            assert!((x - y).abs() <= 2e-6, "{name}: {x} vs {y}");
        }
    }
    // Deviations: the interchange run deflects under the mean force, the program run averages
    // FK(q + dq(F(t))) over the tooth period; they differ only by the second-order (FK
    // curvature) term: 0.2 % of the largest deviation here.
    for name in ["dx base mean [mm]", "dy base mean [mm]", "dz base mean [mm]"] {
        let (x, y) = (values(&a, name), values(&b, name));
        let max = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(max > 1e-3, "{name}: the program deflects the tool");
        for (x, y) in x.iter().zip(&y) {
            assert!((x - y).abs() <= 0.01 * max, "{name}: {x} vs {y} (max {max})");
        }
    }
    // An interchange is not a program; the program is never overwritten by the output.
    let o = robomach(&["export-excel", xlsx.to_str().unwrap(), "--job", job.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).1.contains("already an Excel interchange"), "{:?}", text(&o));
    let copy = dir.join("POCKET_FINISH.LS");
    std::fs::copy(&program, &copy).unwrap();
    let o = robomach(&["export-excel", copy.to_str().unwrap(), "--job", job.to_str().unwrap(), "-o", copy.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).1.contains("would overwrite the program"), "{:?}", text(&o));
    assert_eq!(std::fs::read(&copy).unwrap(), std::fs::read(&program).unwrap());
    // Without -o the workbook goes beside the program.
    let o = robomach(&["export-excel", copy.to_str().unwrap(), "--job", job.to_str().unwrap()]);
    assert!(o.status.success() && dir.join("POCKET_FINISH-interchange.xlsx").exists(), "{:?}", text(&o));
}

/// One numbering base (issue 13): the points CSV counts points, operations and motions from 1,
/// and a motion number read there is the one `rewrite --motions` edits: the program line of
/// that CSV row is the line whose feed changes.
#[test]
fn points_csv_motion_numbers_are_the_ones_rewrite_takes() {
    let out = scratch("numbering");
    let job = root().join("samples/jobs/bracket.toml");
    let o = robomach(&["simulate", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let rows = csv(&out.join("bracket-deviation-points.csv"));
    let (index, op, motion, line, cut) = (
        column(&rows, "index"),
        column(&rows, "operation"),
        column(&rows, "motion"),
        column(&rows, "line"),
        column(&rows, "cutting"),
    );
    assert_eq!((rows[1][index].as_str(), rows[1][op].as_str()), ("1", "1"), "counted from 1");
    let program = root().join("samples/gcode/bracket-finish.nc");
    let original: Vec<String> = std::fs::read_to_string(&program).unwrap().lines().map(str::to_string).collect();
    // A few cutting motions along the program.
    let cutting: Vec<&Vec<String>> = rows[1..].iter().filter(|r| r[cut] == "TRUE").collect();
    for r in [cutting[0], cutting[cutting.len() / 2], cutting[cutting.len() - 1]] {
        let (m, l): (usize, usize) = (r[motion].parse().unwrap(), r[line].parse().unwrap());
        let edited = out.join(format!("motion-{m}.nc"));
        let o = robomach(&[
            "rewrite",
            program.to_str().unwrap(),
            "--motions",
            &format!("{m}-{m}"),
            "--feed-mm-min",
            "777",
            "-o",
            edited.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        // without the header comment the rewrite adds (after the O number)
        let new: Vec<String> = std::fs::read_to_string(&edited)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with("(robomach"))
            .map(str::to_string)
            .collect();
        let changed: Vec<usize> = (0..new.len().min(original.len())).filter(|&i| new[i] != original[i]).map(|i| i + 1).collect();
        assert!(changed.contains(&l) && new[l - 1].contains("F777"), "motion {m} (line {l}): changed lines {changed:?}");
    }
}

#[test]
fn rewrite_scales_feeds_keeps_the_original_and_backs_up_in_place() {
    let dir = scratch("rewrite");
    for f in ["POCKET_MILL.src", "POCKET_MILL.dat"] {
        std::fs::copy(root().join("samples/krl").join(f), dir.join(f)).unwrap();
    }
    let src = dir.join("POCKET_MILL.src");
    let original = std::fs::read_to_string(&src).unwrap();
    // No destination: refused, nothing written.
    let o = robomach(&["rewrite", src.to_str().unwrap(), "--feed-scale", "0.8"]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("--in-place"), "{:?}", text(&o));
    // Into a new directory: the .src with 0.8 x every $VEL.CP of a cutting motion, the .dat copied.
    let out = dir.join("out");
    let o = robomach(&["rewrite", src.to_str().unwrap(), "--feed-scale", "0.8", "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let new = std::fs::read_to_string(out.join("POCKET_MILL.src")).unwrap();
    assert!(new.contains("$VEL.CP=0.02") && !new.contains("$VEL.CP=0.025"), "{new}");
    assert_eq!(
        std::fs::read_to_string(out.join("POCKET_MILL.dat")).unwrap(),
        std::fs::read_to_string(dir.join("POCKET_MILL.dat")).unwrap()
    );
    assert_eq!(std::fs::read_to_string(&src).unwrap(), original);
    // In place: the backup holds the original.
    let o = robomach(&["rewrite", src.to_str().unwrap(), "--feed-mm-min", "900", "--in-place"]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(std::fs::read_to_string(dir.join("POCKET_MILL.src.bak")).unwrap(), original);
    assert!(std::fs::read_to_string(&src).unwrap().contains("$VEL.CP=0.015"));
    // Bad input: a clear error.
    let o = robomach(&["rewrite", src.to_str().unwrap(), "--motions", "9-2", "--feed-scale", "2", "-o", out.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).1.contains("--motions"), "{:?}", text(&o));
}

#[test]
fn optimize_writes_an_inform_program_in_its_dialect() {
    let dir = scratch("optimize-inform");
    let program = root().join("samples/inform/POCKET.JBI");
    let job = dir.join("pocket.toml");
    std::fs::write(
        &job,
        format!(
            "tolerance_mm = 0.1\n[path]\nsample_spacing_mm = 4\n[[operation]]\nprogram = \"{}\"\naxial_depth_mm = 8\nradial_depth_mm = 2\nspindle_rpm = 11000\n\
             [optimize]\ncoarse_steps = [2, 2, 2, 1]\ntool_spin_range_deg = [0, 0]\ncompensate = false\n",
            program.display()
        ),
    )
    .unwrap();
    let o = robomach(&["optimize", job.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let written = dir.join("pocket-scheduled/POCKET.JBI");
    let new = std::fs::read_to_string(&written).unwrap_or_else(|e| panic!("{e}\n{stdout}"));
    let old = std::fs::read_to_string(&program).unwrap();
    assert_ne!(new, old, "the feeds changed");
    assert!(new.starts_with("/JOB\r\n//NAME POCKET\r\n"), "the job's own layout and line ends");
    // The header says what it is, with the deviation the optimization predicts (INFORM `'`
    // comments of at most 32 characters after NOP).
    assert!(new.contains(&format!("NOP\r\n'robomach {} rewrite\r\n", env!("CARGO_PKG_VERSION"))), "{new}");
    let predicted = new
        .lines()
        .skip_while(|l| !l.starts_with("'robomach predicted max"))
        .take(3)
        .map(|l| l.trim_start_matches("'robomach"))
        .collect::<String>();
    let mm: f64 = predicted
        .split_whitespace()
        .find_map(|w| w.parse::<f64>().ok())
        .unwrap_or_else(|| panic!("a predicted max deviation in mm: {predicted:?}\n{new}"));
    // the before/after table's robomach column, same definition
    let csv = std::fs::read_to_string(dir.join("pocket-before-after.csv")).unwrap();
    let row = csv.lines().find(|l| l.starts_with("max |d| (period mean),")).unwrap_or_else(|| panic!("{csv}"));
    let table: f64 = row.split(',').nth(5).unwrap().parse().unwrap();
    assert!(mm > 0.0 && (mm - table).abs() <= 0.0005 + 1e-9, "header {mm} mm vs table {table} mm\n{new}");
    assert!(predicted.contains("period-mean"), "{predicted}");
    assert!(new.lines().filter(|l| l.starts_with("'robomach")).all(|l| l.len() <= 33), "{new}");
    let p = robomach_postproc::nc::registry::read_program(&written, &Default::default()).unwrap();
    assert!(p.motions.len() >= 20);
    assert!(!dir.join("pocket-scheduled.nc").exists(), "{stdout}");
}

#[test]
fn dynamic_simulation_writes_comparable_outputs_beside_the_quasi_static_ones() {
    let job = root().join("samples/jobs/bracket.toml");
    let num = |rows: &[Vec<String>], r: usize, c: usize| rows[r][c].parse::<f64>().unwrap_or(f64::NAN);
    for mode in ["harmonic", "time"] {
        let out = scratch(&format!("dynamic-{mode}"));
        let o = robomach(&["simulate", job.to_str().unwrap(), "--out", out.to_str().unwrap(), "--dynamic", mode]);
        let (stdout, stderr) = text(&o);
        assert!(o.status.success(), "{stdout}\n{stderr}");
        assert!(stdout.contains(&format!("dynamic ({mode}) vs quasi-static")), "{stdout}");
        // The report shows the dynamic run: its peak beside the quasi-static bound, and the
        // natural frequencies (it used to equal the plain report, "Natural frequencies: Not computed").
        let report = std::fs::read_to_string(out.join("bracket-deviation-report.html")).unwrap();
        assert!(report.contains("id=\"table-dynamic\"") && report.contains(&format!("dynamic ({mode})")), "dynamic table");
        assert!(report.contains("id=\"table-modes\"") && !report.contains("Not computed in this run"), "modes table");
        assert!(
            stdout.contains("max period peak |d| (quasi-static: bound)") && stdout.contains("natural frequencies [Hz]"),
            "{stdout}"
        );

        let quasi = csv(&out.join("bracket-deviation-points.csv"));
        let dynamic = csv(&out.join("bracket-deviation-dynamic-points.csv"));
        assert_eq!(quasi[0], dynamic[0], "same columns");
        assert_eq!(quasi.len(), dynamic.len(), "same points");
        assert!(
            out.join("bracket-deviation-dynamic.xlsx").exists() && out.join("bracket-deviation-dynamic-summary.csv").exists()
        );
        let (cut, dy, dyp) =
            (column(&quasi, "cutting"), column(&quasi, "dy base mean [mm]"), column(&quasi, "dy base peak [mm]"));
        let (mut sum_q, mut sum_d) = (0.0, 0.0);
        for r in 1..quasi.len() {
            if quasi[r][cut] != "TRUE" {
                continue;
            }
            let (q, d) = (num(&quasi, r, dy), num(&dynamic, r, dy));
            sum_q += q;
            sum_d += d;
            if mode == "harmonic" {
                // Steady state: the mean is the static response (linear vs exact FK: 2nd order).
                assert!((q - d).abs() <= 2e-3 * q.abs() + 2e-6, "row {r}: {q} vs {d} mm");
                // The arm follows the mean force: the real peak is far below the quasi-static bound.
                assert!(num(&dynamic, r, dyp).abs() <= num(&quasi, r, dyp).abs() + 1e-6, "row {r}");
            }
        }
        // Time simulation: transients at entries and reversals average out along the path.
        assert!((sum_d / sum_q - 1.0).abs() < 0.03, "{mode}: mean dy {sum_d} vs {sum_q}");
    }
    let o = robomach(&["simulate", job.to_str().unwrap(), "--dynamic", "implicit"]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success() && stderr.contains("expected \"time\" or \"harmonic\""), "{stderr}");
}

/// The bracket job (at 3000 mm/min, 4 mm sampling, to keep the time runs short) with `dynamics`
/// as its `[dynamics]` table, written into `dir`.
fn bracket_job_with(dir: &Path, name: &str, dynamics: &str) -> PathBuf {
    let program = root().join("samples/gcode/bracket-finish.nc");
    let job = format!(
        "title = \"bracket {name}\"\nmaterial = \"al7075-t6\"\n[tool]\npreset = \"r390-016\"\nlength_mm = 300\n[placement]\nz_mm = 20\n[path]\nsample_spacing_mm = 4.0\n[[operation]]\nprogram = {:?}\naxial_depth_mm = 10\nradial_depth_mm = 0.5\nspindle_rpm = 11000\nfeed_mm_min = 3000\n[dynamics]\n{dynamics}\n",
        program.to_str().unwrap()
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, job).unwrap();
    p
}

#[test]
fn dynamics_table_selects_flexible_links_for_simulate_and_modes() {
    let dir = scratch("dynamics-table");
    let rigid = bracket_job_with(&dir, "rigid", "links = \"rigid\"");
    let flexible = bracket_job_with(&dir, "flexible", "links = \"flexible\"\nlink_modes = 4");
    let mut sums = Vec::new();
    for job in [&rigid, &flexible] {
        let out = dir.join(job.file_stem().unwrap());
        let o = robomach(&["simulate", job.to_str().unwrap(), "--out", out.to_str().unwrap(), "--dynamic", "time"]);
        let (stdout, stderr) = text(&o);
        assert!(o.status.success(), "{stdout}\n{stderr}");
        let stem = job.file_stem().unwrap().to_str().unwrap();
        let quasi = csv(&out.join(format!("{stem}-deviation-points.csv")));
        let dynamic = csv(&out.join(format!("{stem}-deviation-dynamic-points.csv")));
        assert_eq!(quasi.len(), dynamic.len());
        let (cut, dy) = (column(&quasi, "cutting"), column(&quasi, "dy base mean [mm]"));
        let (mut sq, mut sd) = (0.0, 0.0);
        for r in 1..quasi.len() {
            if quasi[r][cut] == "TRUE" {
                sq += quasi[r][dy].parse::<f64>().unwrap();
                sd += dynamic[r][dy].parse::<f64>().unwrap();
            }
        }
        sums.push((sq, sd));
    }
    let ((q_r, d_r), (q_f, d_f)) = (sums[0], sums[1]);
    assert_eq!(q_r, q_f, "the quasi-static model does not depend on [dynamics]");
    // Rigid links: the dynamic means follow the quasi-static ones (transients average out).
    assert!((d_r / q_r - 1.0).abs() < 0.03, "rigid: {d_r} vs {q_r}");
    // Flexible links are softer (the link compliance adds to the joints': 3 % at the `docs/data.md`
    // pose), so the mean deviation is slightly larger, not identical.
    let ratio = d_f / d_r;
    eprintln!("sum of mean dy [mm]: quasi-static {q_r}, rigid dynamic {d_r}, flexible dynamic {d_f} (ratio {ratio})");
    assert!(ratio > 1.002 && ratio < 1.10, "flexible / rigid mean dy {ratio} ({d_f} vs {d_r})");
    // `modes` with the job's [dynamics]: 6 arm modes (joint springs) below, link modes above.
    let out = dir.join("modes");
    let o = robomach(&["modes", "--job", flexible.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let rows = csv(&out.join("modes.csv"));
    assert_eq!(rows.len(), 1 + 6 + 6 * (6 + 4), "66 coordinates");
    let f = column(&rows, "frequency [Hz]");
    let freqs: Vec<f64> = rows[1..].iter().map(|r| r[f].parse().unwrap()).collect();
    let o = robomach(&[
        "modes",
        "--job",
        flexible.to_str().unwrap(),
        "--links",
        "rigid",
        "--out",
        out.join("rigid").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let rows = csv(&out.join("rigid/modes.csv"));
    assert_eq!(rows.len(), 7, "--links overrides the job");
    let rigid_f: Vec<f64> = rows[1..].iter().map(|r| r[f].parse().unwrap()).collect();
    for k in 0..6 {
        assert!(
            freqs[k] <= rigid_f[k] * (1.0 + 1e-9) && freqs[k] > 0.9 * rigid_f[k],
            "arm mode {k}: {} vs {}",
            freqs[k],
            rigid_f[k]
        );
    }
    eprintln!("flexible modes [Hz] {:?}, rigid {rigid_f:?}", &freqs[..8]);
    assert!(freqs[6] > 2.0 * rigid_f[5], "link modes above the arm modes: {} vs {}", freqs[6], rigid_f[5]);
    // A bad value is located in the job file.
    let bad = bracket_job_with(&dir, "bad", "links = \"soft\"");
    let o = robomach(&["simulate", bad.to_str().unwrap(), "--dynamic", "time"]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success() && stderr.contains("bad.toml:17:9") && stderr.contains("dynamics.links"), "{stderr}");
}

#[test]
fn modes_writes_the_frequency_table_and_files() {
    let out = scratch("modes");
    let o = robomach(&["modes", "--q-deg", "0,30,0,0,-60,0", "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("f [Hz]") && stdout.contains("ESTIMATES"), "{stdout}");
    let rows = csv(&out.join("modes.csv"));
    assert_eq!(rows.len(), 7, "six joint-spring modes");
    let f = column(&rows, "frequency [Hz]");
    let freqs: Vec<f64> = rows[1..].iter().map(|r| r[f].parse().unwrap()).collect();
    // a large robot's first modes lie at roughly 4-40 Hz (`docs/model.md` section 4), ascending
    assert!(freqs.windows(2).all(|w| w[0] <= w[1]) && freqs[0] > 4.0 && freqs[5] < 40.0, "{freqs:?}");
    let share = column(&rows, "static tool compliance share [%]");
    let total: f64 = rows[1..].iter().map(|r| r[share].parse::<f64>().unwrap()).sum();
    assert!((total - 100.0).abs() < 1e-6, "shares add up to 100 %: {total}");
    let shapes = csv(&out.join("mode-shapes.csv"));
    assert_eq!(shapes.len(), 7);
    assert_eq!(shapes[1][0], "S spring");
    let wb: Xlsx<_> = open_workbook(out.join("modes.xlsx")).unwrap();
    assert_eq!(wb.sheet_names(), vec!["Modes".to_string(), "Mode shapes".to_string(), "Model".to_string()]);
    // flexible links and computed-torque control run too; bad input is a clear error
    let o =
        robomach(&["modes", "--links", "flexible", "--drives", "computed-torque", "--out", out.join("flex").to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let o = robomach(&["modes", "--drives", "brake", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).1.contains("--drives"), "{:?}", text(&o));
}

#[test]
fn frf_writes_magnitude_and_phase_per_component() {
    let out = scratch("frf");
    let o = robomach(&["frf", "--f-min-hz", "0", "--f-max-hz", "100", "--points", "201", "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let rows = csv(&out.join("frf.csv"));
    assert_eq!(rows.len(), 202);
    assert_eq!(rows[0].len(), 19);
    // static end: `docs/data.md` oracle 1/C_yy = 156.4 N/mm -> |H_yy(0)| = 6.394 um/N, phase 0
    let yy = column(&rows, "|Hyy| [um/N]");
    let h0: f64 = rows[1][yy].parse().unwrap();
    assert!((h0 - 1e3 / 156.4).abs() < 4e-4 * h0, "{h0}");
    let ph = column(&rows, "phase Hyy [deg]");
    assert!(rows[1][ph].parse::<f64>().unwrap().abs() < 1e-9);
    // the receptance peaks near the first mode (4.4 Hz) far above the static value
    let peak = rows[1..].iter().map(|r| r[yy].parse::<f64>().unwrap()).fold(0.0, f64::max);
    assert!(peak > 5.0 * h0, "{peak} vs {h0}");
    let mut wb: Xlsx<_> = open_workbook(out.join("frf.xlsx")).unwrap();
    let sheet = wb.worksheet_range("FRF").unwrap();
    assert!(sheet.height() > 201);
    assert!(matches!(sheet.get_value((sheet.height() as u32 - 1, 0)), Some(Data::Float(v)) if (*v - 100.0).abs() < 1e-9));
}

/// `robomach cam` as a CAM post-processor calls it: the programs it wrote, a settings file
/// beside them. Results appear in `<stem>-robomach/`, the originals stay byte for byte unless
/// `--in-place` (then the optimized program replaces each, with a `.bak` of the original), and
/// a failure is one line on stderr with a non-zero exit.
#[test]
fn cam_adapter_writes_results_beside_the_programs_and_keeps_the_originals() {
    let dir = scratch("cam");
    for (from, to) in [("inform/FINISH.JBI", "FINISH.JBI"), ("gcode/bracket-finish.nc", "bracket-finish.nc")] {
        std::fs::copy(root().join("samples").join(from), dir.join(to)).unwrap();
    }
    std::fs::write(
        dir.join("robomach.toml"),
        "title = \"cell 3\"\ntolerance_mm = 0.15\n[tool]\npreset = \"r390-016\"\nlength_mm = 300\n[table]\nposition_mm = [1900, 0, 650]\n\
         [path]\nsample_spacing_mm = 4\n[optimize]\ncoarse_steps = [2, 2, 2, 1]\ncompensate = false\n\
         [[operation]]\naxial_depth_mm = 5\nradial_depth_mm = 0.5\nmode = \"climb\"\nspindle_rpm = 11000\n",
    )
    .unwrap();
    let originals: Vec<Vec<u8>> =
        ["FINISH.JBI", "bracket-finish.nc"].iter().map(|f| std::fs::read(dir.join(f)).unwrap()).collect();
    let files = [dir.join("FINISH.JBI"), dir.join("bracket-finish.nc")];
    let o = robomach(&["cam", files[0].to_str().unwrap(), files[1].to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("settings from") && stdout.contains("robomach.toml"), "{stdout}");
    assert!(stdout.contains("points above the 0.150 mm tolerance"), "{stdout}");
    for (f, stem) in [("FINISH.JBI", "FINISH"), ("bracket-finish.nc", "bracket-finish")] {
        let results = dir.join(format!("{stem}-robomach"));
        for name in [format!("{stem}-deviation.xlsx"), format!("{stem}-report.html"), format!("{stem}-setup.toml")] {
            assert!(results.join(&name).is_file(), "{name} in {}", results.display());
        }
        let scheduled = results.join(format!("{stem}-scheduled")).join(f);
        assert!(scheduled.is_file(), "the optimized program in its own dialect: {}", scheduled.display());
    }
    let now: Vec<Vec<u8>> = ["FINISH.JBI", "bracket-finish.nc"].iter().map(|f| std::fs::read(dir.join(f)).unwrap()).collect();
    assert_eq!(now, originals, "the originals are untouched");
    // In place: the optimized program replaces the original, which is kept as .bak.
    let o = robomach(&["cam", files[0].to_str().unwrap(), "--in-place"]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(std::fs::read(dir.join("FINISH.JBI.bak")).unwrap(), originals[0]);
    assert_eq!(
        std::fs::read(dir.join("FINISH.JBI")).unwrap(),
        std::fs::read(dir.join("FINISH-robomach/FINISH-scheduled/FINISH.JBI")).unwrap()
    );
    // Failures: one readable line, exit 1.
    std::fs::write(dir.join("notes.txt"), "hello").unwrap();
    let o = robomach(&["cam", dir.join("notes.txt").to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success());
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("notes.txt") && stderr.contains("not a program"), "{stderr}");
    std::fs::write(dir.join("robomach.toml"), "tolerance_mm = -1\n[[operation]]\naxial_depth_mm = 5\n").unwrap();
    let o = robomach(&["cam", files[1].to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success());
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("robomach.toml"), "names the settings file: {stderr}");
}

/// The motions of a program read from disk, for comparing two readings of the same program.
fn motions_of(path: &Path) -> Vec<robomach_postproc::nc::Motion> {
    let options = robomach_postproc::nc::NcOptions::default();
    robomach_postproc::nc::registry::read_program(path, &options).unwrap_or_else(|e| panic!("{}: {e}", path.display())).motions
}

/// Same target within the programs' formatting precision (0.001 mm, 0.0001 deg).
fn same_target(a: &robomach_postproc::nc::Target, b: &robomach_postproc::nc::Target) -> bool {
    use robomach_postproc::nc::Target;
    match (a, b) {
        (Target::Pose { pose: p, .. }, Target::Pose { pose: q, .. }) => {
            (p.translation.vector - q.translation.vector).norm() < 1e-6 && p.rotation.angle_to(&q.rotation) < 1e-5
        }
        (Target::Joints(p), Target::Joints(q)) => p.iter().zip(q.iter()).all(|(x, y)| (x - y).abs() < 1e-5),
        (Target::ToolAxis { position: p, axis: u }, Target::ToolAxis { position: q, axis: v }) => {
            (p - q).norm() < 1e-6 && u.angle(v) < 1e-5
        }
        _ => false,
    }
}

#[test]
fn paged_output_of_every_paging_dialect_reads_back_to_the_same_motions() {
    // INFORM, Fanuc LS, KRL, RAPID and G-code page (nc/*/paging.rs); APT CLDATA does not.
    let cases = [
        ("inform/FACE.JBI", "60"),
        ("fanuc/POCKET_FINISH.LS", "40"),
        ("krl/POCKET_MILL.src", "60"),
        ("rapid/SurfaceFinish.mod", "300"),
        ("gcode/impeller-5axis.nc", "60"),
    ];
    for (sample, lines) in cases {
        let dir = scratch(&format!("pages-{}", sample.replace('/', "-")));
        let path = root().join("samples").join(sample);
        let out = dir.join("pages");
        let o = robomach(&["rewrite", path.to_str().unwrap(), "--max-lines-per-page", lines, "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{sample}: {:?}", text(&o));
        let pages = std::fs::read_dir(&out).unwrap().count();
        // every page, header comment included, within the limit (Fanuc LS: statements of /MN,
        // the lines its LINE_COUNT counts; the others: lines of the file)
        let limit: usize = lines.parse().unwrap();
        for e in std::fs::read_dir(&out).unwrap() {
            let p = e.unwrap().path();
            let t = std::fs::read_to_string(&p).unwrap();
            let changed = std::fs::read_to_string(path.with_file_name(p.file_name().unwrap())).ok() != Some(t.clone());
            let count = if sample.ends_with(".LS") {
                t.lines()
                    .skip_while(|l| l.trim() != "/MN")
                    .skip(1)
                    .take_while(|l| !l.starts_with('/'))
                    .filter(|l| l.trim_start().split_once(':').is_some_and(|(n, _)| n.parse::<usize>().is_ok()))
                    .count()
            } else {
                t.lines().count()
            };
            assert!(!changed || count <= limit, "{sample}: {}: {count} lines", p.display());
        }
        let before = motions_of(&path);
        let main = out.join(path.file_name().unwrap());
        let after = motions_of(&main);
        assert!(pages > 2, "{sample}: paged into {pages} files");
        assert!(!before.is_empty(), "{sample}");
        assert_eq!(before.len(), after.len(), "{sample}: the pages read back with the main program");
        for (k, (a, b)) in before.iter().zip(&after).enumerate() {
            assert!(same_target(&a.target, &b.target), "{sample}: motion {k}: {:?} vs {:?}", a.target, b.target);
            assert_eq!(a.feed, b.feed, "{sample}: motion {k}");
        }
    }
}

#[test]
fn a_missing_page_is_reported_with_its_call() {
    for (sample, lines, page, callee) in
        [("krl/POCKET_MILL.src", "60", "POCKET_MILL_2.src", "POCKET_MILL_2"), ("rapid/SurfaceFinish.mod", "300", "", "")]
    {
        let dir = scratch(&format!("missing-page-{}", sample.replace('/', "-")));
        let path = root().join("samples").join(sample);
        let out = dir.join("pages");
        let o = robomach(&["rewrite", path.to_str().unwrap(), "--max-lines-per-page", lines, "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{sample}: {:?}", text(&o));
        // RAPID: the second page module (its file name and PROC are the writer's).
        let (page, callee) = if page.is_empty() {
            let mut mods: Vec<String> = std::fs::read_dir(&out)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n != path.file_name().unwrap().to_str().unwrap())
                .collect();
            mods.sort();
            let page = mods[0].clone();
            let text = std::fs::read_to_string(out.join(&page)).unwrap();
            let proc_line = text.lines().find(|l| l.trim_start().starts_with("PROC ")).unwrap();
            let callee = proc_line.trim_start()[5..].split('(').next().unwrap().trim().to_string();
            (page, callee)
        } else {
            (page.to_string(), callee.to_string())
        };
        std::fs::remove_file(out.join(&page)).unwrap();
        let main = out.join(path.file_name().unwrap());
        let options = robomach_postproc::nc::NcOptions::default();
        let p = robomach_postproc::nc::registry::read_program(&main, &options).unwrap();
        let w = p
            .warnings
            .iter()
            .find(|w| w.message.contains(&callee))
            .unwrap_or_else(|| panic!("{sample}: a warning names {callee}: {:?}", p.warnings));
        assert!(w.line > 0 && w.column > 0 && w.file.ends_with(main.file_name().unwrap().to_str().unwrap()), "{w}");
        // and the command that reads it says so
        let o = robomach(&["rewrite", main.to_str().unwrap(), "--feed-scale", "0.9", "-o", dir.join("again").to_str().unwrap()]);
        assert!(text(&o).0.contains(&callee) || text(&o).1.contains(&callee), "{sample}: {:?}", text(&o));
    }
}

#[test]
fn krl_config_dat_is_read_beside_the_program_or_given() {
    let dir = scratch("config-dat");
    let src = root().join("samples/krl/FACE_ILF.src");
    // Beside the program (samples/krl/$config.dat): reads and rewrites.
    let out = dir.join("out");
    let o = robomach(&["rewrite", src.to_str().unwrap(), "--feed-scale", "0.9", "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let before = motions_of(&src);
    assert!(before.len() > 3, "FACE_ILF moves: {}", before.len());
    let after = motions_of(&out.join("FACE_ILF.src"));
    assert_eq!(before.len(), after.len());
    let job = root().join("samples/jobs/bracket.toml");
    let o = robomach(&[
        "export-excel",
        src.to_str().unwrap(),
        "--job",
        job.to_str().unwrap(),
        "-o",
        dir.join("face.xlsx").to_str().unwrap(),
    ]);
    // XHOME (from $config.dat) is resolved: the KUKA home A2 = -90 deg is then checked against
    // the job's GP225 (A2 -60 .. 76 deg) as written, at its PTP
    let (_, err) = text(&o);
    assert!(
        !o.status.success() && err.contains("FACE_ILF.src:24:") && err.contains("joint target") && !err.contains("$config.dat"),
        "{err}"
    );
    // Without it (a copy of the program alone): an error that names $config.dat ...
    let alone = dir.join("alone");
    std::fs::create_dir_all(&alone).unwrap();
    for f in ["FACE_ILF.src", "FACE_ILF.dat"] {
        std::fs::copy(root().join("samples/krl").join(f), alone.join(f)).unwrap();
    }
    let o = robomach(&[
        "rewrite",
        alone.join("FACE_ILF.src").to_str().unwrap(),
        "--feed-scale",
        "0.9",
        "-o",
        dir.join("x").to_str().unwrap(),
    ]);
    assert!(!o.status.success() && text(&o).1.contains("$config.dat"), "{:?}", text(&o));
    // ... and --config-dat supplies it, under any name.
    let config = dir.join("controller-config.dat");
    std::fs::copy(root().join("samples/krl/$config.dat"), &config).unwrap();
    let o = robomach(&[
        "rewrite",
        alone.join("FACE_ILF.src").to_str().unwrap(),
        "--config-dat",
        config.to_str().unwrap(),
        "--feed-scale",
        "0.9",
        "-o",
        dir.join("y").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(
        std::fs::read_to_string(dir.join("y/FACE_ILF.src")).unwrap(),
        std::fs::read_to_string(out.join("FACE_ILF.src")).unwrap()
    );
}

#[test]
fn output_paths_mean_the_same_for_one_file_and_for_many() {
    let dir = scratch("output-paths");
    let krl = root().join("samples/krl/POCKET_MILL.src");
    let gcode = root().join("samples/gcode/bracket-finish.nc");
    // A path ending in / or without an extension is a directory, created with its parents.
    for (program, out) in [(&krl, dir.join("a/krl/")), (&gcode, dir.join("a/gcode/")), (&gcode, dir.join("b/gcode"))] {
        let o = robomach(&["rewrite", program.to_str().unwrap(), "--feed-scale", "0.9", "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{:?}", text(&o));
        assert!(out.join(program.file_name().unwrap()).is_file(), "{}", out.display());
    }
    // A file path: a one-file program is written there (its folder created) ...
    let file = dir.join("c/new.nc");
    let o = robomach(&["rewrite", gcode.to_str().unwrap(), "--feed-scale", "0.9", "-o", file.to_str().unwrap()]);
    assert!(o.status.success() && file.is_file(), "{:?}", text(&o));
    // ... a program of several files is refused, nothing written.
    let file = dir.join("d/new.src");
    let o = robomach(&["rewrite", krl.to_str().unwrap(), "--feed-scale", "0.9", "-o", file.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).1.contains("expected a directory"), "{:?}", text(&o));
    assert!(!dir.join("d").exists());
    // No temp directory or file is left beside the outputs.
    let left: Vec<String> =
        std::fs::read_dir(dir.join("a")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(left.iter().all(|n| !n.starts_with('.')), "{left:?}");
}

#[test]
fn rewritten_programs_say_what_they_are_and_take_a_new_name_in_every_dialect() {
    // (sample, --program-name, new main file, the name as written, the header's comment syntax)
    let cases = [
        ("gcode/bracket-finish.nc", "2002", "bracket-finish.nc", "O2002", "(robomach "),
        ("apt/bracket-5axis.cl", "BRACKET REWORK", "bracket-5axis.cl", "PARTNO / BRACKET REWORK", "$$ robomach "),
        ("inform/FACE.JBI", "FACE2", "FACE2.JBI", "//NAME FACE2", "'robomach "),
        ("krl/POCKET_MILL.src", "POCKET_2", "POCKET_2.src", "DEF POCKET_2(", "; robomach "),
        ("rapid/PocketMill.mod", "Pocket2", "Pocket2.mod", "MODULE Pocket2", "! robomach "),
        ("fanuc/POCKET_FINISH.LS", "POCKET_2", "POCKET_2.LS", "/PROG  POCKET_2", ":  !robomach "),
    ];
    let job = root().join("samples/jobs/bracket.toml");
    for (sample, name, file, written, comment) in cases {
        let dir = scratch(&format!("label-{}", sample.replace('/', "-")));
        let path = root().join("samples").join(sample);
        let out = dir.join("out");
        let o = robomach(&[
            "rewrite",
            path.to_str().unwrap(),
            "--job",
            job.to_str().unwrap(),
            "--feed-scale",
            "0.9",
            "--program-name",
            name,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{sample}: {:?}", text(&o));
        let main = out.join(file);
        let t = std::fs::read_to_string(&main).unwrap_or_else(|e| panic!("{sample}: {}: {e}", main.display()));
        assert!(t.contains(written), "{sample}: {t}");
        let version = format!("{comment}{} rewrite", env!("CARGO_PKG_VERSION"));
        assert!(t.contains(&version), "{sample}: the header names robomach and its version: {t}");
        assert!(t.contains("changed: feeds x0.9 on"), "{sample}: what was changed: {t}");
        // (INFORM and Fanuc wrap comments at 32 characters)
        assert!(t.contains("robomach predicted max") && t.contains("not computed"), "{sample}: {t}");
        // It reads back to the same motions as the program rewritten without a label.
        let before = motions_of(&path);
        let after = motions_of(&main);
        assert_eq!(before.len(), after.len(), "{sample}");
        if sample.starts_with("krl") {
            let dat = std::fs::read_to_string(out.join("POCKET_2.dat")).unwrap();
            assert!(dat.contains("DEFDAT  POCKET_2") || dat.contains("DEFDAT POCKET_2"), "{dat}");
        }
        if sample.starts_with("fanuc") {
            // statements numbered 1..n in order, LINE_COUNT = n
            let mn: Vec<&str> = t.lines().skip_while(|l| *l != "/MN").skip(1).take_while(|l| !l.starts_with('/')).collect();
            let numbers: Vec<usize> = mn.iter().filter_map(|l| l.trim_start().split(':').next()?.parse().ok()).collect();
            assert_eq!(numbers, (1..=numbers.len()).collect::<Vec<_>>(), "{t}");
            assert!(
                t.lines().any(|l| l.starts_with("LINE_COUNT") && l.trim_end().ends_with(&format!("= {};", numbers.len()))),
                "{t}"
            );
        }
        // Rewriting the rewritten program replaces the header, it does not stack a second one.
        let again = dir.join("again");
        let o = robomach(&[
            "rewrite",
            main.to_str().unwrap(),
            "--job",
            job.to_str().unwrap(),
            "--feed-scale",
            "0.9",
            "-o",
            again.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{sample}: {:?}", text(&o));
        let t2 = std::fs::read_to_string(again.join(file)).unwrap();
        assert_eq!(t2.matches(&version).count(), 1, "{sample}: {t2}");
        // A name the dialect does not take is refused before anything is written.
        let o = robomach(&[
            "rewrite",
            path.to_str().unwrap(),
            "--feed-scale",
            "0.9",
            "--program-name",
            "bad\tname",
            "-o",
            dir.join("bad").to_str().unwrap(),
        ]);
        assert!(!o.status.success() && text(&o).1.contains("--program-name"), "{sample}: {:?}", text(&o));
        assert!(!dir.join("bad").exists(), "{sample}");
    }
    // An edit that changes nothing writes no header (the program stays byte for byte).
    let dir = scratch("label-none");
    let path = root().join("samples/gcode/bracket-finish.nc");
    let o = robomach(&[
        "rewrite",
        path.to_str().unwrap(),
        "--max-lines-per-page",
        "100000",
        "-o",
        dir.join("same.nc").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(std::fs::read(dir.join("same.nc")).unwrap(), std::fs::read(&path).unwrap());
}

/// The bracket sample job with `edit` applied to its text, written into `dir` with the program
/// path made absolute.
fn bracket_variant(dir: &Path, name: &str, edit: &dyn Fn(String) -> String) -> PathBuf {
    let program = root().join("samples/gcode/bracket-finish.nc");
    let text = std::fs::read_to_string(root().join("samples/jobs/bracket.toml"))
        .unwrap()
        .replace("\"../gcode/bracket-finish.nc\"", &format!("{:?}", program.to_str().unwrap()));
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, edit(text)).unwrap();
    p
}

/// Files in `dir` whose name ends with `suffix`.
fn file_ending(dir: &Path, suffix: &str) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.to_string_lossy().ends_with(suffix))
        .unwrap_or_else(|| panic!("a file *{suffix} in {}", dir.display()))
}

/// Issue 13 regression: a table out of reach used to exit 0 with every deviation 0.0000 and
/// "above tolerance: 0". Now the run fails with a clear message naming the points and the way
/// out, and with --allow-unreachable exits 0 showing N/A (text, summary CSV, workbook, report).
#[test]
fn unreachable_table_fails_unless_allowed_and_shows_not_available() {
    let dir = scratch("far-table");
    let job = bracket_variant(&dir, "far", &|t| t.replace("position_mm = [1900, 0, 650]", "position_mm = [5000, 0, 650]"));
    let out = dir.join("out");
    let o = robomach(&["simulate", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(!o.status.success(), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("cannot follow") && stderr.contains("unreachable") && stderr.contains("--allow-unreachable"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"));
    assert!(stdout.contains("verdict: INFEASIBLE"), "{stdout}");
    assert!(!stdout.contains("0.0000"), "no reassuring zeros: {stdout}");

    let o = robomach(&["simulate", job.to_str().unwrap(), "--out", out.to_str().unwrap(), "--allow-unreachable"]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("N/A") && stdout.contains("no statistic: none of the"), "{stdout}");
    assert!(stdout.contains("next: robomach optimize"), "{stdout}");
    // Summary CSV: counts say what happened, the statistics are not available (empty), never 0.
    let summary = csv(&out.join("far-deviation-summary.csv"));
    let value = |q: &str| summary.iter().find(|r| r[0] == q).unwrap_or_else(|| panic!("{q}"))[1].clone();
    assert_eq!(value("evaluated"), "0");
    assert_eq!(value("left_out"), value("cutting_points"));
    assert!(value("unreachable").parse::<usize>().unwrap() > 0);
    assert_eq!(value("base_max_norm"), "", "not available, not 0");
    // Points CSV: no deviation at the unreachable points.
    let rows = csv(&out.join("far-deviation-points.csv"));
    let dy = column(&rows, "dy base mean [mm]");
    assert!(rows[1..].iter().all(|r| r[dy].is_empty()));
    // Workbook summary sheet: N/A cells.
    let mut wb: Xlsx<_> = open_workbook(out.join("far-deviation.xlsx")).unwrap();
    let s = wb.worksheet_range("Summary").unwrap();
    assert!(s.cells().any(|(_, _, c)| matches!(c, Data::String(t) if t == "N/A")));
    // Report: the verdict comes first and says infeasible; the table shows N/A.
    let html = std::fs::read_to_string(file_ending(&out, ".html")).unwrap();
    let verdict = html.find("id=\"verdict\"").expect("a verdict banner");
    assert!(verdict < html.find("id=\"tables\"").unwrap(), "the verdict is on the first screen");
    assert!(html.contains("INFEASIBLE") && html.contains("<td>N/A</td>"));

    // optimize cannot place the part within reach either: a clear error, not a fake plan.
    let o = robomach(&["optimize", job.to_str().unwrap(), "--out", dir.join("opt").to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(!o.status.success(), "{stdout}\n{stderr}");
    assert!(stderr.contains("no feasible placement") || stderr.contains("out of the robot's reach"), "{stderr}");
}

/// The singular pose of the issue (wrist: q5 = 0) prints the singular values, no stiffness
/// numbers (no 1e37), and fails; a negative joint value parses as an option value.
#[test]
fn stiffness_at_a_singular_pose_warns_and_fails() {
    let o = robomach(&["stiffness", "--q-deg", "0,30,0,0,0,0"]);
    let (stdout, stderr) = text(&o);
    assert!(!o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("singular pose") && stdout.contains("singular values"), "{stdout}");
    assert!(stderr.contains("--q-deg") && stderr.contains("singular"), "{stderr}");
    assert!(!stdout.contains("Eq. 15") && !stdout.contains("Cartesian stiffness (6x6"), "{stdout}");
    assert!(!stdout.contains("e37") && !stdout.contains("e38"), "{stdout}");
    // Negative values as option values, both forms.
    for args in
        [["stiffness", "--q-deg", "-10,20,0,0,-60,0"], ["stiffness", "--q-deg=-10,20,0,0,-60,0", "--force-n=-100,-100,100"]]
    {
        let o = robomach(&args);
        let (stdout, stderr) = text(&o);
        assert!(o.status.success(), "{args:?}: {stdout}\n{stderr}");
        assert!(stdout.contains("q = [-10,20,0,0,-60,0]") && stdout.contains("condition number"), "{stdout}");
    }
    // Errors name the option and its units.
    let o = robomach(&["stiffness", "--q-deg", "-10,20,0"]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success() && stderr.contains("--q-deg") && stderr.contains("deg"), "{stderr}");
    let map = scratch("map-units");
    let o = robomach(&["stiffness-map", "--spacing-mm", "-5", "--out", map.to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success() && stderr.contains("--spacing-mm") && stderr.contains("mm"), "{stderr}");
    assert!(!stderr.contains(" m,") && !stderr.contains("unexpected argument"), "{stderr}");
    let o = robomach(&["stiffness-map", "--box-mm", "-100,-200,0,100,0,100", "--out", map.to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success() && stderr.contains("--box-mm") && stderr.contains("xmin <= xmax in mm"), "{stderr}");
}

/// Stiffness maps: the exploding Eq. 15 cells (tens of thousands of N/mm on the default
/// 100 mm map) are all marked as inflated (above the largest principal stiffness), and the
/// principal (minimum eigen-) stiffness stands beside them in a physical range.
#[test]
fn stiffness_map_marks_inflated_eq15_cells_and_shows_the_principal_stiffness() {
    let out = scratch("map-principal");
    let o = robomach(&["stiffness-map", "--spacing-mm", "100", "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("principal (minimum eigen-) stiffness"), "{stdout}");
    let rows = csv(&out.join("stiffness-map.csv"));
    let (status, kmin, flag) =
        (column(&rows, "status"), column(&rows, "K_min principal [N/mm]"), column(&rows, "Eq. 15 inflated"));
    let k = [column(&rows, "K_x [N/mm]"), column(&rows, "K_y [N/mm]"), column(&rows, "K_z [N/mm]")];
    let ok: Vec<&Vec<String>> = rows[1..].iter().filter(|r| r[status] == "ok").collect();
    assert!(!ok.is_empty());
    for r in &ok {
        let kmin: f64 = r[kmin].parse().unwrap();
        assert!(kmin > 10.0 && kmin < 5000.0, "{kmin}");
    }
    let huge: Vec<&&Vec<String>> = ok.iter().filter(|r| k.iter().any(|&c| r[c].parse::<f64>().unwrap() > 20_000.0)).collect();
    assert!(!huge.is_empty(), "the default map has exploding Eq. 15 cells");
    for r in &huge {
        for (axis, &c) in ["x", "y", "z"].iter().zip(&k) {
            if r[c].parse::<f64>().unwrap() > 20_000.0 {
                assert!(r[flag].split(';').any(|a| a == *axis), "{r:?}");
            }
        }
    }
    assert!(stdout.contains("Eq. 15 value exceeds the largest principal stiffness"), "{stdout}");
    let mut wb: Xlsx<_> = open_workbook(out.join("stiffness-map.xlsx")).unwrap();
    let sheet = wb.sheet_names()[0].clone();
    let r = wb.worksheet_range(&sheet).unwrap();
    assert!(r.cells().any(|(_, _, c)| matches!(c, Data::String(t) if t.ends_with("(d~0)"))));
    assert!(r.cells().any(|(_, _, c)| matches!(c, Data::String(t) if t == "K_min principal")));
}

/// Placements stay on the table plate: with `[table] diameter_mm` and no x/y range the search
/// box is derived from the plate, and every toolpath point of the recommended setup lies on the
/// plate (checked here from the part-frame points and the written setup, independently of the
/// optimizer). The before/after table has the unreachable row.
#[test]
fn optimize_keeps_the_footprint_on_the_table_plate() {
    let dir = scratch("plate");
    let job = bracket_variant(&dir, "plate", &|t| {
        t.replace("rotation_deg = 0\n\n[placement]", "rotation_deg = 0\ndiameter_mm = 260\n\n[placement]")
            .replace("x_range_mm = [-300, 300]\n", "")
            .replace("y_range_mm = [-300, 300]\n", "")
    });
    assert!(std::fs::read_to_string(&job).unwrap().contains("diameter_mm = 260"));
    let out = dir.join("out");
    let o = robomach(&["optimize", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("derived from the 260 mm table plate"), "{stdout}");
    assert!(stdout.contains("unreachable or out-of-limit points") && stdout.contains("verdict:"), "{stdout}");
    let setup = std::fs::read_to_string(out.join("plate-setup.toml")).unwrap();
    let key = |k: &str| -> f64 {
        let line = setup.lines().find(|l| l.trim_start().starts_with(k)).unwrap_or_else(|| panic!("{k} in {setup}"));
        line.split('=').nth(1).unwrap().trim().parse().unwrap()
    };
    let (x, y, rot) = (key("x_mm"), key("y_mm"), key("rotation_deg").to_radians());
    // The part-frame toolpath, from a simulation of the job.
    let sim = dir.join("sim");
    let o = robomach(&["simulate", job.to_str().unwrap(), "--out", sim.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let rows = csv(&sim.join("plate-deviation-points.csv"));
    let (px, py) = (column(&rows, "x part [mm]"), column(&rows, "y part [mm]"));
    let worst = rows[1..]
        .iter()
        .map(|r| {
            let (a, b): (f64, f64) = (r[px].parse().unwrap(), r[py].parse().unwrap());
            (x + a * rot.cos() - b * rot.sin()).hypot(y + a * rot.sin() + b * rot.cos())
        })
        .fold(0.0, f64::max);
    assert!(worst <= 130.0 + 0.05, "footprint reaches {worst} mm from the table axis (plate radius 130 mm)");
}

/// The verdict of a run that is not in tolerance: its stretches name program lines whose points
/// (in the points CSV, an independent output) do exceed the tolerance, with the stated maximum;
/// it gives a cause, an action and the next command; the report shows the same verdict first.
#[test]
fn simulate_ends_with_a_verdict_naming_the_out_of_tolerance_lines() {
    let dir = scratch("verdict");
    let job = bracket_variant(&dir, "tight", &|t| t.replace("\ntolerance_mm = 0.15", "\ntolerance_mm = 0.02"));
    let out = dir.join("out");
    let o = robomach(&["simulate", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "feasible, only out of tolerance: exit 0\n{stdout}\n{stderr}");
    let verdict = &stdout[stdout.find("verdict: NOT IN TOLERANCE").unwrap_or_else(|| panic!("{stdout}"))..];
    assert!(
        verdict.contains("cause: ") && verdict.contains("action: ") && verdict.contains("next: robomach optimize"),
        "{verdict}"
    );
    // The first stretch: "operation 1 (...), lines A-B, motions C-D: N points, max X mm; cause: ...".
    let first = verdict.lines().find(|l| l.trim_start().starts_with("operation 1")).unwrap();
    let after = |key: &str| first.split(key).nth(1).unwrap().split([',', ':']).next().unwrap().trim().to_string();
    let lines: Vec<usize> = after("line").trim_start_matches('s').trim().split('-').map(|v| v.trim().parse().unwrap()).collect();
    let max: f64 = first.split("max ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let (lo, hi) = (lines[0], *lines.last().unwrap());
    let rows = csv(&out.join("tight-deviation-points.csv"));
    let (line, d, cutting) = (column(&rows, "line"), column(&rows, "|d| mean [mm]"), column(&rows, "cutting"));
    let worst = rows[1..]
        .iter()
        .filter(|r| r[cutting] == "TRUE" && (lo..=hi).contains(&r[line].parse::<usize>().unwrap()))
        .filter_map(|r| r[d].parse::<f64>().ok())
        .fold(0.0, f64::max);
    assert!(worst > 0.02 && (worst - max).abs() < 1e-3, "lines {lo}-{hi}: worst {worst} mm vs verdict {max} mm");
    let html = std::fs::read_to_string(file_ending(&out, ".html")).unwrap();
    let banner = html.find("id=\"verdict\"").unwrap();
    assert!(banner < html.find("id=\"tables\"").unwrap() && html[banner..].contains("NOT IN TOLERANCE"));
}

/// Issue 13: a remedy's predicted effect is what the planner then sees. On the bracket with a
/// tolerance feed cannot reach, `optimize` lists remedies in the workbook; the re-placement
/// remedy (the robomach placement at the programmed feeds) must predict the count of points
/// above the tolerance that `simulate` reports for the job with the written setup pasted in.
#[test]
fn the_replacement_remedy_predicts_what_simulate_reports() {
    let out = scratch("remedies");
    let quick = |t: String| {
        t.replace("coarse_steps = [3, 3, 6, 2]", "coarse_steps = [2, 2, 3, 1]")
            .replace("compensate = true", "compensate = false")
            .replace("tolerance_mm = 0.15", "tolerance_mm = 0.14")
            .replace("upper_tolerance_mm = 0.15", "upper_tolerance_mm = 0.14")
            .replace("lower_limit_mm = 0.075", "lower_limit_mm = 0.07")
    };
    let job = bracket_variant(&out, "tight", &quick);
    assert!(std::fs::read_to_string(&job).unwrap().contains("upper_tolerance_mm = 0.14"));
    let o = robomach(&["optimize", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let mut wb: Xlsx<_> = open_workbook(out.join("tight-optimize.xlsx")).unwrap();
    let sheet = wb.worksheet_range("Trade-off").unwrap();
    let rows: Vec<Vec<String>> = sheet.rows().map(|r| r.iter().map(|c| c.to_string()).collect()).collect();
    let replaced = rows
        .iter()
        .find(|r| r[0].starts_with("re-place the part"))
        .unwrap_or_else(|| panic!("a re-placement remedy (the plan stays out of tolerance): {rows:?}"));
    let predicted: usize = replaced[2].parse().unwrap();
    let as_programmed: usize = replaced[4]
        .strip_prefix("as programmed: ")
        .and_then(|d| d.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{replaced:?}"));
    // The setup fragment, pasted into the job as its header says.
    let setup = std::fs::read_to_string(out.join("tight-setup.toml")).unwrap();
    let value = |key: &str| -> String {
        setup.lines().find_map(|l| l.strip_prefix(&format!("{key} = "))).unwrap_or_else(|| panic!("{key} in {setup}")).to_string()
    };
    let placed = bracket_variant(&out, "placed", &|t| {
        let t = quick(t);
        let (head, rest) = t.split_once("[placement]").unwrap();
        let rest = &rest[rest.find("\n[").unwrap()..];
        let rest = rest.replacen("[path]\n", &format!("[path]\ntool_spin_deg = {}\n", value("tool_spin_deg")), 1);
        format!(
            "{head}[placement]\nx_mm = {}\ny_mm = {}\nz_mm = {}\nrotation_deg = {}\n{rest}",
            value("x_mm"),
            value("y_mm"),
            value("z_mm"),
            value("rotation_deg")
        )
    });
    let o = robomach(&["simulate", placed.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let line = stdout.lines().find(|l| l.contains("points above the 0.140 mm tolerance")).unwrap_or_else(|| panic!("{stdout}"));
    let seen: usize = line.split(": ").nth(1).and_then(|s| s.split_whitespace().next()).unwrap().parse().unwrap();
    // The fragment rounds the placement to 1 um and 1e-4 deg: at most a borderline point moves.
    assert!(predicted.abs_diff(seen) <= 1, "remedy predicts {predicted}, simulate reports {seen}\n{stdout}");
    assert!(seen > 0, "the remedy is for points feed cannot fix");
    // The check discriminates: the re-placement changes the count (351 vs 422 when written).
    assert!(seen + 10 < as_programmed, "re-placed {seen} vs as programmed {as_programmed}");
}
