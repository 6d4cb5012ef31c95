use super::lex::count_lines;
use super::read::values_of;
use super::*;
use crate::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
use crate::nc::{FeedSegment, InformSpeedUnit, SourceSpan};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use std::fmt::Write as _;

const POCKET: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/inform/POCKET.JBI"));
const FACE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/inform/FACE.JBI"));
const MAIN: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/inform/MAIN.JBI"));
const ROUGH: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/inform/ROUGH.JBI"));
const FINISH: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/inform/FINISH.JBI"));

const PPD: [f64; 6] = [1000.0, -1250.0, 1100.0, 800.0, -900.0, 500.0];

fn file(name: &str, text: &str) -> SourceFile {
    SourceFile { name: name.into(), path: None, text: text.into() }
}

fn opts() -> NcOptions {
    NcOptions { inform_pulses_per_degree: Some(PPD), ..NcOptions::default() }
}

fn housing() -> Vec<SourceFile> {
    vec![file("MAIN.JBI", MAIN), file("ROUGH.JBI", ROUGH), file("FINISH.JBI", FINISH)]
}

fn parse(files: Vec<SourceFile>) -> NcProgram {
    match Inform.parse(files, &opts()) {
        Ok(p) => p,
        Err(d) => panic!("{d}"),
    }
}

fn parse_err(files: Vec<SourceFile>, o: &NcOptions) -> Diagnostics {
    match Inform.parse(files, o) {
        Ok(_) => panic!("expected errors"),
        Err(d) => d,
    }
}

fn rewrite(p: &NcProgram, e: &ProgramEdits) -> Vec<SourceFile> {
    match Inform.rewrite(p, e, &opts()) {
        Ok(f) => f,
        Err(d) => panic!("{d}"),
    }
}

fn rewrite_err(p: &NcProgram, e: &ProgramEdits) -> Diagnostics {
    match Inform.rewrite(p, e, &opts()) {
        Ok(_) => panic!("expected errors"),
        Err(d) => d,
    }
}

fn text_of<'a>(p: &'a NcProgram, s: &SourceSpan) -> &'a str {
    &p.files[s.file].text[s.start..s.end]
}

fn pose(m: &Motion) -> Isometry3<f64> {
    match &m.target {
        Target::Pose { pose, .. } => *pose,
        t => panic!("expected a pose, got {t:?}"),
    }
}

fn tcp(m: &Motion) -> f64 {
    match m.feed {
        Feed::Tcp(v) => v,
        f => panic!("expected a TCP feed, got {f:?}"),
    }
}

fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The motions without their spans (what the Digital-Model uses).
fn kinematics(p: &NcProgram) -> Vec<(Interpolation, Target, Feed, FrameId, Option<FrameId>)> {
    p.motions.iter().map(|m| (m.interpolation.clone(), m.target.clone(), m.feed, m.frame.clone(), m.tool.clone())).collect()
}

/// Lines of `a` that are not in `b` (as a multiset by position: simple line diff for tests).
fn changed_lines(a: &str, b: &str) -> Vec<(usize, String, String)> {
    a.split('\n')
        .zip(b.split('\n'))
        .enumerate()
        .filter(|(_, (x, y))| x != y)
        .map(|(i, (x, y))| (i + 1, x.to_owned(), y.to_owned()))
        .collect()
}

fn job(pos: &str, inst: &str) -> String {
    format!(
        "/JOB\r\n//NAME T\r\n//POS\r\n{pos}//INST\r\n///DATE 2024/01/01 00:00\r\n///ATTR SC,RW\r\n///GROUP1 RB1\r\nNOP\r\n{inst}END\r\n"
    )
}

// ------------------------------------------------------------------------------ reading ----

#[test]
fn samples_round_trip_byte_identical() {
    for files in [vec![file("POCKET.JBI", POCKET)], vec![file("FACE.JBI", FACE)], housing()] {
        let p = parse(files.clone());
        assert_eq!(rewrite(&p, &ProgramEdits::default()), files);
        // Paging with a limit above every file is no change either.
        let e = ProgramEdits { max_lines_per_file: Some(100_000), ..ProgramEdits::default() };
        assert_eq!(rewrite(&p, &e), files);
    }
    for t in [POCKET, FACE, MAIN, ROUGH, FINISH] {
        assert!(t.contains("\r\n") && !t.replace("\r\n", "").contains('\n'), "samples use CRLF");
    }
}

