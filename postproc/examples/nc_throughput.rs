//! Throughput and peak memory of reading, rewriting (a feed edit) and exporting (Excel
//! interchange) large programs of every dialect, and the G-code read beside the `gcode`
//! crate's parser on the same file. Kept out of the test suite; run in release:
//!
//! ```text
//! cargo run --release -p robomach-postproc --example nc_throughput -- [--mb 100] [--export-mb 10] [--dir DIR]
//! ```
//!
//! Generates one program of about `--mb` MB per dialect in `DIR` (default: the system temp
//! folder; kept between runs), then runs every measurement in a fresh process of this example
//! (`--one DIALECT OP FILE`) so that each peak resident set (`VmHWM` of /proc/self/status) is
//! its own. Prints MB/s (input bytes / wall time, one core: the readers and writers are
//! sequential) and peak RSS / file size. `export-excel` simulates every point (inverse
//! kinematics, stiffness, forces), so it runs on a smaller program of `--export-mb` MB.

use robomach_postproc::inputs::demo::demo_job_toml;
use robomach_postproc::nc::NcOptions;
use robomach_postproc::nc::registry::read_program;
use robomach_postproc::outputs::programs::{Destination, write_rewritten};
use robomach_postproc::pipeline::program_edits::rewrite_program;
use robomach_postproc::pipeline::rewrite::{RewriteEdits, rewrite_edits};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const DIALECTS: [&str; 6] = ["gcode", "inform", "krl", "rapid", "fanuc", "apt"];

/// Peak resident set of this process [kB] (Linux; 0 elsewhere).
fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// A zig-zag over a 100 x 100 mm square at z = -1 mm, point `i` [mm].
fn point(i: usize) -> (f64, f64) {
    let row = i / 200;
    let k = i % 200;
    let x = if row % 2 == 0 { k as f64 * 0.5 } else { 100.0 - k as f64 * 0.5 };
    (x, (row % 200) as f64 * 0.5)
}

