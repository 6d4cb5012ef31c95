//! A user's program keeps its bytes: 8-bit (Latin-1 / Windows-1252) comments in every dialect,
//! edits that change no value, truncated and empty files, and `rewrite --in-place` (file mode,
//! read-only files, stale temp files). Runs the `robomach` binary.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn robomach(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robomach")).args(args).output().expect("the robomach binary runs")
}

fn samples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("robomach-nc-bytes-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(o: &Output) -> String {
    format!("{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A job with the controller settings the samples need (PULSE positions, a Fanuc frame register).
fn job_file(dir: &Path) -> PathBuf {
    let p = dir.join("job.toml");
    std::fs::write(
        &p,
        "[program]\ninform_pulses_per_degree = [1000, 1000, 1000, 1000, 1000, 1000]\nfanuc_frame_register = 50\n\
         [[operation]]\nprogram = \"none.nc\"\naxial_depth_mm = 2\nradial_depth_mm = 1\nspindle_rpm = 10000\n",
    )
    .unwrap();
    p
}

/// Copy of the sample folder `dialect` into `dir`.
fn copy_samples(dialect: &str, dir: &Path) -> PathBuf {
    let to = dir.join(dialect);
    std::fs::create_dir_all(&to).unwrap();
    for e in std::fs::read_dir(samples().join(dialect)).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
    to
}

/// `haystack` with every `from` replaced by `to` (bytes).
fn replace_bytes(haystack: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(haystack.len());
    let mut i = 0;
    while i < haystack.len() {
        if haystack[i..].starts_with(from) {
            out.extend_from_slice(to);
            i += from.len();
        } else {
            out.push(haystack[i]);
            i += 1;
        }
    }
    out
}

/// One program per dialect and a comment of it (in each listed file) that gets an 8-bit letter.
/// (dialect folder, main file, (file, comment anchor) pairs).
type CommentCase = (&'static str, &'static str, &'static [(&'static str, &'static str)]);

const COMMENTS: [CommentCase; 7] = [
    ("gcode", "bracket-finish.nc", &[("bracket-finish.nc", "(POST: GENERIC")]),
    ("apt", "bracket-5axis.cl", &[("bracket-5axis.cl", "$$ hand-written")]),
    ("inform", "POCKET.JBI", &[("POCKET.JBI", "'FEEDS V= IN")]),
    ("krl", "POCKET_MILL.src", &[("POCKET_MILL.src", "&COMMENT Pocket"), ("POCKET_MILL.dat", "&COMMENT Pocket")]),
    ("rapid", "PocketMill.mod", &[("PocketMill.mod", "! Pocket roughing")]),
    ("rapid", "FaceMill.prg", &[("FaceMill.prg", "! face milling")]),
    ("fanuc", "POCKET_FINISH.LS", &[("POCKET_FINISH.LS", "!CAM post:")]),
];

/// The same program twice: with `Fräsen` in its comments as UTF-8 (`utf8/`) and as the single
/// Latin-1 byte 0xE4 (`latin1/`); returns both main files.
fn two_encodings(dir: &Path, dialect: &str, main: &str, comments: &[(&str, &str)]) -> (PathBuf, PathBuf) {
    let (u, l) = (copy_samples(dialect, &dir.join("utf8")), copy_samples(dialect, &dir.join("latin1")));
    for (file, anchor) in comments {
        let orig = std::fs::read(u.join(file)).unwrap();
        assert!(orig.windows(anchor.len()).any(|w| w == anchor.as_bytes()), "{file}: {anchor}");
        let with = |letter: &[u8]| replace_bytes(&orig, anchor.as_bytes(), &[anchor.as_bytes(), b" Fr", letter, b"sen"].concat());
        std::fs::write(u.join(file), with("ä".as_bytes())).unwrap();
        std::fs::write(l.join(file), with(&[0xE4])).unwrap();
    }
    (u.join(main), l.join(main))
}

/// Every file of `out` (a directory) against the file of the same name in `dir`.
fn same_files(out: &Path, dir: &Path) -> Vec<(String, bool)> {
    let mut v: Vec<(String, bool)> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            let same = std::fs::read(e.path()).unwrap() == std::fs::read(dir.join(&name)).unwrap_or_default();
            (name, same)
        })
        .collect();
    v.sort();
    v
}

/// A Latin-1 comment in every dialect: read and rewritten without an edit, every output file is
/// the input byte for byte; with a feed edit, each output is the UTF-8 program's output with the
/// letter's two UTF-8 bytes as the one Latin-1 byte (the edit is the same, the comment kept).
#[test]
fn latin1_comments_survive_rewrite_in_every_dialect() {
    let dir = scratch("latin1");
    let job = job_file(&dir);
    for (k, (dialect, main, comments)) in COMMENTS.iter().enumerate() {
        let case = dir.join(format!("case{k}"));
        let (utf8, latin1) = two_encodings(&case, dialect, main, comments);
        let out = case.join("plain");
        let o = robomach(&["rewrite", latin1.to_str().unwrap(), "--job", job.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{main}: {}", text(&o));
        let out_main = if out.is_dir() { out.join(main) } else { out.clone() };
        assert!(std::fs::read(&out_main).unwrap() == std::fs::read(&latin1).unwrap(), "{main}: {}", text(&o));
        if out.is_dir() {
            for (name, same) in same_files(&out, latin1.parent().unwrap()) {
                assert!(same, "{main}: {name} changed without an edit");
            }
        }
        assert!(text(&o).contains("(unchanged)"), "{main}: {}", text(&o));
        for (tag, path) in [("u", &utf8), ("l", &latin1)] {
            let o = robomach(&[
                "rewrite",
                path.to_str().unwrap(),
                "--job",
                job.to_str().unwrap(),
                "--feed-scale",
                "0.8",
                "-o",
                case.join(format!("scaled-{tag}")).to_str().unwrap(),
            ]);
            assert!(o.status.success(), "{main} ({tag}): {}", text(&o));
        }
        let (su, sl) = (case.join("scaled-u"), case.join("scaled-l"));
        let names: Vec<PathBuf> = if su.is_dir() {
            std::fs::read_dir(&su).unwrap().map(|e| PathBuf::from(e.unwrap().file_name())).collect()
        } else {
            vec![PathBuf::new()]
        };
        let mut edited = false;
        for n in names {
            let (a, b) = (std::fs::read(su.join(&n)).unwrap(), std::fs::read(sl.join(&n)).unwrap());
            assert!(
                replace_bytes(&a, "ä".as_bytes(), &[0xE4]) == b,
                "{main}: {}: the Latin-1 program's output is not the UTF-8 one's:\n{}",
                n.display(),
                String::from_utf8_lossy(&b)
            );
            edited |= b
                != std::fs::read(latin1.parent().unwrap().join(if n.as_os_str().is_empty() { Path::new(main) } else { &n }))
                    .unwrap();
        }
        assert!(edited, "{main}: the feed edit changed the program");
        let l = std::fs::read(sl.join(if su.is_dir() { *main } else { "" })).unwrap();
        if comments.iter().any(|(f, _)| f == main) {
            assert!(l.windows(6).any(|w| w == b"Fr\xE4sen"), "{main}: the Latin-1 comment is kept");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The programs of every dialect whose feeds the no-op and style tests edit.
const PROGRAMS: [&str; 8] = [
    "gcode/bracket-finish.nc",
    "gcode/blade-g93.nc",
    "apt/bracket-5axis.cl",
    "inform/POCKET.JBI",
    "krl/POCKET_MILL.src",
    "rapid/PocketMill.mod",
    "rapid/FaceMill.prg",
    "fanuc/POCKET_FINISH.LS",
];

/// The programmed TCP feed of every cutting motion [m/s] (the motion model, demo cell).
fn cutting_feeds(p: &robomach_postproc::nc::NcProgram) -> std::collections::BTreeMap<usize, f64> {
    use robomach_postproc::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
    let robot = robomach::robot::Robot::gp225();
    let chain = robomach::kinematics::Chain::new(&robot);
    let cell = robomach::cell::Cell::default_demo();
    let ctx = ToolpathContext { robot: None, chain: &chain, tcp: cell.tcp_frame(), part_in_base: cell.part_in_base() };
    let mut out = std::collections::BTreeMap::new();
    for v in motions_to_toolpath(p, &ctx, 1e-5).unwrap() {
        if v.kind == robomach::toolpath::MotionKind::Feed && v.feed > 0.0 {
            out.entry(v.motion).or_insert(v.feed);
        }
    }
    out
}

fn nc_options() -> robomach_postproc::nc::NcOptions {
    robomach_postproc::nc::NcOptions {
        inform_pulses_per_degree: Some([1000.0; 6]),
        fanuc_frame_register: Some(50),
        ..Default::default()
    }
}

/// An edit that changes no value changes no byte: every cutting motion of every dialect set to
/// its own programmed feed gives the files back byte for byte (the writers keep the number they
/// would replace when the new one has the same value in the file's unit), and `--feed-scale 1`
/// writes every file unchanged.
#[test]
fn an_edit_to_the_same_feed_changes_no_byte_in_every_dialect() {
    use robomach_postproc::nc::{FeedEdit, ProgramEdits, registry::read_program};
    use robomach_postproc::pipeline::program_edits::rewrite_program;
    let dir = scratch("same-feed");
    let job = job_file(&dir);
    for prog in PROGRAMS {
        let path = samples().join(prog);
        let program = read_program(&path, &nc_options()).unwrap();
        let feeds = cutting_feeds(&program);
        assert!(!feeds.is_empty(), "{prog}");
        // The same feed.
        for factor in [1.0] {
            let edits = ProgramEdits {
                feeds: feeds.iter().map(|(&m, &f)| (m, FeedEdit::Set(f * factor))).collect(),
                ..Default::default()
            };
            let files = rewrite_program(&program, &edits, &nc_options()).unwrap_or_else(|e| panic!("{prog}: {e}"));
            assert_eq!(files.len(), program.files.len(), "{prog}");
            for (a, b) in program.files.iter().zip(&files) {
                assert!(a.text == b.text, "{prog}: {} changed by edits to the same feeds (x {factor}):\n{}", a.name, b.text);
            }
        }
        // a directory for every program (`-o` takes a path with an extension as a file)
        let out = dir.join(prog.replace(['/', '.'], "-"));
        let o = robomach(&[
            "rewrite",
            path.to_str().unwrap(),
            "--job",
            job.to_str().unwrap(),
            "--feed-scale",
            "1",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{prog}: {}", text(&o));
        assert!(text(&o).contains("new feeds: none"), "{prog}: {}", text(&o));
        let out_main = if out.is_dir() { out.join(path.file_name().unwrap()) } else { out.clone() };
        assert!(std::fs::read(&out_main).unwrap() == std::fs::read(&path).unwrap(), "{prog}: --feed-scale 1 changed bytes");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The text of each motion's feed value (its `feed_span`), by motion.
fn feed_texts(p: &robomach_postproc::nc::NcProgram) -> Vec<Option<String>> {
    p.motions.iter().map(|m| m.feed_span.map(|s| p.files[s.file].text[s.start..s.end].to_string())).collect()
}

/// Decimals written, whether a trailing dot, whether a fraction without its leading zero.
fn style(t: &str) -> (usize, bool, bool) {
    let digits: String = t.chars().filter(|c| c.is_ascii_digit() || *c == '.').collect();
    match digits.find('.') {
        Some(i) => (digits.len() - i - 1, i + 1 == digits.len(), i == 0),
        None => (0, false, false),
    }
}

/// An edit writes numbers as the program does: scaled by 0.5, every feed value that changed has
/// the decimals of the value it replaces (one more where the half needs it: x.5), the trailing
/// dot and the bare fraction as before.
#[test]
fn edited_feeds_are_written_in_the_programs_own_number_style() {
    use robomach_postproc::nc::registry::read_program;
    let dir = scratch("style");
    let job = job_file(&dir);
    let mut checked = 0;
    for prog in PROGRAMS {
        let path = samples().join(prog);
        let out = dir.join(prog.replace(['/', '.'], "-"));
        let o = robomach(&[
            "rewrite",
            path.to_str().unwrap(),
            "--job",
            job.to_str().unwrap(),
            "--feed-scale",
            "0.5",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{prog}: {}", text(&o));
        let out_main = if out.is_dir() { out.join(path.file_name().unwrap()) } else { out.clone() };
        let (before, after) = (read_program(&path, &nc_options()).unwrap(), read_program(&out_main, &nc_options()).unwrap());
        if before.motions.len() != after.motions.len() {
            continue; // a split program (none with a plain feed scale)
        }
        for (m, (a, b)) in feed_texts(&before).iter().zip(feed_texts(&after)).enumerate() {
            let (Some(a), Some(b)) = (a, b) else { continue };
            if *a == b || a.trim().parse::<f64>().is_err() || b.trim().parse::<f64>().is_err() {
                continue;
            }
            let ((da, dot_a, bare_a), (db, dot_b, bare_b)) = (style(a), style(&b));
            assert!(db == da || (db == da + 1 && b.trim_end().ends_with('5')), "{prog}: motion {m}: {a} -> {b}: decimals");
            assert_eq!(dot_a, dot_b, "{prog}: motion {m}: {a} -> {b}: trailing dot");
            if b.trim().trim_start_matches('-').starts_with("0.") || b.trim().starts_with('.') {
                assert_eq!(bare_a, bare_b, "{prog}: motion {m}: {a} -> {b}: leading zero");
            }
            checked += 1;
        }
    }
    assert!(checked > 20, "{checked} feed values compared");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A G-code program cut short (no `%`, M30 or M2 at the end) is read with a warning that names
/// its last line; an empty program of any dialect is refused with an error naming the file, and
/// nothing is written.
#[test]
fn a_cut_short_program_warns_and_an_empty_one_is_refused() {
    let dir = scratch("truncated");
    let full = std::fs::read_to_string(samples().join("gcode/bracket-finish.nc")).unwrap();
    let cut = &full[..full.find("M30").expect("the sample ends with M30")];
    let cut = &cut[..cut.trim_end().rfind('\n').unwrap()];
    let cut = format!("{cut}\nG1 Y5");
    let part = dir.join("cut.nc");
    std::fs::write(&part, &cut).unwrap();
    let out = dir.join("cut-out.nc");
    let o = robomach(&["rewrite", part.to_str().unwrap(), "--feed-scale", "0.9", "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let line = cut.lines().count();
    assert!(text(&o).contains(&format!("cut.nc:{line}: warning: the program ends without M30")), "{}", text(&o));
    // The complete sample has no such warning.
    let o = robomach(&[
        "rewrite",
        samples().join("gcode/bracket-finish.nc").to_str().unwrap(),
        "--feed-scale",
        "0.9",
        "-o",
        dir.join("full.nc").to_str().unwrap(),
    ]);
    assert!(o.status.success() && !text(&o).contains("ends without"), "{}", text(&o));
    for (name, content) in [
        ("empty.nc", ""),
        ("blank.nc", "\n  \r\n"),
        ("empty.apt", ""),
        ("EMPTY.JBI", ""),
        ("EMPTY.LS", ""),
        ("empty.src", ""),
        ("empty.mod", "\n"),
        ("comment.nc", "%\n(only a comment)\n%\n"),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, content).unwrap();
        let out = dir.join(format!("out-{name}"));
        let o = robomach(&["rewrite", p.to_str().unwrap(), "--feed-scale", "0.9", "-o", out.to_str().unwrap()]);
        assert!(!o.status.success(), "{name}: accepted: {}", text(&o));
        assert!(text(&o).contains(name) && text(&o).contains("error"), "{name}: {}", text(&o));
        if content.trim().is_empty() {
            assert!(text(&o).contains(&format!("{name}:1:1: error: the file")), "{name}: {}", text(&o));
        }
        assert!(!out.exists(), "{name}: an output was written");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Fanuc orientation-only moves (`L P[10] 30deg/sec` of FACE_WORLD.LS, a point that only rotates)
/// keep their orientation speed under feed edits (a TCP feed does not apply to them); the other
/// linear moves get the new feed.
#[test]
fn fanuc_orientation_only_moves_keep_their_speed_under_feed_edits() {
    let dir = scratch("fanuc-ori");
    let src = samples().join("fanuc/FACE_WORLD.LS");
    let original = std::fs::read_to_string(&src).unwrap();
    for (k, args) in [["--feed-scale", "0.8"], ["--feed-mm-min", "1500"]].iter().enumerate() {
        let out = dir.join(format!("out{k}.LS"));
        let o = robomach(&["rewrite", src.to_str().unwrap(), args[0], args[1], "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{args:?}: {}", text(&o));
        assert!(!text(&o).contains("0 m/s"), "{}", text(&o));
        assert!(text(&o).contains("FACE_WORLD.LS:36): no TCP path"), "{}", text(&o));
        let new = std::fs::read_to_string(&out).unwrap();
        // the statement without its number (the header comment renumbers the statements)
        let line = |t: &str, p: &str| {
            t.lines().find_map(|l| l.split_once(':').filter(|(_, s)| s.starts_with(p)).map(|(_, s)| s.to_string())).unwrap()
        };
        assert_eq!(line(&new, "L P[10] "), "L P[10] 30deg/sec FINE ;", "{new}");
        assert_eq!(line(&new, "L P[9] "), if k == 0 { "L P[9] 20mm/sec CNT100 ;" } else { "L P[9] 25mm/sec CNT100 ;" });
        assert_ne!(line(&new, "L P[6] "), line(&original, "L P[6] "), "the other moves are edited");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A KRL program in the robot base frame (`$BASE=$NULLFRAME`) with `body` after the speeds.
fn krl(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(format!("{name}.src"));
    std::fs::write(&p, format!("DEF {name}( )\n$BASE=$NULLFRAME\n$VEL.CP=0.1\nBAS(#VEL_PTP,20)\n{body}END\n")).unwrap();
    p
}

/// A job (GP225, the default cell) for the program `program`, with `path` keys.
fn program_job(dir: &Path, name: &str, program: &Path, path: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "[path]\n{path}\n[[operation]]\nprogram = \"{}\"\naxial_depth_mm = 2\nradial_depth_mm = 1\nspindle_rpm = 10000\n",
            program.display()
        ),
    )
    .unwrap();
    p
}

/// KRL `{X ..,Y ..,Z ..,A ..,B ..,C ..}` of a pose in the robot base (mm, deg; R = Rz(A) Ry(B) Rx(C)).
fn krl_pose(f: &robomach::robot::Frame) -> String {
    let r = nalgebra::Rotation3::from_matrix_unchecked(f.r);
    let (c, b, a) = r.euler_angles();
    format!(
        "{{X {:.3},Y {:.3},Z {:.3},A {:.4},B {:.4},C {:.4}}}",
        f.p.x * 1e3,
        f.p.y * 1e3,
        f.p.z * 1e3,
        a.to_degrees(),
        b.to_degrees(),
        c.to_degrees()
    )
}

/// Joint targets are taken as written: outside the robot's limits they are an error naming the
/// file, line and axis; a target the path would solve onto another branch is an error; a cutting
/// move whose chord passes through the robot base or leaves its reach is an error naming the line.
#[test]
fn joint_targets_are_checked_as_written_and_cutting_chords_stay_in_reach() {
    let dir = scratch("joints");
    let job0 = program_job(&dir, "probe", &dir.join("none.src"), "");
    let j = robomach_postproc::inputs::job::load_job(&job0).unwrap();
    let chain = robomach::kinematics::Chain::new(&j.robot);
    let home = robomach::robot::Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
    let tcp = j.cell.tcp_frame();
    let at_home = chain.tool_pose(&home, &tcp);
    let mut ahead = at_home;
    ahead.p.y += 0.05;
    let start = krl_pose(&at_home);
    let next = krl_pose(&ahead);
    let run = |name: &str, body: &str, path: &str| {
        let program = krl(&dir, name, body);
        let job = program_job(&dir, name, &program, path);
        let sim = robomach(&["simulate", job.to_str().unwrap(), "--out", dir.join(format!("sim-{name}")).to_str().unwrap()]);
        let rw = robomach(&[
            "rewrite",
            program.to_str().unwrap(),
            "--job",
            job.to_str().unwrap(),
            "--feed-scale",
            "0.9",
            "-o",
            dir.join(format!("rw-{name}.src")).to_str().unwrap(),
        ]);
        (sim, rw)
    };
    // Inside the limits, on the path's branch: accepted.
    let (sim, rw) = run("OK", &format!("PTP {{A1 0,A2 30,A3 0,A4 0,A5 -60,A6 0}}\nLIN {start}\nLIN {next}\n"), "");
    assert!(sim.status.success() && rw.status.success(), "{}\n{}", text(&sim), text(&rw));
    // A2 -90 (a KUKA home) is outside the GP225's L limits [-60, 76] deg.
    let (sim, rw) = run("LIMITS", &format!("PTP {{A1 0,A2 -90,A3 90,A4 0,A5 45,A6 0}}\nLIN {start}\nLIN {next}\n"), "");
    for o in [&sim, &rw] {
        assert!(!o.status.success(), "{}", text(o));
        assert!(
            text(o).contains("LIMITS.src:5:")
                && text(o).contains("axis 2 (L) at -90.000 deg is outside the robot's limits [-60.0, 76.0] deg"),
            "{}",
            text(o)
        );
    }
    // On another branch than [path] configuration: the simulation would solve it as another pose.
    let (sim, _) = run(
        "BRANCH",
        &format!("PTP {{A1 0,A2 30,A3 0,A4 0,A5 60,A6 0}}\nLIN {start}\nLIN {next}\n"),
        "configuration = \"front/up/noflip\"",
    );
    assert!(!sim.status.success(), "{}", text(&sim));
    assert!(text(&sim).contains("BRANCH.src:5: joint target solved as another arm pose"), "{}", text(&sim));
    // A LIN through the robot's column (front to back at 300 mm height).
    let (_, rw) = run(
        "BASE",
        "PTP {A1 0,A2 30,A3 0,A4 0,A5 -60,A6 0}\nLIN {X 1500,Y 0,Z 300,A 0,B 90,C 0}\nLIN {X -1500,Y 0,Z 300,A 0,B 90,C 0}\n",
        "",
    );
    assert!(!rw.status.success(), "{}", text(&rw));
    assert!(
        text(&rw).contains("BASE.src:7:") && text(&rw).contains("cutting move passes through the robot base"),
        "{}",
        text(&rw)
    );
    // A LIN 4 m out.
    let (_, rw) = run(
        "REACH",
        &format!("PTP {{A1 0,A2 30,A3 0,A4 0,A5 -60,A6 0}}\nLIN {start}\nLIN {{X 4500,Y 0,Z 800,A 0,B 90,C 0}}\n"),
        "",
    );
    assert!(!rw.status.success(), "{}", text(&rw));
    assert!(text(&rw).contains("REACH.src:7:") && text(&rw).contains("cutting move leaves the robot's reach"), "{}", text(&rw));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The envelope never flags a pose the robot reaches: the TCP at random joint values inside the
/// limits (forward kinematics, Eq. 2) is never beyond the reach; points inside the column are.
#[test]
fn the_reach_envelope_holds_every_reachable_tcp() {
    use robomach_postproc::nc::motion_toolpath::RobotEnvelope;
    let robot = robomach::robot::Robot::gp225();
    let chain = robomach::kinematics::Chain::new(&robot);
    let tcp = robomach::cell::Cell::default_demo().tcp_frame();
    let env = RobotEnvelope::new(&chain, &tcp);
    let mut seed = 12345u64;
    let mut uniform = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut flagged_inside = 0;
    for _ in 0..5000 {
        let q = robomach::robot::Joints::from_fn(|i, _| {
            let [lo, hi] = robot.joints[i].limits;
            lo + (hi - lo) * uniform()
        });
        let p = chain.tool_pose(&q, &tcp).p;
        let e = env.chord_problem(&p, &p);
        assert!(!e.as_deref().is_some_and(|e| e.contains("reach")), "{q:?}: {e:?}");
        flagged_inside += usize::from(e.is_some());
    }
    assert!(flagged_inside < 5000);
    let problem = |x: f64, y: f64, z: f64| env.chord_problem(&nalgebra::Vector3::new(x, y, z), &nalgebra::Vector3::new(x, y, z));
    assert!(problem(0.2, 0.1, 0.3).is_some_and(|e| e.contains("base")), "inside the 325 mm column below 650 mm");
    assert!(problem(0.4, 0.0, 0.3).is_none() && problem(0.2, 0.0, 0.7).is_none());
    // A chord that leaves the reach is flagged; one lying out of reach as a whole (a table
    // placed too far) is left to the simulation's feasibility accounting.
    let chord = |a: [f64; 3], b: [f64; 3]| env.chord_problem(&nalgebra::Vector3::from(a), &nalgebra::Vector3::from(b));
    assert!(chord([1.5, 0.0, 0.8], [4.5, 0.0, 0.8]).is_some_and(|e| e.contains("reach")));
    assert!(problem(4.5, 0.0, 0.8).is_none());
}

/// `--in-place` keeps the file's mode and owner, refuses a read-only file unless `--force`,
/// writes a backup, and removes the temp file an interrupted write left (of a process that no
/// longer runs), but not one of a running process.
#[cfg(unix)]
#[test]
fn in_place_keeps_mode_and_owner_and_refuses_read_only_files() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let dir = scratch("in-place");
    let src = dir.join("bracket.nc");
    std::fs::copy(samples().join("gcode/bracket-finish.nc"), &src).unwrap();
    let original = std::fs::read(&src).unwrap();
    std::fs::set_permissions(&src, std::fs::Permissions::from_mode(0o640)).unwrap();
    let root = std::fs::metadata(&src).unwrap().uid() == 0;
    if root {
        std::os::unix::fs::chown(&src, Some(4321), Some(4321)).unwrap();
    }
    let stale = dir.join(".bracket.nc.tmp-999999999-0");
    let live = dir.join(format!(".bracket.nc.tmp-{}-0", std::process::id()));
    std::fs::write(&stale, b"half a program").unwrap();
    std::fs::write(&live, b"a write under way").unwrap();
    let o = robomach(&["rewrite", src.to_str().unwrap(), "--feed-scale", "0.8", "--in-place"]);
    assert!(o.status.success(), "{}", text(&o));
    let m = std::fs::metadata(&src).unwrap();
    assert_eq!(m.permissions().mode() & 0o7777, 0o640);
    if root {
        assert_eq!((m.uid(), m.gid()), (4321, 4321), "the owner is kept");
    }
    assert_eq!(std::fs::read(dir.join("bracket.nc.bak")).unwrap(), original);
    assert_ne!(std::fs::read(&src).unwrap(), original);
    assert!(!stale.exists(), "the stale temp file is removed");
    assert!(live.exists(), "a running process's temp file is kept");
    // Read-only: refused, nothing written; with --force replaced, still read-only.
    std::fs::set_permissions(&src, std::fs::Permissions::from_mode(0o444)).unwrap();
    let before = std::fs::read(&src).unwrap();
    let o = robomach(&["rewrite", src.to_str().unwrap(), "--feed-scale", "0.8", "--in-place"]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("read-only") && text(&o).contains("--force"), "{}", text(&o));
    assert_eq!(std::fs::read(&src).unwrap(), before);
    assert!(!dir.join("bracket.nc.bak.1").exists(), "no backup for a refused write");
    let o = robomach(&["rewrite", src.to_str().unwrap(), "--feed-scale", "0.8", "--in-place", "--force"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_ne!(std::fs::read(&src).unwrap(), before);
    assert_eq!(std::fs::metadata(&src).unwrap().permissions().mode() & 0o7777, 0o444);
    assert_eq!(std::fs::read(dir.join("bracket.nc.bak.1")).unwrap(), before);
    let o =
        robomach(&["rewrite", src.to_str().unwrap(), "--feed-scale", "0.8", "--force", "-o", dir.join("x.nc").to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).contains("--force"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&dir);
}