#[test]
fn pocket_positions_feeds_frames_and_spans() {
    let p = parse(vec![file("POCKET.JBI", POCKET)]);
    assert_eq!(p.motions.len(), 20);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    let m0 = &p.motions[0];
    assert_eq!(m0.interpolation, Interpolation::Joint);
    assert_eq!(m0.feed, Feed::JointFraction(0.25));
    assert_eq!(m0.frame, FrameId::Number(1));
    assert_eq!(m0.tool, Some(FrameId::Number(1)));
    let m1 = &p.motions[1];
    assert_eq!(text_of(&p, &m1.statement), "MOVL C00001 V=250.0 PL=3");
    assert_eq!(text_of(&p, m1.feed_span.as_ref().unwrap()), "250.0");
    assert_eq!(text_of(&p, m1.target_span.as_ref().unwrap()), "C00001=20.000,10.000,5.000,180.0000,0.0000,0.0000");
    assert_eq!(m1.statement.line, 42);
    assert_eq!(m1.target_span.unwrap().line, 11);
    assert!((pose(m1).translation.vector - Vector3::new(0.020, 0.010, 0.005)).norm() < 1e-15);
    let r = pose(m1).rotation.to_rotation_matrix().into_inner();
    assert!((r - rx(std::f64::consts::PI)).norm() < 1e-12, "tool down: Rx = 180 deg");
    assert!((tcp(m1) - 0.25).abs() < 1e-15, "V=250.0 mm/s");
    assert!((tcp(&p.motions[2]) - 0.0083).abs() < 1e-15, "V=8.3 with odd spacing");
    let Target::Pose { configuration: Some(c), .. } = &m1.target else { panic!() };
    assert_eq!(c.raw, "1,0,0,0,0,0,0,0");
    assert_eq!(c.decoded, Some(Configuration { back: false, elbow_down: false, flip: false }));
    // MOVC: the first point of the run is the straight approach, the next ones arcs.
    assert_eq!(p.motions[3].interpolation, Interpolation::Linear);
    let Interpolation::Circular { via } = &p.motions[4].interpolation else { panic!("{:?}", p.motions[4].interpolation) };
    let Target::Pose { pose: v, .. } = via.as_ref() else { panic!() };
    let a = -67.5f64.to_radians();
    let expected = Vector3::new(0.100 + 0.010 * a.cos(), 0.020 + 0.010 * a.sin(), -0.002);
    assert!((v.translation.vector - expected).norm() < 2e-6, "{:?}", v.translation.vector);
    assert!(matches!(p.motions[5].interpolation, Interpolation::Circular { .. }));
    assert_eq!(p.motions[6].interpolation, Interpolation::Linear, "MOVL ends the run");
    assert!(matches!(p.motions[19].interpolation, Interpolation::Joint));
}

#[test]
fn orientation_is_rz_ry_rx_and_positions_are_millimetres() {
    let t = job(
        "///NPOS 1,0,0,0,0,0\r\n///TOOL 0\r\n///POSTYPE BASE\r\n///RECTAN\r\n///RCONF 0,1,1,0,0,0,0,0\r\nC00000=1250.5,-300.25,815.000,10.0000,20.0000,-30.0000\r\n",
        "MOVL C00000 V=100.0\r\n",
    );
    let p = parse(vec![file("T.JBI", &t)]);
    let m = &p.motions[0];
    assert_eq!(m.frame, FrameId::Base);
    let iso = pose(m);
    assert!((iso.translation.vector - Vector3::new(1.2505, -0.30025, 0.815)).norm() < 1e-15);
    let expected = rz(-30f64.to_radians()) * ry(20f64.to_radians()) * rx(10f64.to_radians());
    assert!((iso.rotation.to_rotation_matrix().into_inner() - expected).norm() < 1e-12);
    let Target::Pose { configuration: Some(c), .. } = &m.target else { panic!() };
    assert_eq!(c.decoded, Some(Configuration { back: true, elbow_down: true, flip: true }));
    // round trip of the convention used by the writer
    let v = values_of(&iso);
    for (a, b) in v.iter().zip([1250.5, -300.25, 815.0, 10.0, 20.0, -30.0]) {
        assert!((a - b).abs() < 1e-9, "{v:?}");
    }
}

#[test]
fn speed_unit_option_changes_the_tcp_feed() {
    let files = vec![file("POCKET.JBI", POCKET)];
    let mm = Inform.parse(files.clone(), &NcOptions::default()).unwrap();
    let cm_opts = NcOptions { inform_speed_unit: InformSpeedUnit::CentimetresPerMinute, ..NcOptions::default() };
    let cm = Inform.parse(files, &cm_opts).unwrap();
    // V=20.0: 20 mm/s = 0.02 m/s, or 20 cm/min = 0.2 m/60 s.
    assert!((tcp(&mm.motions[3]) - 0.020).abs() < 1e-15);
    assert!((tcp(&cm.motions[3]) - 0.2 / 60.0).abs() < 1e-15);
    assert_ne!(mm.motions[3].feed, cm.motions[3].feed);
    assert_eq!(mm.motions[0].feed, cm.motions[0].feed, "VJ= does not depend on the unit");
    // and the writer converts back in the same unit
    let mut e = ProgramEdits::default();
    e.feeds.insert(3, FeedEdit::Set(0.2 / 60.0 * 1.5));
    let out = Inform.rewrite(&cm, &e, &cm_opts).unwrap();
    assert!(out[0].text.contains("MOVC C00003 V=30.0 PL=3"));
}

#[test]
fn pulses_need_the_option_and_convert_to_joint_radians() {
    let d = parse_err(housing(), &NcOptions::default());
    assert_eq!(d.error_count(), 1, "{d}");
    let e = &d.0[0];
    assert_eq!((e.file.as_str(), e.line, e.column), ("MAIN.JBI", 8, 8));
    assert!(e.message.contains("inform_pulses_per_degree"), "{}", e.message);
    let p = parse(housing());
    let Target::Joints(q) = &p.motions[0].target else { panic!() };
    let pulses = [0.0, -12000.0, -8000.0, 0.0, -65000.0, 0.0];
    for i in 0..6 {
        assert!((q[i] - (pulses[i] / PPD[i]).to_radians()).abs() < 1e-15);
    }
    let bad = NcOptions { inform_pulses_per_degree: Some([1.0, 0.0, 1.0, 1.0, 1.0, 1.0]), ..NcOptions::default() };
    let d = parse_err(housing(), &bad);
    assert!(d.0[0].message.contains("non-zero"), "{d}");
}

