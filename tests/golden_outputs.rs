//! Golden outputs: every command of the `robomach` binary run on the samples, with every file it
//! writes (and what it prints) compared with the fingerprints in `tests/golden/outputs.txt`.
//!
//! A change that alters an output on purpose regenerates the fingerprints with
//! `ROBOMACH_UPDATE_GOLDEN=1 cargo test --test golden_outputs` and commits them; the diff of
//! `outputs.txt` then names every file that changed. Restructurings must leave it untouched.
//!
//! The commands run in a scratch copy of `samples/` with relative paths, so nothing depends on
//! where the repository is cloned. Workbooks are compared sheet by sheet (the zip entries without
//! `docProps/core.xml`, whose timestamp changes every run); text files byte for byte; printed
//! text without the lines that report wall-clock times.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// FNV-1a, 64 bit: a fingerprint for regression detection (not a cryptographic hash).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// The fingerprint of a file: workbooks by their entries (timestamps left out), others as bytes.
fn fingerprint(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap();
    if path.extension().is_some_and(|e| e == "xlsx") {
        let mut zip = zip::ZipArchive::new(std::io::Cursor::new(&bytes)).unwrap();
        let mut names: Vec<String> = (0..zip.len()).map(|i| zip.by_index(i).unwrap().name().unwrap().to_string()).collect();
        names.sort();
        let mut all = Vec::new();
        for n in names.iter().filter(|n| *n != "docProps/core.xml") {
            let mut f = zip.by_name(n).unwrap();
            let mut content = Vec::new();
            f.read_to_end(&mut content).unwrap();
            all.extend_from_slice(n.as_bytes());
            all.push(0);
            all.extend_from_slice(&content);
        }
        format!("{:016x} xlsx:{}", fnv1a(&all), names.len())
    } else {
        format!("{:016x} {}", fnv1a(&bytes), bytes.len())
    }
}