/// Write the program of `dialect` of about `bytes` bytes into `dir`; returns the main file.
fn generate(dialect: &str, dir: &Path, bytes: usize) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut t = String::with_capacity(bytes + 4096);
    let main = match dialect {
        "gcode" => {
            t.push_str("%\nO1000\n(robomach throughput sample)\nG21 G90 G94 G17 G54\nG0 X0 Y0 Z50.\nG1 Z-1. F300.\n");
            let mut i = 0;
            while t.len() < bytes {
                let (x, y) = point(i);
                let _ = writeln!(t, "N{} G1 X{x:.3} Y{y:.3} F800.", (i + 1) * 10);
                i += 1;
            }
            t.push_str("G0 Z50.\nM30\n%\n");
            dir.join("throughput.nc")
        }
        "inform" => {
            // INFORM numbers positions C00000..C99999: jobs of 90000 motions called from a main.
            let per_job = 90_000;
            let mut main = String::from(
                "/JOB\r\n//NAME THRU\r\n//POS\r\n///NPOS 0,0,0,0,0,0\r\n//INST\r\n///DATE 2026/01/01 00:00\r\n///ATTR SC,RW\r\n///GROUP1 RB1\r\nNOP\r\n",
            );
            let (mut written, mut job, mut i) = (0usize, 0usize, 0usize);
            while written < bytes {
                job += 1;
                let mut j = String::with_capacity(per_job * 80);
                let _ = write!(
                    j,
                    "/JOB\r\n//NAME THRU{job}\r\n//POS\r\n///NPOS {per_job},0,0,0,0,0\r\n///USER 1\r\n///TOOL 1\r\n///POSTYPE USER\r\n///RECTAN\r\n///RCONF 1,0,0,0,0,0,0,0\r\n"
                );
                for c in 0..per_job {
                    let (x, y) = point(i + c);
                    let _ = write!(j, "C{c:05}={x:.3},{y:.3},-1.000,180.0000,0.0000,0.0000\r\n");
                }
                j.push_str("//INST\r\n///DATE 2026/01/01 00:00\r\n///ATTR SC,RW\r\n///GROUP1 RB1\r\nNOP\r\n");
                for c in 0..per_job {
                    let _ = write!(j, "MOVL C{c:05} V=13.3 PL=3\r\n");
                }
                j.push_str("END\r\n");
                written += j.len();
                i += per_job;
                std::fs::write(dir.join(format!("THRU{job}.JBI")), &j).unwrap_or_else(|e| panic!("{e}"));
                let _ = write!(main, "CALL JOB:THRU{job}\r\n");
            }
            main.push_str("END\r\n");
            t = main;
            dir.join("THRU.JBI")
        }
        "krl" => {
            t.push_str("&ACCESS RVP\n&REL 1\nDEF THRU( )\n$BASE = {FRAME: X 1450.000,Y -320.000,Z 615.500,A 90.000,B 0.000,C 0.000}\n$TOOL = {FRAME: X 0.000,Y 0.000,Z 235.000,A 0.000,B 0.000,C 0.000}\nBAS(#VEL_PTP, 30)\nPTP {A1 0.0,A2 -90.0,A3 90.0,A4 0.0,A5 45.0,A6 0.0}\n$VEL.CP = 0.0133\n");
            let mut i = 0;
            while t.len() < bytes {
                let (x, y) = point(i);
                let _ = writeln!(t, "LIN {{X {x:.3},Y {y:.3},Z -1.000,A 0.000,B 90.000,C 0.000}} C_DIS");
                i += 1;
            }
            t.push_str("END\n");
            std::fs::write(dir.join("THRU.dat"), "&ACCESS RVP\n&REL 1\nDEFDAT  THRU\nENDDAT\n").unwrap_or_else(|e| panic!("{e}"));
            dir.join("THRU.src")
        }
        "rapid" => {
            t.push_str("MODULE Thru\n    PERS tooldata tSpindle:=[TRUE,[[0,0,236.5],[1,0,0,0]],[12.5,[0,0,110],[1,0,0,0],0.35,0.35,0.2]];\n    PERS wobjdata wobjPart:=[FALSE,TRUE,\"\",[[1250,-320,480],[1,0,0,0]],[[0,0,0],[1,0,0,0]]];\n    PROC main()\n");
            let mut i = 0;
            while t.len() < bytes {
                let (x, y) = point(i);
                let _ = writeln!(
                    t,
                    "        MoveL [[{x:.3},{y:.3},-1],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]],v13,z1,tSpindle\\WObj:=wobjPart;"
                );
                i += 1;
            }
            t.push_str("    ENDPROC\nENDMODULE\n");
            dir.join("Thru.mod")
        }
        "fanuc" => {
            // /MN then /POS: each motion about 150 bytes.
            let n = bytes / 190;
            t.push_str("/PROG  THRU\n/ATTR\nOWNER\t\t= MNEDITOR;\nCOMMENT\t\t= \"throughput\";\n");
            let _ = writeln!(t, "LINE_COUNT\t= {};", n + 2);
            t.push_str(
                "PROTECT\t\t= READ_WRITE;\nDEFAULT_GROUP\t= 1,*,*,*,*;\n/MN\n   1:  UFRAME_NUM=1 ;\n   2:  UTOOL_NUM=1 ;\n",
            );
            for k in 1..=n {
                let _ = writeln!(t, "{:4}:L P[{k}] 13mm/sec CNT100    ;", k + 2);
            }
            t.push_str("/POS\n");
            for k in 1..=n {
                let (x, y) = point(k - 1);
                let _ = write!(
                    t,
                    "P[{k}]{{\n   GP1:\n\tUF : 1, UT : 1,\t\tCONFIG : 'N U T, 0, 0, 0',\n\tX = {x:9.3}  mm,\tY = {y:9.3}  mm,\tZ =    -1.000  mm,\n\tW =   180.000 deg,\tP =      .000 deg,\tR =      .000 deg\n}};\n"
                );
            }
            t.push_str("/END\n");
            dir.join("THRU.LS")
        }
        _ => {
            t.push_str("PARTNO / THROUGHPUT\nUNITS/MM\nMULTAX/ON\nCUTTER/16.000000,0.400000,7.600000,0.400000,0.000000,0.000000,50.000000\nLOADTL/1\nSPINDL/11000.0000,RPM,CLW\nRAPID\nGOTO/0.0000,0.0000,50.0000,0.000000,0.000000,1.000000\nFEDRAT/800.0000,MMPM\n");
            let mut i = 0;
            while t.len() < bytes {
                let (x, y) = point(i);
                let _ = writeln!(t, "GOTO/{x:.4},{y:.4},-1.0000,0.000000,0.000000,1.000000");
                i += 1;
            }
            t.push_str("END\nFINI\n");
            dir.join("throughput.cl")
        }
    };
    std::fs::write(&main, &t).unwrap_or_else(|e| panic!("{}: {e}", main.display()));
    main
}

/// Bytes of the program's files (main and called).
fn program_bytes(path: &Path) -> u64 {
    match read_program(path, &NcOptions::default()) {
        Ok(p) => p.files.iter().map(|f| f.text.len() as u64).sum(),
        Err(_) => std::fs::metadata(path).map_or(0, |m| m.len()),
    }
}