#[test]
fn called_jobs_are_inlined_in_call_order() {
    let p = parse(housing());
    assert_eq!(p.motions.len(), 1 + 11 + 7 + 1);
    let files: Vec<usize> = p.motions.iter().map(|m| m.statement.file).collect();
    assert_eq!(&files[..2], &[0, 1]);
    assert_eq!(files[12], 2);
    assert_eq!(files[19], 0);
    assert_eq!(p.motions[1].frame, FrameId::Number(2));
    // SPEED V=30.0 is in force for the moves without V=.
    let m = &p.motions[4];
    assert_eq!(text_of(&p, &m.statement), "MOVL C00003 PL=3");
    let fs = m.feed_span.unwrap();
    assert_eq!(text_of(&p, &fs), "30.0");
    assert_eq!(fs.line, 33);
    assert!((tcp(m) - 0.030).abs() < 1e-15);
    assert_eq!(p.motions[8].interpolation, Interpolation::Spline);
    // flow is read linearly, with a warning
    assert!(
        p.warnings.iter().any(|w| w.message.contains("read linearly") && w.file == "ROUGH.JBI" && w.line == 32),
        "{:?}",
        p.warnings
    );
    // FINISH: one semicircle R25 about (150, 25)
    let Interpolation::Circular { via } = &p.motions[15].interpolation else { panic!() };
    let Target::Pose { pose: v, .. } = via.as_ref() else { panic!() };
    let c = Vector3::new(0.150, 0.025, -0.006);
    assert!(((v.translation.vector - c).norm() - 0.025).abs() < 1e-12);
    assert!(v.translation.vector.x > 0.150 + 0.01, "the via lies on the +x side, between the points");
}

#[test]
fn missing_jobs_recursion_and_uncalled_jobs() {
    let d = parse_err(vec![file("MAIN.JBI", MAIN), file("ROUGH.JBI", ROUGH)], &opts());
    assert_eq!(d.error_count(), 1, "{d}");
    assert!(d.0[0].message.contains("job FINISH is not among the given files"), "{}", d.0[0].message);
    assert_eq!((d.0[0].line, d.0[0].column), (19, 1));
    let a = job("///NPOS 0,0,0,0,0,0\r\n", "CALL JOB:B\r\n").replace("//NAME T", "//NAME A");
    let b = job("///NPOS 0,0,0,0,0,0\r\n", "CALL JOB:A\r\n").replace("//NAME T", "//NAME B");
    let d = parse_err(vec![file("A.JBI", &a), file("B.JBI", &b)], &opts());
    assert!(d.0[0].message.contains("recursive CALL (A -> B -> A)"), "{d}");
    let p = parse(vec![file("FINISH.JBI", FINISH), file("ROUGH.JBI", ROUGH)]);
    assert!(p.warnings.iter().any(|w| w.message.contains("job ROUGH is never called")));
    assert_eq!(p.motions.len(), 7);
}

#[test]
fn several_bad_lines_are_all_reported_with_file_line_col() {
    let t = job(
        "///NPOS 3,0,0,0,0,0\r\n///POSTYPE BASE\r\n///RECTAN\r\nC00000=1000.0,0.0,5x0.0,180.0,0.0,0.0\r\nC00001=1000.0,0.0,500.0,180.0,0.0\r\nC00002=1000.0,0.0,500.0,180.0,0.0,0.0\r\n",
        "MOVJ C00002 V=20.0\r\nMOVL C00009\r\nMOVL C00002\r\nMOVL C00002 V=10.0 PL=9\r\nMOVC C00002 V=5.0\r\nMOVL P001 V=10.0\r\n",
    );
    let d = parse_err(vec![file("BAD.JBI", &t)], &NcOptions::default());
    let got: Vec<(usize, usize)> = d.0.iter().map(|e| (e.line, e.column)).collect();
    assert_eq!(got, vec![(7, 19), (8, 8), (15, 13), (16, 6), (17, 12), (18, 23), (19, 1), (20, 6)], "{d}");
    assert!(d.0[0].message.contains("expected a number"));
    assert!(d.0[1].message.contains("expected 6 comma-separated values"));
    assert!(d.0[2].message.contains("MOVJ takes VJ="));
    assert!(d.0[3].message.contains("C00009 is not defined"));
    assert!(d.0[4].message.contains("expected V=<speed>"));
    assert!(d.0[5].message.contains("PL="));
    assert!(d.0[6].message.contains("at least 3 consecutive MOVC"));
    assert!(d.0[7].message.contains("position variables"));
    let shown = d.to_string();
    assert!(shown.contains("BAD.JBI:7:19: error: expected a number"), "{shown}");
    // structure errors
    let d = parse_err(vec![file("X.JBI", "JOB\r\n")], &opts());
    assert_eq!((d.0[0].line, d.0[0].column), (1, 1));
    assert!(d.0[0].message.contains("expected /JOB"));
    let d = parse_err(vec![file("X.JBI", &job("", "MOVL C00000 V=1.0\r\n").replace("END\r\n", ""))], &opts());
    assert!(d.0.iter().any(|e| e.message.contains("expected END")), "{d}");
    let d = parse_err(vec![file("X.JBI", &job("///POSTYPE TOOL\r\n", ""))], &opts());
    assert!(d.0[0].message.contains("POSTYPE TOOL"), "{d}"); // RCONF: 6 flags (NX100) are decoded, 5 are an error; lower case instructions are warned about
    let pos = "///NPOS 1,0,0,0,0,0\r\n///POSTYPE BASE\r\n///RECTAN\r\n///RCONF 0,0,1,0,0,0\r\nC00000=1000.0,0.0,500.0,180.0,0.0,0.0\r\n";
    let p = parse(vec![file("X.JBI", &job(pos, "movl C00000 V=1.0\r\nMOVL C00000 V=1.0\r\n"))]);
    let Target::Pose { configuration: Some(c), .. } = &p.motions[0].target else { panic!() };
    assert_eq!(c.decoded, Some(Configuration { back: true, elbow_down: false, flip: true }));
    assert!(p.warnings.iter().any(|w| w.message.contains("upper case") && w.line == 14), "{:?}", p.warnings);
    let d = parse_err(vec![file("X.JBI", &job(&pos.replace("0,0,1,0,0,0", "0,0,1,0,0"), ""))], &opts());
    assert!(d.0[0].message.contains("expected at least 6"), "{d}");
    // hostile input: the error list is capped
    let many = "MOVL C00042 V=1.0\r\n".repeat(500);
    let d = parse_err(vec![file("X.JBI", &job("", &many))], &opts());
    assert_eq!(d.error_count(), MAX_ERRORS + 1);
    assert!(d.0.last().unwrap().message.contains("more errors not shown"));
}