/// Printed text without wall-clock figures (the model time, map and run durations).
fn stable_text(s: &str) -> String {
    s.lines()
        .map(|l| match (l.find("model time"), l.rfind(", ")) {
            (Some(i), _) => l[..i].to_string(),
            (None, Some(i)) if l.starts_with("stiffness map:") && l.ends_with(" s") => l[..i].to_string(),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn files_below(dir: &Path, base: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files_below(&p, base, out);
        } else {
            out.push(p.strip_prefix(base).unwrap().to_path_buf());
        }
    }
}

/// The command runs: (name, arguments). Each writes into `out/<name>`.
fn runs() -> Vec<(&'static str, Vec<&'static str>)> {
    vec![
        ("demo", vec!["demo", "--out", "out/demo"]),
        ("simulate", vec!["simulate", "samples/jobs/bracket.toml", "--out", "out/simulate"]),
        (
            "simulate-harmonic",
            vec!["simulate", "samples/jobs/bracket.toml", "--dynamic", "harmonic", "--out", "out/simulate-harmonic"],
        ),
        ("optimize", vec!["optimize", "samples/jobs/bracket.toml", "--out", "out/optimize"]),
        ("stiffness", vec!["stiffness"]),
        ("stiffness-job", vec!["stiffness", "--job", "samples/jobs/bracket.toml", "--q-deg", "10,20,-5,30,-50,15"]),
        ("stiffness-map", vec!["stiffness-map", "--spacing-mm", "250", "--out", "out/stiffness-map"]),
        (
            "stiffness-map-spin",
            vec!["stiffness-map", "--spacing-mm", "500", "--best-spin", "4", "--out", "out/stiffness-map-spin"],
        ),
        ("modes", vec!["modes", "--out", "out/modes"]),
        ("modes-flexible", vec!["modes", "--links", "flexible", "--drives", "computed-torque", "--out", "out/modes-flexible"]),
        ("frf", vec!["frf", "--points", "60", "--log", "--out", "out/frf"]),
        (
            "export-excel",
            vec![
                "export-excel",
                "samples/gcode/bracket-finish.nc",
                "--job",
                "samples/jobs/bracket.toml",
                "-o",
                "out/export-excel/bracket.xlsx",
            ],
        ),
        (
            "export-excel-inform",
            vec![
                "export-excel",
                "samples/inform/FINISH.JBI",
                "--job",
                "samples/jobs/bracket.toml",
                "-o",
                "out/export-excel-inform/finish.xlsx",
            ],
        ),
        (
            "rewrite-gcode",
            vec!["rewrite", "samples/gcode/bracket-finish.nc", "--feed-scale", "0.8", "-o", "out/rewrite-gcode/bracket.nc"],
        ),
        (
            "rewrite-placement",
            vec![
                "rewrite",
                "samples/gcode/bracket-finish.nc",
                "--job",
                "samples/jobs/bracket.toml",
                "--placement-mm",
                "50,-30,20",
                "--rotation-deg",
                "15",
                "-o",
                "out/rewrite-placement/bracket.nc",
            ],
        ),
        (
            "rewrite-inform",
            vec![
                "rewrite",
                "samples/inform/POCKET.JBI",
                "--feed-mm-min",
                "900",
                "--motions",
                "3-40",
                "--max-lines-per-page",
                "40",
                "-o",
                "out/rewrite-inform",
            ],
        ),
        (
            "rewrite-krl-pages",
            vec![
                "rewrite",
                "samples/krl/POCKET_MILL.src",
                "--feed-scale",
                "1.1",
                "--max-lines-per-page",
                "60",
                "-o",
                "out/rewrite-krl-pages",
            ],
        ),
        ("rewrite-rapid", vec!["rewrite", "samples/rapid/PocketMill.mod", "--feed-scale", "0.9", "-o", "out/rewrite-rapid"]),
        (
            "rewrite-fanuc",
            vec![
                "rewrite",
                "samples/fanuc/POCKET_FINISH.LS",
                "--feed-scale",
                "0.7",
                "--lines",
                "30-60",
                "-o",
                "out/rewrite-fanuc",
            ],
        ),
        (
            "rewrite-apt",
            vec!["rewrite", "samples/apt/bracket-5axis.cl", "--feed-scale", "1.2", "-o", "out/rewrite-apt/bracket.cl"],
        ),
        ("materials", vec!["materials"]),
    ]
}

#[test]
fn every_command_output_matches_its_golden_fingerprint() {
    let scratch = std::env::temp_dir().join(format!("robomach-golden-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    copy_dir(&root().join("samples"), &scratch.join("samples"));
    let mut actual: BTreeMap<String, String> = BTreeMap::new();
    for (name, args) in runs() {
        // Every run writes below its own folder (created here: not every command creates the
        // parent of an output file).
        std::fs::create_dir_all(scratch.join("out").join(name)).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_robomach")).args(&args).arg("--quiet").current_dir(&scratch).output().unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{name}: {args:?}\n{stdout}\n{stderr}");
        actual.insert(format!("{name} stdout"), format!("{:016x}", fnv1a(stable_text(&stdout).as_bytes())));
        let dir = scratch.join("out").join(name);
        if dir.is_dir() {
            let mut files = Vec::new();
            files_below(&dir, &dir, &mut files);
            for f in files {
                actual.insert(format!("{name} {}", f.display()), fingerprint(&dir.join(&f)));
            }
        }
    }
    let text: String = actual.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
    let golden_path = root().join("tests/golden/outputs.txt");
    if std::env::var_os("ROBOMACH_UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(golden_path.parent().unwrap()).unwrap();
        std::fs::write(&golden_path, &text).unwrap();
    }
    let golden = std::fs::read_to_string(&golden_path).unwrap_or_default();
    if golden != text {
        let want: BTreeMap<&str, &str> = golden.lines().map(split_key).collect();
        let got: BTreeMap<&str, &str> = text.lines().map(split_key).collect();
        let mut diff = String::new();
        for (k, v) in &got {
            match want.get(k) {
                Some(w) if w == v => {}
                Some(w) => diff.push_str(&format!("changed  {k}: {w} -> {v}\n")),
                None => diff.push_str(&format!("new      {k}: {v}\n")),
            }
        }
        for k in want.keys().filter(|k| !got.contains_key(*k)) {
            diff.push_str(&format!("missing  {k}\n"));
        }
        panic!(
            "outputs differ from tests/golden/outputs.txt (the run is kept in {}):\n{diff}\
             If the change is intended: ROBOMACH_UPDATE_GOLDEN=1 cargo test --test golden_outputs",
            scratch.display()
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
}

/// "name file" and "fingerprint..." of a line `name file hash size`.
fn split_key(line: &str) -> (&str, &str) {
    // Keys have two words (run name and file or "stdout"); file names have no spaces.
    let mut n = 0;
    for (i, c) in line.char_indices() {
        if c == ' ' {
            n += 1;
            if n == 2 {
                return (&line[..i], &line[i + 1..]);
            }
        }
    }
    (line, "")
}