/// One measurement in this process; prints `seconds detail` on one line.
fn one(dialect: &str, op: &str, path: &Path) -> Result<String, String> {
    let options = NcOptions::default();
    let start = Instant::now();
    let detail = match op {
        "read" => {
            let p = read_program(path, &options).map_err(|e| e.to_string())?;
            format!("{} motions", p.motions.len())
        }
        "rewrite" => {
            let p = read_program(path, &options).map_err(|e| e.to_string())?;
            let t_read = start.elapsed().as_secs_f64();
            let req = RewriteEdits { feed_scale: Some(0.9), ..RewriteEdits::default() };
            let edits = rewrite_edits(&p, path, None, &options, &req)?.edits;
            let files = rewrite_program(&p, &edits, &options).map_err(|e| e.to_string())?;
            let t_edit = start.elapsed().as_secs_f64() - t_read;
            let out = path.with_file_name(format!("rewritten-{dialect}/"));
            write_rewritten(&p, &files, Destination::Output(&out))?;
            let t_write = start.elapsed().as_secs_f64() - t_read - t_edit;
            format!("read {t_read:.2} s, edit {t_edit:.2} s, write {t_write:.2} s, {} feeds", edits.feeds.len())
        }
        "export-excel" => {
            let job = path.with_file_name(format!("export-{dialect}.toml"));
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            std::fs::write(&job, demo_job_toml(&name)).map_err(|e| e.to_string())?;
            let out = path.with_file_name(format!("export-{dialect}.xlsx"));
            let t = robomach_postproc::cli::export_excel::run(path, &job, Some(&out), 1, None, true)?;
            t.text.lines().next().unwrap_or_default().to_string()
        }
        "gcode-crate" => {
            let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
            let (mut n, mut sum) = (0usize, 0.0f64);
            for g in gcode::parse(&text) {
                n += 1;
                sum += g.value_for('X').unwrap_or(0.0) as f64;
            }
            format!("{n} codes (checksum {sum:.0})")
        }
        other => return Err(format!("unknown operation {other}")),
    };
    Ok(format!("{:.4} {} {detail}", start.elapsed().as_secs_f64(), peak_rss_kb()))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--one") {
        let (Some(d), Some(op), Some(p)) = (args.get(2), args.get(3), args.get(4)) else {
            eprintln!("--one DIALECT OP FILE");
            std::process::exit(2);
        };
        match one(d, op, Path::new(p)) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        }
        return;
    }
    let value = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1));
    let mb: f64 = value("--mb").and_then(|v| v.parse().ok()).unwrap_or(100.0);
    let export_mb: f64 = value("--export-mb").and_then(|v| v.parse().ok()).unwrap_or(10.0);
    let only: Option<&String> = value("--only");
    let dir = value("--dir").map_or_else(|| std::env::temp_dir().join("robomach-nc-throughput"), PathBuf::from);
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("{e}"));
    println!("dialect  operation      MB      s     MB/s  peak RSS MB  RSS/size  detail");
    let mut gcode_read = None;
    for d in DIALECTS.iter().filter(|d| only.is_none_or(|o| o == *d)) {
        for (op, size) in [("read", mb), ("rewrite", mb), ("export-excel", export_mb), ("gcode-crate", mb)] {
            if op == "gcode-crate" && *d != "gcode" {
                continue;
            }
            let sub = dir.join(format!("{d}-{size}"));
            let marker = sub.join("main.txt");
            let main = match std::fs::read_to_string(&marker) {
                Ok(m) => PathBuf::from(m),
                Err(_) => {
                    let m = generate(d, &sub, (size * 1e6) as usize);
                    std::fs::write(&marker, m.to_string_lossy().as_bytes()).unwrap_or_else(|e| panic!("{e}"));
                    m
                }
            };
            let bytes = program_bytes(&main) as f64;
            let o = Command::new(&exe).args(["--one", d, op]).arg(&main).output().unwrap_or_else(|e| panic!("{e}"));
            let line = String::from_utf8_lossy(&o.stdout).trim().to_string();
            let mut words = line.splitn(3, ' ');
            let (Some(s), Some(kb)) =
                (words.next().and_then(|s| s.parse::<f64>().ok()), words.next().and_then(|k| k.parse::<f64>().ok()))
            else {
                println!("{d:8} {op:12} failed: {}", String::from_utf8_lossy(&o.stderr).lines().next().unwrap_or_default());
                continue;
            };
            let rate = bytes / 1e6 / s;
            println!(
                "{d:8} {op:12} {:7.1} {s:6.2} {rate:8.1} {:12.0} {:9.2}  {}",
                bytes / 1e6,
                kb / 1e3,
                kb * 1e3 / bytes,
                words.next().unwrap_or_default()
            );
            if *d == "gcode" && op == "read" {
                gcode_read = Some(rate);
            }
            if let (Some(ours), "gcode-crate") = (gcode_read, op) {
                println!("gcode read: robomach {ours:.1} MB/s vs gcode crate {rate:.1} MB/s: ratio {:.2}", ours / rate);
            }
        }
    }
}