#[test]
fn motions_become_a_toolpath_with_the_arcs_on_their_circles() {
    let p = parse(vec![file("POCKET.JBI", POCKET)]);
    let robot = robomach::robot::Robot::gp225();
    let chain = robomach::kinematics::Chain::new(&robot);
    let ctx = ToolpathContext {
        robot: None,
        chain: &chain,
        tcp: robomach::robot::Frame::identity(),
        part_in_base: robomach::robot::Frame::identity(),
    };
    let v = motions_to_toolpath(&p, &ctx, 1e-6).unwrap();
    let on_arc: Vec<_> = v.iter().filter(|x| x.motion == 4 || x.motion == 5).collect();
    assert!(on_arc.len() > 10);
    for x in on_arc {
        let r = (x.position - Vector3::new(0.100, 0.020, -0.002)).norm();
        assert!((r - 0.010).abs() < 3e-6, "{r}");
    }
}

// ------------------------------------------------------------------------------ writing ----

#[test]
fn feed_set_replaces_only_that_value() {
    let p = parse(vec![file("POCKET.JBI", POCKET)]);
    let mut e = ProgramEdits::default();
    e.feeds.insert(6, FeedEdit::Set(0.0125));
    let out = rewrite(&p, &e);
    let diff = changed_lines(POCKET, &out[0].text);
    assert_eq!(diff, vec![(48, "MOVL C00006 V=20.0 PL=3\r".into(), "MOVL C00006 V=12.5 PL=3\r".into())]);
    let q = parse(out);
    for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
        if i == 6 {
            assert!((tcp(b) - 0.0125).abs() < 1e-15);
            assert_eq!(a.target, b.target);
        } else {
            assert_eq!(a, b, "motion {i}");
        }
    }
    // MOVJ cannot take a TCP feed
    let mut e = ProgramEdits::default();
    e.feeds.insert(0, FeedEdit::Set(0.01));
    let d = rewrite_err(&p, &e);
    assert!(d.0[0].message.contains("MOVJ"), "{d}");
    assert_eq!(d.0[0].line, 41);
    // a feed below the file's resolution is an error
    let mut e = ProgramEdits::default();
    e.feeds.insert(6, FeedEdit::Set(0.00001));
    assert!(rewrite_err(&p, &e).0[0].message.contains("resolution"));
}

#[test]
fn feed_set_on_an_inherited_speed_inserts_and_restores() {
    let p = parse(housing());
    let mut e = ProgramEdits::default();
    e.feeds.insert(5, FeedEdit::Set(0.012)); // MOVL C00004 PL=3, speed from SPEED V=30.0
    let out = rewrite(&p, &e);
    assert_eq!(out[0], p.files[0]);
    assert_eq!(out[2], p.files[2]);
    let diff = changed_lines(ROUGH, &out[1].text);
    assert_eq!(
        diff,
        vec![
            (35, "MOVL C00004 PL=3\r".into(), "MOVL C00004 V=12.0 PL=3\r".into()),
            (36, "MOVL C00005   PL=3\r".into(), "MOVL C00005 V=30.0   PL=3\r".into()),
        ]
    );
    let q = parse(out);
    for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
        assert_eq!(a.target, b.target);
        if i == 5 {
            assert!((tcp(b) - 0.012).abs() < 1e-15);
        } else {
            assert_eq!(a.feed, b.feed, "motion {i}");
        }
    }
    // Editing the move whose own V= the next move inherits keeps the next move's speed.
    let t = job(
        "///NPOS 3,0,0,0,0,0\r\n///POSTYPE BASE\r\n///RECTAN\r\nC00000=1000.0,0.0,500.0,180.0,0.0,0.0\r\nC00001=1100.0,0.0,500.0,180.0,0.0,0.0\r\nC00002=1200.0,0.0,500.0,180.0,0.0,0.0\r\n",
        "MOVL C00000 V=50\r\nMOVL C00001 V=20\r\nMOVL C00002\r\n",
    );
    let p = parse(vec![file("T.JBI", &t)]);
    let mut e = ProgramEdits::default();
    e.feeds.insert(1, FeedEdit::Set(0.0333));
    let out = rewrite(&p, &e);
    assert!(out[0].text.contains("MOVL C00001 V=33\r\nMOVL C00002 V=20\r\n"), "{}", out[0].text);
    let q = parse(out);
    assert_eq!(q.motions[2].feed, p.motions[2].feed);
}

#[test]
fn split_of_a_line_keeps_the_path_and_renumbers_the_points() {
    let p = parse(vec![file("FACE.JBI", FACE)]);
    let n = p.motions.len();
    let segs = vec![
        FeedSegment { end_fraction: 0.25, feed: 0.010 },
        FeedSegment { end_fraction: 0.6, feed: 0.020 },
        FeedSegment { end_fraction: 1.0, feed: 0.030 },
    ];
    let mut e = ProgramEdits::default();
    e.feeds.insert(4, FeedEdit::Split(segs));
    let out = rewrite(&p, &e);
    let t = &out[0].text;
    assert!(t.contains("///NPOS 150,0,0,0,0,0\r\n"));
    assert!(t.contains(
        "C00003=1380.000,-150.000,420.000,180.0000,0.0000,90.0000\r\nC00004=1390.000,-150.000,420.000,180.0000,0.0000,90.0000\r\nC00005=1404.000,-150.000,420.000,180.0000,0.0000,90.0000\r\nC00006=1420.000,-150.000,420.000,180.0000,0.0000,90.0000\r\n"
    ));
    assert!(t.contains("MOVL C00003 V=25.0 PL=3\r\nMOVL C00004 V=10.0 PL=3\r\nMOVL C00005 V=20.0 PL=3\r\nMOVL C00006 V=30.0 PL=3\r\nMOVL C00007 V=33.3 PL=3\r\n"), "{t}");
    // Sequential C indices, each used by one move.
    let q = parse(out.clone());
    assert_eq!(q.motions.len(), n + 2);
    let labels: Vec<String> = t.lines().filter(|l| l.starts_with('C')).map(|l| l[..6].to_owned()).collect();
    let uses: Vec<String> = t.lines().filter(|l| l.starts_with("MOV")).map(|l| l[5..11].to_owned()).collect();
    assert_eq!(labels.len(), 150);
    for (k, l) in labels.iter().enumerate() {
        assert_eq!(l, &format!("C{k:05}"));
    }
    assert_eq!(uses, labels, "each point used once, in order");
    // The path: new points on the segment at the fractions, the end unchanged.
    let (a, b) = (pose(&p.motions[3]), pose(&p.motions[4]));
    for (k, f) in [(4, 0.25), (5, 0.6)] {
        let x = pose(&q.motions[k]);
        let expected = a.translation.vector.lerp(&b.translation.vector, f);
        assert!((x.translation.vector - expected).norm() < 1e-9);
        assert!(x.rotation.angle_to(&b.rotation) < 1e-9);
    }
    assert_eq!(q.motions[6].target, p.motions[4].target);
    assert!((tcp(&q.motions[4]) - 0.010).abs() < 1e-15);
    assert!((tcp(&q.motions[5]) - 0.020).abs() < 1e-15);
    assert!((tcp(&q.motions[6]) - 0.030).abs() < 1e-15);
    // Nothing else changed.
    for i in (0..n).filter(|&i| i != 4) {
        let j = if i < 4 { i } else { i + 2 };
        assert_eq!(kinematics(&p)[i], kinematics(&q)[j], "motion {i}");
    }
    // Text outside the edited lines: only labels and NPOS differ.
    let norm = |s: &str| -> Vec<String> {
        s.lines()
            .filter(|l| !l.starts_with("///NPOS"))
            .map(|l| {
                if l.starts_with('C') || l.starts_with("MOV") {
                    l.chars().filter(|c| !c.is_ascii_digit()).collect()
                } else {
                    l.to_owned()
                }
            })
            .collect()
    };
    let (mut before, after) = (norm(FACE), norm(t));
    assert_eq!(after.len(), before.len() + 4);
    before.sort();
    let mut after_sorted = after.clone();
    after_sorted.sort();
    for l in &before {
        let k = after_sorted.iter().position(|x| x == l).unwrap();
        after_sorted.remove(k);
    }
    assert_eq!(after_sorted.len(), 4);
}

#[test]
fn split_of_an_arc_puts_the_points_on_the_circle() {
    let p = parse(housing());
    // FINISH: motions 14 (MOVC C00002, approach), 15 (MOVC C00003), 16 (MOVC C00004).
    let segs = vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }, FeedSegment { end_fraction: 1.0, feed: 0.02 }];
    let mut e = ProgramEdits::default();
    e.feeds.insert(15, FeedEdit::Split(segs.clone()));
    e.feeds.insert(14, FeedEdit::Split(segs));
    let out = rewrite(&p, &e);
    let t = &out[2].text;
    assert!(t.contains("///NPOS 9,0,0,0,0,0"));
    assert!(t.contains("MOVL C00001 V=5.0 PL=0\r\nMOVL C00002 V=10.0 PL=1\r\nMOVC C00003 V=20.0\r\nMOVC C00004 V=10.0 PL=1\r\nMOVC C00005 V=20.0\r\n"), "{t}");
    let q = parse(out);
    assert_eq!(q.motions.len(), p.motions.len() + 2);
    let c = Vector3::new(0.150, 0.025, -0.006);
    let x = pose(&q.motions[16]).translation.vector;
    assert!(((x - c).norm() - 0.025).abs() < 1e-6, "on the circle");
    let expected = c + Vector3::new(0.025 * 45f64.to_radians().sin(), -0.025 * 45f64.to_radians().cos(), 0.0);
    assert!((x - expected).norm() < 1e-6, "{x:?} at 45 deg");
    // the approach split is on its line
    let y = pose(&q.motions[14]).translation.vector;
    assert!((y - Vector3::new(0.150, -0.010, -0.006)).norm() < 1e-9);
    for k in 17..=18 {
        assert!(matches!(q.motions[k].interpolation, Interpolation::Circular { .. }));
        let Interpolation::Circular { via } = &q.motions[k].interpolation else { panic!() };
        let Target::Pose { pose: v, .. } = via.as_ref() else { panic!() };
        assert!(((v.translation.vector - c).norm() - 0.025).abs() < 1e-6);
    }
    assert_eq!(q.motions[18].target, p.motions[16].target);
}

#[test]
fn splits_that_cannot_be_exact_are_errors() {
    let p = parse(housing());
    let segs = vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }, FeedSegment { end_fraction: 1.0, feed: 0.02 }];
    for (i, what) in [(8, "MOVS"), (0, "MOVJ"), (1, "MOVJ")] {
        let mut e = ProgramEdits::default();
        e.feeds.insert(i, FeedEdit::Split(segs.clone()));
        let d = rewrite_err(&p, &e);
        assert!(d.0[0].message.contains(what), "{i}: {d}");
    }
    let mut e = ProgramEdits::default();
    e.feeds.insert(3, FeedEdit::Split(vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }]));
    assert!(rewrite_err(&p, &e).0[0].message.contains("fraction 1"));
    e.feeds.insert(
        3,
        FeedEdit::Split(vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }, FeedSegment { end_fraction: 0.4, feed: 0.01 }]),
    );
    assert!(rewrite_err(&p, &e).0[0].message.contains("increasing"));
    e.feeds.insert(99, FeedEdit::Set(0.01));
    let d = rewrite_err(&p, &e);
    assert!(d.0.iter().any(|x| x.message.contains("the program has 20 motions")));
    // A line from a PULSE position.
    let t = job(
        "///NPOS 2,0,0,0,0,0\r\n///POSTYPE PULSE\r\n///PULSE\r\nC00000=0,0,0,0,0,0\r\n///POSTYPE BASE\r\n///RECTAN\r\nC00001=1000.0,0.0,500.0,180.0,0.0,0.0\r\n",
        "MOVJ C00000 VJ=10.0\r\nMOVL C00001 V=10.0\r\n",
    );
    let p = parse(vec![file("T.JBI", &t)]);
    let mut e = ProgramEdits::default();
    e.feeds.insert(1, FeedEdit::Split(segs.clone()));
    assert!(rewrite_err(&p, &e).0[0].message.contains("PULSE"));
    // A run of four MOVC points not on one circle.
    let t = job(
        "///NPOS 5,0,0,0,0,0\r\n///POSTYPE BASE\r\n///RECTAN\r\nC00000=0.0,0.0,500.0,180.0,0.0,0.0\r\nC00001=10.0,10.0,500.0,180.0,0.0,0.0\r\nC00002=20.0,0.0,500.0,180.0,0.0,0.0\r\nC00003=40.0,20.0,500.0,180.0,0.0,0.0\r\nC00004=60.0,0.0,500.0,180.0,0.0,0.0\r\n",
        "MOVL C00000 V=10.0\r\nMOVC C00001 V=10.0\r\nMOVC C00002 V=10.0\r\nMOVC C00003 V=10.0\r\nMOVC C00004 V=10.0\r\n",
    );
    let p = parse(vec![file("T.JBI", &t)]);
    let mut e = ProgramEdits::default();
    e.feeds.insert(2, FeedEdit::Split(segs));
    assert!(rewrite_err(&p, &e).0[0].message.contains("not on one circle"));
}

#[test]
fn placement_in_a_user_frame_writes_the_frame_file_and_keeps_the_targets() {
    let p = parse(vec![file("POCKET.JBI", POCKET)]);
    let old = Isometry3::translation(1.5, -0.2, 0.6);
    let new =
        Isometry3::from_parts(Translation3::new(1.6, 0.1, 0.55), UnitQuaternion::from_euler_angles(0.0, 0.0, 90f64.to_radians()));
    let e = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..ProgramEdits::default() };
    let out = rewrite(&p, &e);
    assert_eq!(out.len(), 2);
    assert_eq!(out[0], p.files[0]);
    assert_eq!(out[1].name, "UFRAME1.txt");
    let t = &out[1].text;
    assert!(t.contains("UFRAME 1\r\nX=1600.000 Y=100.000 Z=550.000\r\nRx=0.0000 Ry=0.0000 Rz=90.0000\r\n"), "{t}");
    assert!(t.contains("ORG=1600.000,100.000,550.000\r\nXX=1600.000,200.000,550.000\r\nXY=1500.000,100.000,550.000\r\n"), "{t}");
    assert!(t.contains("previous: X=1500.000 Y=-200.000 Z=600.000"));
}

#[test]
fn placement_without_user_frame_transforms_the_base_targets() {
    let p = parse(vec![file("FACE.JBI", FACE)]);
    let old = Isometry3::from_parts(Translation3::new(1.5, 0.0, 0.42), UnitQuaternion::identity());
    let new = Isometry3::from_parts(
        Translation3::new(1.45, 0.2, 0.40),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 15f64.to_radians()),
    );
    let e = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..ProgramEdits::default() };
    let out = rewrite(&p, &e);
    assert_eq!(out.len(), 1);
    let q = parse(out.clone());
    let t = new * old.inverse();
    for (a, b) in p.motions.iter().zip(&q.motions) {
        let expected = t * pose(a);
        assert!((pose(b).translation.vector - expected.translation.vector).norm() < 1e-6);
        assert!(pose(b).rotation.angle_to(&expected.rotation) < 1e-6);
        assert_eq!(a.feed, b.feed);
        assert_eq!(a.statement.line, b.statement.line);
    }
    // only the values of the C lines changed
    for (_, x, y) in changed_lines(FACE, &out[0].text) {
        assert!(x.starts_with('C') && y.starts_with(&x[..7]), "{x} -> {y}");
    }
    // PULSE positions cannot follow
    let p = parse(housing());
    let d = rewrite_err(&p, &e);
    assert!(d.0[0].message.contains("PULSE") && d.0[0].file == "MAIN.JBI" && d.0[0].line == 8, "{d}");
}

#[test]
fn two_user_frames_cannot_be_replaced_by_one_edit() {
    let t = job(
        "///NPOS 2,0,0,0,0,0\r\n///USER 1\r\n///POSTYPE USER\r\n///RECTAN\r\nC00000=0.0,0.0,50.0,180.0,0.0,0.0\r\n///USER 2\r\nC00001=0.0,0.0,50.0,180.0,0.0,0.0\r\n",
        "MOVL C00000 V=10.0\r\nMOVL C00001 V=10.0\r\n",
    );
    let p = parse(vec![file("T.JBI", &t)]);
    assert_eq!(p.motions[1].frame, FrameId::Number(2));
    let e = ProgramEdits {
        placement: Some(PlacementEdit { old_frame: Isometry3::identity(), new_frame: Isometry3::identity() }),
        ..ProgramEdits::default()
    };
    assert!(rewrite_err(&p, &e).0[0].message.contains("user frames 1, 2"));
}

#[test]
fn paging_makes_valid_sub_jobs_with_the_same_motions() {
    for (files, n, pages) in [(vec![file("FACE.JBI", FACE)], 60, 7), (vec![file("POCKET.JBI", POCKET)], 30, 5)] {
        let p = parse(files);
        let e = ProgramEdits { max_lines_per_file: Some(n), ..ProgramEdits::default() };
        let out = rewrite(&p, &e);
        assert_eq!(out.len(), pages + 1, "{:?}", out.iter().map(|f| &f.name).collect::<Vec<_>>());
        for (k, f) in out.iter().enumerate() {
            assert!(count_lines(&f.text) <= n, "{} has {} lines", f.name, count_lines(&f.text));
            // each page is a complete job with consistent counts
            if k == 0 {
                continue;
            }
            let single = parse(vec![f.clone()]);
            let c = f.text.lines().filter(|l| l.starts_with('C')).count();
            assert!(f.text.contains(&format!("///NPOS {c},0,0,0,0,0\r\n")), "{}", f.text);
            let _ = single;
        }
        let name = p.files[0].name.trim_end_matches(".JBI");
        assert!(out[0].text.contains(&format!("NOP\r\nCALL JOB:{name}_1\r\nCALL JOB:{name}_2\r\n")), "{}", out[0].text);
        assert_eq!(out[1].name, format!("{name}_1.JBI"));
        let q = parse(out);
        assert_eq!(kinematics(&p), kinematics(&q));
    }
    // flow cannot be paged
    let p = parse(housing());
    let e = ProgramEdits { max_lines_per_file: Some(30), ..ProgramEdits::default() };
    let d = rewrite_err(&p, &e);
    assert!(d.0[0].message.contains("ROUGH") && d.0[0].message.contains("program flow"), "{d}");
    // an arc with its points does not fit in a tiny page
    let p = parse(vec![file("POCKET.JBI", POCKET)]);
    let e = ProgramEdits { max_lines_per_file: Some(20), ..ProgramEdits::default() };
    assert!(rewrite_err(&p, &e).0[0].message.contains("MOVC"));
}

#[test]
fn edits_combine_with_paging() {
    let p = parse(vec![file("FACE.JBI", FACE)]);
    let mut e = ProgramEdits { max_lines_per_file: Some(80), ..ProgramEdits::default() };
    e.feeds.insert(
        4,
        FeedEdit::Split(vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }, FeedSegment { end_fraction: 1.0, feed: 0.02 }]),
    );
    e.feeds.insert(20, FeedEdit::Set(0.015));
    let out = rewrite(&p, &e);
    let q = parse(out);
    assert_eq!(q.motions.len(), p.motions.len() + 1);
    assert!((tcp(&q.motions[21]) - 0.015).abs() < 1e-15);
    assert_eq!(q.motions[21].target, p.motions[20].target);
}

// ---------------------------------------------------------------------------- proptests ----

fn mutate(base: &str, edits: &[(usize, u8, u8)]) -> Vec<u8> {
    let mut b = base.as_bytes().to_vec();
    for &(pos, kind, byte) in edits {
        if b.is_empty() {
            break;
        }
        let i = pos % b.len();
        match kind % 3 {
            0 => b[i] = byte,
            1 => b.insert(i, byte),
            _ => {
                b.remove(i);
            }
        }
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(data in proptest::collection::vec(any::<u8>(), 0..400)) {
        fuzz_parse(&data);
        let mut with_head = b"/JOB\r\n//NAME F\r\n//POS\r\n".to_vec();
        with_head.extend(&data);
        fuzz_parse(&with_head);
    }

    #[test]
    fn mutated_samples_never_panic(
        which in 0usize..4,
        edits in proptest::collection::vec((any::<usize>(), any::<u8>(), prop_oneof![Just(b','), Just(b'='), Just(b'\n'), Just(b'C'), Just(b'.'), Just(b'-'), Just(b' '), any::<u8>()]), 1..6),
    ) {
        let base = [POCKET, FACE, ROUGH, FINISH][which];
        fuzz_parse(&mutate(base, &edits));
    }

    #[test]
    fn random_edit_sets_round_trip(
        sets in proptest::collection::btree_map(2usize..147, 0.001f64..0.05, 0..12),
        splits in proptest::collection::btree_map(2usize..147, (0.05f64..0.95, 0.001f64..0.05), 0..4),
        page in proptest::option::of(40usize..200),
    ) {
        let p = parse(vec![file("FACE.JBI", FACE)]);
        let mut e = ProgramEdits { max_lines_per_file: page, ..ProgramEdits::default() };
        for (&i, &v) in &sets {
            e.feeds.insert(i, FeedEdit::Set(v));
        }
        for (&i, &(f, v)) in &splits {
            e.feeds.insert(i, FeedEdit::Split(vec![FeedSegment { end_fraction: f, feed: v }, FeedSegment { end_fraction: 1.0, feed: v * 0.5 }]));
        }
        let out = rewrite(&p, &e);
        let q = parse(out);
        prop_assert_eq!(q.motions.len(), p.motions.len() + splits.len());
        let mut shift = 0;
        for (i, a) in p.motions.iter().enumerate() {
            if let Some(&(f, v)) = splits.get(&i) {
                let mid = &q.motions[i + shift];
                let start = pose(&p.motions[i - 1]).translation.vector;
                let expected = start.lerp(&pose(a).translation.vector, f);
                prop_assert!((pose(mid).translation.vector - expected).norm() < 1e-6);
                prop_assert!((tcp(mid) - v).abs() <= 0.5e-4 + 1e-12);
                shift += 1;
            }
            let b = &q.motions[i + shift];
            prop_assert_eq!(&a.target, &b.target);
            prop_assert_eq!(&a.interpolation, &b.interpolation);
            let wanted = if let Some(&(_, v)) = splits.get(&i) { Some(v * 0.5) } else { sets.get(&i).copied() };
            match wanted {
                Some(v) => prop_assert!((tcp(b) - v).abs() <= 0.5e-4 + 1e-12, "motion {}: {} vs {}", i, tcp(b), v),
                None => prop_assert_eq!(a.feed, b.feed, "motion {}", i),
            }
        }
    }
}

// ------------------------------------------------------------------------------ speed ----

/// A job of `lines` lines: 100 000 C points and moves using them in turn.
fn big_job(lines: usize) -> String {
    let points = 100_000.min(lines / 2);
    let moves = lines.saturating_sub(points + 15);
    let mut s = String::with_capacity(lines * 48);
    let _ = write!(
        s,
        "/JOB\r\n//NAME BIG\r\n//POS\r\n///NPOS {points},0,0,0,0,0\r\n///USER 1\r\n///TOOL 1\r\n///POSTYPE USER\r\n///RECTAN\r\n///RCONF 1,0,0,0,0,0,0,0\r\n"
    );
    for i in 0..points {
        let x = (i % 1000) as f64 * 0.5;
        let y = (i / 1000) as f64 * 2.0;
        let _ = write!(s, "C{i:05}={x:.3},{y:.3},-2.000,180.0000,0.0000,{:.4}\r\n", (i % 90) as f64);
    }
    s.push_str("//INST\r\n///DATE 2024/01/01 00:00\r\n///ATTR SC,RW\r\n///GROUP1 RB1\r\nNOP\r\n");
    for i in 0..moves {
        let _ = write!(s, "MOVL C{:05} V={:.1} PL=3\r\n", i % points.max(1), 10.0 + (i % 50) as f64);
    }
    s.push_str("END\r\n");
    s
}

#[test]
fn big_job_is_read_and_written() {
    let text = big_job(20_000);
    let p = parse(vec![file("BIG.JBI", &text)]);
    assert_eq!(p.motions.len(), 20_000 - 10_000 - 15);
    let mut e = ProgramEdits::default();
    e.feeds.insert(17, FeedEdit::Set(0.02));
    let out = rewrite(&p, &e);
    assert_eq!(changed_lines(&text, &out[0].text).len(), 1);
}

/// User and system CPU time of this process [s] (Linux; zeros elsewhere).
fn cpu_times() -> (f64, f64) {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    // after the name: state(skipped, not a number), ppid ... utime is field 14, stime 15 of the whole line
    (f.get(10).copied().unwrap_or(0.0) / 100.0, f.get(11).copied().unwrap_or(0.0) / 100.0)
}

/// `cargo test --release -p robomach-postproc --lib nc::inform::tests::throughput -- --ignored --nocapture`
#[test]
#[ignore]
fn throughput() {
    let text = big_job(1_000_000);
    let mb = text.len() as f64 / 1e6;
    let files = vec![file("BIG.JBI", &text)];
    let c0 = cpu_times();
    let t0 = std::time::Instant::now();
    let p = Inform.parse(files, &NcOptions::default()).unwrap();
    let t1 = std::time::Instant::now();
    let c1 = cpu_times();
    let out = Inform.rewrite(&p, &ProgramEdits::default(), &NcOptions::default()).unwrap();
    let t2 = std::time::Instant::now();
    let mut e = ProgramEdits::default();
    for i in (0..p.motions.len()).step_by(1000) {
        e.feeds.insert(i, FeedEdit::Set(0.0125));
    }
    let c2 = cpu_times();
    let t2b = std::time::Instant::now();
    let edited = Inform.rewrite(&p, &e, &NcOptions::default()).unwrap();
    let t3 = std::time::Instant::now();
    let c3 = cpu_times();
    assert_eq!(out[0].text.len(), text.len());
    assert_eq!(edited[0].text.len(), text.len());
    let (a, b, c) = ((t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), (t3 - t2b).as_secs_f64());
    println!(
        "{mb:.1} MB, {} lines, {} motions: parse {a:.3} s ({:.0} MB/s; user {:.2} s, system {:.2} s), rewrite unedited {b:.3} s -> parse + rewrite {:.0} MB/s",
        count_lines(&text),
        p.motions.len(),
        mb / a,
        c1.0 - c0.0,
        c1.1 - c0.1,
        mb / (a + b),
    );
    println!(
        "rewrite with {} feed edits (re-reads the jobs, no motions built): {c:.3} s ({:.0} MB/s; user {:.2} s, system {:.2} s)",
        e.feeds.len(),
        mb / c,
        c3.0 - c2.0,
        c3.1 - c2.1
    );
}
