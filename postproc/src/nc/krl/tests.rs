#![allow(clippy::unwrap_used)]
use super::*;
use crate::nc::{FeedSegment, FrameDefinition, Interpolation, Motion, NcDialect, SourceSpan, Target};
use approx::assert_relative_eq;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

macro_rules! sample {
    ($name:literal) => {
        include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/krl/", $name))
    };
}

pub(super) fn file(name: &str, text: &str) -> SourceFile {
    SourceFile { name: name.into(), path: None, text: text.into() }
}

pub(super) fn pocket() -> Vec<SourceFile> {
    vec![file("POCKET_MILL.src", sample!("POCKET_MILL.src")), file("POCKET_MILL.dat", sample!("POCKET_MILL.dat"))]
}
pub(super) fn face() -> Vec<SourceFile> {
    vec![
        file("FACE_ILF.src", sample!("FACE_ILF.src")),
        file("FACE_ILF.dat", sample!("FACE_ILF.dat")),
        file("$config.dat", sample!("$config.dat")),
    ]
}
pub(super) fn slot() -> Vec<SourceFile> {
    vec![file("SLOT_SUB.src", sample!("SLOT_SUB.src")), file("SLOT_SUB.dat", sample!("SLOT_SUB.dat"))]
}

fn parse(files: Vec<SourceFile>) -> NcProgram {
    match Krl.parse(files, &NcOptions::default()) {
        Ok(p) => p,
        Err(d) => panic!("{d}"),
    }
}

fn parse_err(files: Vec<SourceFile>) -> Diagnostics {
    match Krl.parse(files, &NcOptions::default()) {
        Ok(_) => panic!("expected errors"),
        Err(d) => d,
    }
}

fn rewrite(p: &NcProgram, e: &ProgramEdits) -> Vec<SourceFile> {
    match Krl.rewrite(p, e, &NcOptions::default()) {
        Ok(f) => f,
        Err(d) => panic!("{d}"),
    }
}

fn rewrite_err(p: &NcProgram, e: &ProgramEdits) -> Diagnostics {
    match Krl.rewrite(p, e, &NcOptions::default()) {
        Ok(_) => panic!("expected errors"),
        Err(d) => d,
    }
}

fn feeds(edits: &[(usize, FeedEdit)]) -> ProgramEdits {
    ProgramEdits { feeds: edits.iter().cloned().collect(), ..Default::default() }
}

fn stmt<'a>(p: &'a NcProgram, m: &Motion) -> &'a str {
    &p.files[m.statement.file].text[m.statement.start..m.statement.end]
}

fn span_text(p: &NcProgram, s: &SourceSpan) -> String {
    p.files[s.file].text[s.start..s.end].to_owned()
}

fn motion_at(p: &NcProgram, needle: &str) -> usize {
    p.motions.iter().position(|m| stmt(p, m).contains(needle)).unwrap_or_else(|| panic!("no motion {needle}"))
}

fn tcp(m: &Motion) -> f64 {
    match m.feed {
        Feed::Tcp(v) => v,
        other => panic!("not a TCP feed: {other:?}"),
    }
}

fn pose(m: &Motion) -> Isometry3<f64> {
    match &m.target {
        Target::Pose { pose, .. } => *pose,
        other => panic!("not a pose: {other:?}"),
    }
}

fn seg(end_fraction: f64, feed: f64) -> FeedSegment {
    FeedSegment { end_fraction, feed }
}

/// The text with the lines starting at the given byte offsets inserted (check that a rewrite
/// only inserted / replaced what it should).
fn lines_of(s: &str) -> Vec<&str> {
    s.split_inclusive('\n').collect()
}

/// Motions compared without their spans (which move when lines are inserted).
fn same_motion(a: &Motion, b: &Motion) -> bool {
    a.interpolation == b.interpolation && a.target == b.target && a.feed == b.feed && a.frame == b.frame && a.tool == b.tool
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

#[test]
fn samples_round_trip_byte_identical() {
    for files in [pocket(), face(), slot()] {
        let p = parse(files.clone());
        assert!(!p.motions.is_empty());
        assert_eq!(rewrite(&p, &ProgramEdits::default()), files);
        // a page limit the files already meet changes nothing either
        assert_eq!(rewrite(&p, &ProgramEdits { max_lines_per_file: Some(10_000), ..Default::default() }), files);
        // spans point at what they say
        for m in &p.motions {
            let s = stmt(&p, m);
            assert!(["PTP", "LIN", "CIRC"].iter().any(|k| s.to_ascii_uppercase().starts_with(k)), "{s}");
            let t = span_text(&p, m.target_span.as_ref().unwrap());
            assert!(t.starts_with('{') && t.ends_with('}'), "{t}");
        }
    }
}

#[test]
fn krl_orientation_is_z_y_x_intrinsic_in_degrees() {
    let files = vec![file("T.src", "DEF T( )\n$BASE=$NULLFRAME\n$VEL.CP=0.1\nLIN {X 100,Y -20.5,Z 3E2,A 30,B 20,C 10}\nEND\n")];
    let p = parse(files);
    let m = &p.motions[0];
    let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians());
    let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), 20f64.to_radians());
    let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), 10f64.to_radians());
    let expected: Matrix3<f64> = (rz * ry * rx).into_inner();
    let got = pose(m).rotation.to_rotation_matrix().into_inner();
    assert_relative_eq!(got, expected, epsilon = 1e-12);
    assert_relative_eq!(pose(m).translation.vector, Vector3::new(0.1, -0.0205, 0.3), epsilon = 1e-15);
    assert_eq!(m.frame, FrameId::Base);
    assert_eq!(m.interpolation, Interpolation::Linear);
    // and back
    let v = write::krl_values(&pose(m));
    for (a, b) in v.iter().zip([100.0, -20.5, 300.0, 30.0, 20.0, 10.0]) {
        assert_relative_eq!(*a, b, epsilon = 1e-9);
    }
}

#[test]
fn pocket_values_by_hand() {
    let p = parse(pocket());
    assert_eq!(p.dialect, DialectKind::Krl);
    assert_eq!(p.motions.len(), 67);
    // $BASE = {FRAME: X 1450.000,Y -320.000,Z 615.500,A 90.000,B 0.000,C 0.000}
    assert_eq!(p.frames.len(), 1);
    let FrameDefinition { id, pose: base, span } = &p.frames[0];
    assert_eq!(id, &FrameId::Name("$BASE".into()));
    assert_relative_eq!(base.translation.vector, Vector3::new(1.45, -0.32, 0.6155), epsilon = 1e-12);
    assert_relative_eq!(
        base.rotation.angle_to(&UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2)),
        0.0,
        epsilon = 1e-12
    );
    assert!(span_text(&p, span).starts_with("{FRAME: X 1450.000"));
    // home: axis target in rad, PTP at 30 %
    let home = &p.motions[0];
    assert_eq!(home.interpolation, Interpolation::Joint);
    let Target::Joints(q) = home.target else { panic!() };
    // (A2 30, A5 -60 deg: the GP225 home, inside its limits)
    assert_relative_eq!(q[1], 30f64.to_radians(), epsilon = 1e-12);
    assert_relative_eq!(q[4], -60f64.to_radians(), epsilon = 1e-12);
    assert_eq!(home.feed, Feed::JointFraction(0.3));
    assert_eq!(span_text(&p, home.feed_span.as_ref().unwrap()), "30");
    // PTP XSTART: a .dat point with S and T
    let start = &p.motions[1];
    let Target::Pose { pose: ps, configuration: Some(c) } = &start.target else { panic!() };
    assert_eq!(c.raw, "S 6,T 50");
    // S 6 = 110b: basic area (front), A3 >= phi (as the zero pose: elbow up), A5 < 0 (noflip)
    assert_eq!(c.decoded, Some(robomach::deviation::Configuration { back: false, elbow_down: false, flip: false }));
    assert_relative_eq!(ps.translation.vector, Vector3::new(0.008, 0.008, 0.05), epsilon = 1e-15);
    let ts = start.target_span.unwrap();
    assert_eq!(ts.file, 1, "target_span points into the .dat");
    assert!(span_text(&p, &ts).starts_with("{X 8.000,Y 8.000,Z 50.000"));
    assert_eq!(ts.line, 19);
    // first LIN: 0.25 m/s from "$VEL.CP = 0.25", tool down (C 180: Rx(180))
    let first = &p.motions[2];
    assert_eq!(tcp(first), 0.25);
    let fs = first.feed_span.unwrap();
    assert_eq!((span_text(&p, &fs).as_str(), fs.line), ("0.25", 38));
    assert_relative_eq!(pose(first).rotation * Vector3::z(), -Vector3::z(), epsilon = 1e-12);
    assert_eq!(first.frame, FrameId::Name("$BASE".into()));
    assert_eq!(first.tool, Some(FrameId::Name("$TOOL".into())));
    assert_eq!(first.statement.line, 41);
    // plunge at 8 mm/s, cutting at 25 mm/s
    assert_eq!(tcp(&p.motions[3]), 0.008);
    assert_eq!(tcp(&p.motions[4]), 0.025);
    // CIRC with inline aux and end
    let c = &p.motions[5];
    let Interpolation::Circular { via } = &c.interpolation else { panic!() };
    let Target::Pose { pose: v, .. } = via.as_ref() else { panic!() };
    assert_relative_eq!(v.translation.vector, Vector3::new(0.074, 0.010, -0.003), epsilon = 1e-15);
    assert_relative_eq!(pose(c).translation.vector, Vector3::new(0.072, 0.012, -0.003), epsilon = 1e-15);
    // $VEL.CP = VFINISH: a REAL of the .dat; the feed span is the name in the statement
    let fin = motion_at(&p, "lin {X 70.000");
    assert_eq!(tcp(&p.motions[fin]), 0.015);
    assert_eq!(span_text(&p, p.motions[fin].feed_span.as_ref().unwrap()), "VFINISH");
    // CIRC XAUX1, XEND1: both from the .dat
    let cd = &p.motions[fin + 1];
    assert_eq!(cd.target_span.unwrap().file, 1);
    let Interpolation::Circular { via } = &cd.interpolation else { panic!() };
    let Target::Pose { pose: v, .. } = via.as_ref() else { panic!() };
    assert_relative_eq!(v.translation.vector, Vector3::new(0.072828, 0.007172, -0.006), epsilon = 1e-15);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
}

#[test]
fn inline_form_values_by_hand() {
    let p = parse(face());
    assert_eq!(p.motions.len(), 10);
    // PTP HOME: XHOME, FHOME, PDEFAULT from $config.dat; BASE_NO 0, TOOL_NO 0
    let home = &p.motions[0];
    assert!(matches!(home.target, Target::Joints(q) if (q[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12));
    assert_eq!((home.feed, &home.frame, &home.tool), (Feed::JointFraction(1.0), &FrameId::Base, &Some(FrameId::Number(0))));
    assert_eq!(home.target_span.unwrap().file, 2);
    // PTP P1 at 50 %, base 2 and tool 3 from FDAT FP1
    let p1 = &p.motions[1];
    assert_eq!((p1.feed, &p1.frame, &p1.tool), (Feed::JointFraction(0.5), &FrameId::Number(2), &Some(FrameId::Number(3))));
    let Target::Pose { configuration: Some(c), .. } = &p1.target else { panic!() };
    // S 2 = 010b: front, elbow up, A5 >= 0 -> robomach "flip" (q5 > 0)
    assert_eq!(c.decoded, Some(robomach::deviation::Configuration { back: false, elbow_down: false, flip: true }));
    // LIN P2 at 0.2 m/s from BAS(#CP_PARAMS,0.2)
    let p2 = &p.motions[2];
    assert_eq!((tcp(p2), &p2.frame), (0.2, &FrameId::Number(2)));
    let fs = p2.feed_span.unwrap();
    assert_eq!(span_text(&p, &fs), "0.2");
    assert!(p.files[0].text[..fs.start].ends_with("BAS(#CP_PARAMS,"));
    // CIRC P4 P5 at 0.04
    let c = &p.motions[4];
    assert!(matches!(c.interpolation, Interpolation::Circular { .. }));
    assert_eq!(tcp(c), 0.04);
    // the expert line runs at the speed of the form before it
    let expert = motion_at(&p, "LIN {X -10.000");
    assert_eq!(tcp(&p.motions[expert]), 0.04);
    assert_eq!(p.motions[expert].feed_span, p.motions[expert - 1].feed_span);
    assert_eq!(p.motions[expert].frame, FrameId::Number(2));
    assert!(p.frames.is_empty());
}

#[test]
fn subprograms_arrays_and_numbered_frames() {
    let p = parse(slot());
    let lines: Vec<&str> = p.motions.iter().map(|m| stmt(&p, m)).collect();
    assert_eq!(lines.first(), Some(&"PTP  XAPPROACH"));
    assert_eq!(lines[1], "LIN SPT[1] C_DIS");
    assert_eq!(lines[5], "LIN SPT[5] C_DIS");
    assert_eq!(lines[10], "LIN XAPPROACH");
    assert_eq!(p.motions.len(), 12);
    for m in &p.motions {
        assert_eq!((&m.frame, &m.tool), (&FrameId::Number(1), &Some(FrameId::Number(2))));
    }
    assert_eq!(p.motions[0].feed, Feed::JointFraction(0.4));
    assert_eq!(tcp(&p.motions[3]), 0.012);
    assert_eq!(span_text(&p, p.motions[3].feed_span.as_ref().unwrap()), "VSLOT");
    assert_relative_eq!(pose(&p.motions[3]).translation.vector, Vector3::new(0.08, 0.015, -0.004), epsilon = 1e-15);
}

#[test]
fn diagnostics_name_file_line_column_for_every_bad_line() {
    let src = "DEF BAD( )\r\n$VEL.CP = 0.1\r\nLIN {X 1,Y 2,Z 3,A 0,B 0}\r\nLIN XNOWHERE\r\n  LIN_REL {X 10}\r\nLIN {X 1,Y 2,Z 3,A 0,B 0,C 0} C_FOO\r\nIF $IN[1] THEN\r\n$VEL.CP = -2\r\nPTP {A1 1,X 2}\r\nLIN {X 1,Y 2,Z 3,A 0,B 0,C 0,Q 1}\r\nEND\r\n";
    let d = parse_err(vec![file("BAD.src", src)]);
    let got: Vec<(usize, usize)> = d.0.iter().filter(|x| x.is_error()).map(|x| (x.line, x.column)).collect();
    assert_eq!(got, vec![(3, 25), (4, 5), (5, 3), (6, 31), (7, 1), (8, 11), (9, 5), (10, 30)], "{d}");
    let s = d.to_string();
    assert!(s.contains("BAD.src:3:25: error: missing component C"), "{s}");
    assert!(s.ends_with("8 errors"), "{s}");
    assert!(s.contains("BAD.src:4:5: error: point XNOWHERE is not declared"), "{s}");
    assert!(s.contains("LIN_REL is not supported"), "{s}");
    assert!(s.contains("IF is not supported"), "{s}");
    assert!(s.contains("expected a positive TCP velocity"), "{s}");
    assert!(s.contains("unknown component Q"), "{s}");
    // the .dat too
    let dat =
        "DEFDAT BAD\r\nDECL E6POS XP1={X 1,Y 2,Z 3,A 0,B 0,C 0\r\nDECL E6POS XP2={X 1,Y 2,Z 3,A 0,B 0,C 0,S -1}\r\nENDDAT\r\n";
    let d = parse_err(vec![file("BAD.src", "DEF BAD( )\r\nEND\r\n"), file("BAD.dat", dat)]);
    let got: Vec<(String, usize, usize)> = d.0.iter().map(|x| (x.file.clone(), x.line, x.column)).collect();
    assert_eq!(got, vec![("BAD.dat".into(), 2, 40), ("BAD.dat".into(), 3, 43)], "{d}");
}

#[test]
fn unsupported_constructs_are_clear_errors() {
    let cases = [
        ("SLIN XP1", "spline"),
        ("CIRC {X 1,Y 0,Z 0,A 0,B 0,C 0},{X 0,Y 1,Z 0,A 0,B 0,C 0}, CA 90", "circular angle"),
        ("LIN XP1:{X 1,Y 0,Z 0,A 0,B 0,C 0}", "geometric operator"),
        ("$BASE = BASE_DATA[1]:{X 1,Y 0,Z 0,A 0,B 0,C 0}", "geometric operations"),
        ("$IPO_MODE = #TCP", "external TCP"),
        ("FOR I=1 TO 3", "control flow"),
        ("LIN $POS_ACT", "system variables"),
        ("SUB(3)", "parameters"),
        ("XP1.X = 5", "full aggregate"),
        ("LIN {A1 0,A2 0,A3 0,A4 0,A5 0,A6 0}", "expected Cartesian components"),
        ("LIN XHOME", "only allowed with PTP"),
    ];
    for (line, what) in cases {
        let src = format!("DEF T( )\n$VEL.CP=0.1\n{line}\nEND\nDEF SUB( )\nEND\n");
        let dat =
            "DEFDAT T\nDECL E6POS XP1={X 1,Y 2,Z 3,A 0,B 0,C 0}\nDECL E6AXIS XHOME={A1 0,A2 0,A3 0,A4 0,A5 0,A6 0}\nENDDAT\n";
        let d = parse_err(vec![file("T.src", &src), file("T.dat", dat)]);
        let s = d.to_string();
        assert!(s.contains(what) && s.contains("T.src:3:"), "{line}: {s}");
    }
    // a CP motion needs a speed
    let d = parse_err(vec![file("T.src", "DEF T( )\nLIN {X 1,Y 2,Z 3,A 0,B 0,C 0}\nEND\n")]);
    assert!(d.to_string().contains("T.src:2:1: error: no TCP velocity in force"), "{d}");
}

#[test]
fn warnings_for_assumptions() {
    let src = "DEF T( )\nPTP {X 1,Y 2,Z 3,A 0,B 0,C 0,E1 5}\nOTHER( )\nEND\n";
    let p = parse(vec![file("T.src", src)]);
    let w: Vec<String> = p.warnings.iter().map(|w| w.to_string()).collect();
    assert!(w.iter().any(|w| w.contains("T.src:2:1: warning: no $BASE set")), "{w:?}");
    assert!(w.iter().any(|w| w.contains("no PTP velocity")), "{w:?}");
    assert!(w.iter().any(|w| w.contains("external axes")), "{w:?}");
    assert!(w.iter().any(|w| w.contains("T.src:3:1: warning: subprogram OTHER is not part")), "{w:?}");
    assert_eq!(p.motions[0].feed, Feed::JointFraction(1.0));
}

#[test]
fn status_bits() {
    use robomach::deviation::Configuration as C;
    assert_eq!(read::decode_status(2), C { back: false, elbow_down: false, flip: true });
    assert_eq!(read::decode_status(0), C { back: false, elbow_down: true, flip: true });
    assert_eq!(read::decode_status(3), C { back: true, elbow_down: true, flip: true });
    assert_eq!(read::decode_status(1), C { back: true, elbow_down: false, flip: true });
    assert_eq!(read::decode_status(6), C { back: false, elbow_down: false, flip: false });
}

// ---------------------------------------------------------------------------------------------
// Feed edits
// ---------------------------------------------------------------------------------------------

/// Re-parse `out` and check that only `changed` motions differ from `p` (by feed), in order.
fn only_feeds_changed(p: &NcProgram, out: Vec<SourceFile>, changed: &[(usize, f64)]) -> NcProgram {
    let q = parse(out);
    assert_eq!(q.motions.len(), p.motions.len());
    for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
        match changed.iter().find(|(k, _)| *k == i) {
            Some((_, v)) => {
                assert_eq!(tcp(b), *v, "motion {i}");
                let mut a2 = a.clone();
                a2.feed = b.feed;
                assert!(same_motion(&a2, b), "motion {i}");
            }
            None => assert!(same_motion(a, b), "motion {i}: {a:?} vs {b:?}"),
        }
    }
    assert_eq!(q.frames.len(), p.frames.len());
    q
}

#[test]
fn feed_set_inside_a_shared_run_inserts_and_restores() {
    let p = parse(pocket());
    let i = motion_at(&p, "LIN {X 72.000,Y 16.000,Z -3.000");
    let out = rewrite(&p, &feeds(&[(i, FeedEdit::Set(0.02))]));
    // exactly two lines more: "$VEL.CP=0.020" before, "$VEL.CP=0.025" after (style and decimals of "$VEL.CP=0.025")
    let (a, b) = (lines_of(&p.files[0].text), lines_of(&out[0].text));
    let at = a.iter().position(|l| l.starts_with("LIN {X 72.000,Y 16.000,Z -3.000")).unwrap();
    let mut expected = a.clone();
    expected.insert(at + 1, "$VEL.CP=0.025\r\n");
    expected.insert(at, "$VEL.CP=0.020\r\n");
    assert_eq!(b, expected);
    assert_eq!(out[1], p.files[1]);
    let q = only_feeds_changed(&p, out, &[(i, 0.02)]);
    assert_eq!(span_text(&q, q.motions[i].feed_span.as_ref().unwrap()), "0.020");
}

#[test]
fn feed_set_of_the_first_motion_after_an_assignment_replaces_it() {
    let p = parse(pocket());
    // the plunge is the only motion of its "$VEL.CP = 0.008": replaced in place, nothing inserted
    let plunge = 3;
    let out = rewrite(&p, &feeds(&[(plunge, FeedEdit::Set(0.0045))]));
    assert_eq!(out[0].text, p.files[0].text.replacen("$VEL.CP = 0.008    ; plunge", "$VEL.CP = 0.0045    ; plunge", 1));
    only_feeds_changed(&p, out, &[(plunge, 0.0045)]);
    // the first of a long run: value in place, the old one restored after it (same style)
    let first = 4;
    let out = rewrite(&p, &feeds(&[(first, FeedEdit::Set(0.03))]));
    let a = lines_of(&p.files[0].text);
    let at = a.iter().position(|l| l.starts_with("$VEL.CP=0.025")).unwrap();
    let mut expected = a.clone();
    expected[at] = "$VEL.CP=0.030\r\n";
    expected.insert(at + 2, "$VEL.CP=0.025\r\n");
    assert_eq!(lines_of(&out[0].text), expected);
    only_feeds_changed(&p, out, &[(first, 0.03)]);
}

#[test]
fn feed_edits_of_neighbours_share_assignments() {
    let p = parse(pocket());
    // three consecutive motions to the same value: one assignment before, one restore after
    let out = rewrite(&p, &feeds(&[(6, FeedEdit::Set(0.02)), (7, FeedEdit::Set(0.02)), (8, FeedEdit::Set(0.02))]));
    assert_eq!(line_diff(&p.files[0].text, &out[0].text), (vec![], vec!["$VEL.CP=0.020", "$VEL.CP=0.025"]));
    only_feeds_changed(&p, out, &[(6, 0.02), (7, 0.02), (8, 0.02)]);
    // different values: one assignment each, one restore
    let out = rewrite(&p, &feeds(&[(6, FeedEdit::Set(0.02)), (7, FeedEdit::Set(0.021))]));
    assert_eq!(lines_of(&out[0].text).len(), lines_of(&p.files[0].text).len() + 3);
    only_feeds_changed(&p, out, &[(6, 0.02), (7, 0.021)]);
    // an edit to the value already in force changes nothing
    let out = rewrite(&p, &feeds(&[(6, FeedEdit::Set(0.025))]));
    assert_eq!(out, p.files);
    // the last motion before the next assignment: no restore needed
    let last = motion_at(&p, "LIN {X 8.000,Y 52.000,Z -3.000");
    let out = rewrite(&p, &feeds(&[(last, FeedEdit::Set(0.02))]));
    assert_eq!(lines_of(&out[0].text).len(), lines_of(&p.files[0].text).len() + 1);
    only_feeds_changed(&p, out, &[(last, 0.02)]);
}

#[test]
fn feed_set_with_a_variable_assignment_restores_the_variable() {
    let p = parse(pocket());
    let i = motion_at(&p, "lin {X 70.000");
    let out = rewrite(&p, &feeds(&[(i, FeedEdit::Set(0.0125))]));
    let s = &out[0].text;
    assert!(s.contains("$VEL.CP = 0.0125\r\nlin {X 70.000,Y 6.000,Z -6.000,A 0.000,B 3.000,C 180.000} c_dis\r\n$VEL.CP = VFINISH\r\nCIRC XAUX1"), "{s}");
    only_feeds_changed(&p, out, &[(i, 0.0125)]);
}

#[test]
fn feed_set_of_inline_forms_updates_bas_header_and_parameters() {
    let p = parse(face());
    let i = motion_at(&p, "LIN XP3");
    let out = rewrite(&p, &feeds(&[(i, FeedEdit::Set(0.05))]));
    let expected = p.files[0]
        .text
        .replacen("LIN P3 CONT Vel=0.04 m/s", "LIN P3 CONT Vel=0.05 m/s", 1)
        .replacen("%P 1:LIN, 2:P3, 3:C_DIS C_DIS, 5:0.04,", "%P 1:LIN, 2:P3, 3:C_DIS C_DIS, 5:0.05,", 1)
        .replacen("FDAT_ACT=FP3\r\nBAS(#CP_PARAMS,0.04)", "FDAT_ACT=FP3\r\nBAS(#CP_PARAMS,0.05)", 1);
    assert_eq!(out[0].text, expected);
    assert_eq!(out[1], p.files[1]);
    only_feeds_changed(&p, out, &[(i, 0.05)]);
    // the CIRC form: its %P velocity is parameter 6
    let c = motion_at(&p, "CIRC XP4");
    let out = rewrite(&p, &feeds(&[(c, FeedEdit::Set(0.03))]));
    assert!(out[0].text.contains("4:C_DIS C_DIS, 6:0.03, 8:CPDAT2"));
    only_feeds_changed(&p, out, &[(c, 0.03)]);
    // P6's speed is shared with the expert line after the form: restored after ;ENDFOLD
    let p6 = motion_at(&p, "LIN XP6");
    let out = rewrite(&p, &feeds(&[(p6, FeedEdit::Set(0.05))]));
    assert!(out[0].text.contains("LIN XP6 C_DIS C_DIS\r\n;ENDFOLD\r\n$VEL.CP=0.04\r\n; expert line"), "{}", out[0].text);
    only_feeds_changed(&p, out, &[(p6, 0.05)]);
    // the expert line itself: set before it; the next form's BAS follows, so no restore
    let e = motion_at(&p, "LIN {X -10.000");
    let out = rewrite(&p, &feeds(&[(e, FeedEdit::Set(0.06))]));
    assert_eq!(lines_of(&out[0].text).len(), lines_of(&p.files[0].text).len() + 1);
    only_feeds_changed(&p, out, &[(e, 0.06)]);
}

#[test]
fn feed_edit_errors() {
    let p = parse(pocket());
    let d = rewrite_err(&p, &feeds(&[(0, FeedEdit::Set(0.1))]));
    assert!(d.to_string().contains("POCKET_MILL.src:31:1: error: feed edit for motion 0: a PTP motion"), "{d}");
    let d = rewrite_err(&p, &feeds(&[(4, FeedEdit::Set(-1.0))]));
    assert!(d.to_string().contains("positive TCP feed"), "{d}");
    let d = rewrite_err(&p, &feeds(&[(4, FeedEdit::Split(vec![seg(0.5, 0.01), seg(0.4, 0.01), seg(1.0, 0.01)]))]));
    assert!(d.to_string().contains("increase"), "{d}");
    let d = rewrite_err(&p, &feeds(&[(4, FeedEdit::Split(vec![seg(0.5, 0.01)]))]));
    assert!(d.to_string().contains("fraction 1"), "{d}");
    let d = rewrite_err(&p, &feeds(&[(999, FeedEdit::Set(0.01))]));
    assert!(d.to_string().contains("has 67 motions"), "{d}");
    // the first LIN starts at a PTP: fine (Cartesian XSTART); a LIN right after an axis PTP cannot be split
    let src = "DEF T( )\n$BASE=$NULLFRAME\n$VEL.CP=0.1\nBAS(#VEL_PTP,20)\nPTP {A1 0,A2 -90,A3 90,A4 0,A5 0,A6 0}\nLIN {X 1,Y 2,Z 3,A 0,B 0,C 0}\nSUB( )\nSUB( )\nEND\nDEF SUB( )\nLIN {X 5,Y 2,Z 3,A 0,B 0,C 0}\nEND\n";
    let t = parse(vec![file("T.src", src)]);
    let d = rewrite_err(&t, &feeds(&[(1, FeedEdit::Split(vec![seg(0.5, 0.01), seg(1.0, 0.02)]))]));
    assert!(d.to_string().contains("T.src:6:1: error: feed edit for motion 1: the motion starts at an axis position"), "{d}");
    let d = rewrite_err(&t, &feeds(&[(2, FeedEdit::Set(0.2))]));
    assert!(d.to_string().contains("called more than once"), "{d}");
}

// ---------------------------------------------------------------------------------------------
// Splits
// ---------------------------------------------------------------------------------------------

/// Check a split of motion `i` of `p` into `segs`: the re-parsed program has the sub-motions in
/// place of `i`, every other motion unchanged.
fn check_split(p: &NcProgram, i: usize, segs: &[FeedSegment]) -> NcProgram {
    let out = rewrite(p, &feeds(&[(i, FeedEdit::Split(segs.to_vec()))]));
    let q = parse(out);
    let n = segs.len();
    assert_eq!(q.motions.len(), p.motions.len() + n - 1);
    for k in 0..p.motions.len() {
        let new_k = if k < i {
            k
        } else if k == i {
            i + n - 1
        } else {
            k + n - 1
        };
        let (a, b) = (&p.motions[k], &q.motions[new_k]);
        if k == i {
            let mut a2 = a.clone();
            a2.feed = b.feed;
            if let Interpolation::Circular { .. } = a.interpolation {
                a2.interpolation = b.interpolation.clone(); // the aux point moves onto the last sub-arc
            }
            assert!(same_motion(&a2, b), "the split motion keeps its end point");
            assert_eq!(tcp(b), segs[n - 1].feed);
        } else {
            assert!(same_motion(a, b), "motion {k}");
        }
    }
    for (s, sub) in segs.iter().zip(&q.motions[i..i + n]) {
        assert_eq!(tcp(sub), s.feed);
        assert_eq!((&sub.frame, &sub.tool), (&p.motions[i].frame, &p.motions[i].tool));
    }
    q
}

#[test]
fn split_lin_keeps_the_straight_path() {
    let p = parse(pocket());
    let i = motion_at(&p, "LIN {X 72.000,Y 16.000,Z -3.000");
    let segs = [seg(0.25, 0.02), seg(0.5, 0.015), seg(1.0, 0.03)];
    let q = check_split(&p, i, &segs);
    let (a, b) = (pose(&p.motions[i - 1]).translation.vector, pose(&p.motions[i]).translation.vector);
    for (s, sub) in segs.iter().zip(&q.motions[i..i + 3]) {
        let x = pose(sub).translation.vector;
        let f = (x - a).norm() / (b - a).norm();
        assert_relative_eq!(f, s.end_fraction, epsilon = 1e-5);
        assert!((x - a).cross(&(b - a)).norm() / (b - a).norm() < 1e-6, "on the segment");
    }
    // with a changing orientation: slerp, and lower-case keywords kept
    let j = motion_at(&p, "LIN {X 74.000,Y 50.000");
    let q = check_split(&p, j, &[seg(0.5, 0.01), seg(1.0, 0.012)]);
    let (r0, r1) = (pose(&p.motions[j - 1]).rotation, pose(&p.motions[j]).rotation);
    let mid = pose(&q.motions[j]).rotation;
    assert_relative_eq!(mid.angle_to(&r0), r0.angle_to(&r1) / 2.0, epsilon = 1e-4);
    assert_relative_eq!(mid.angle_to(&r1), r0.angle_to(&r1) / 2.0, epsilon = 1e-4);
    let k = motion_at(&p, "lin {X 70.000");
    let out = rewrite(&p, &feeds(&[(k, FeedEdit::Split(vec![seg(0.3, 0.01), seg(1.0, 0.012)]))]));
    assert!(out[0].text.contains("$VEL.CP = 0.010\r\nlin {X 28.000,Y 6.000,Z -6.000,A 0.0000,B 3.0000,C 180.0000} c_dis\r\n$VEL.CP = 0.012\r\nlin {X 70.000"), "{}", out[0].text);
}

#[test]
fn split_circ_stays_on_the_circle() {
    let p = parse(pocket());
    for needle in ["CIRC {X 74.000,Y 18.000,Z -3.000", "CIRC XAUX1"] {
        let i = motion_at(&p, needle);
        let start = pose(&p.motions[i - 1]).translation.vector;
        let end = pose(&p.motions[i]).translation.vector;
        let Interpolation::Circular { via } = &p.motions[i].interpolation else { panic!() };
        let Target::Pose { pose: via, .. } = via.as_ref() else { panic!() };
        let arc = write::Arc::through(&start, &via.translation.vector, &end).unwrap();
        let c = arc.centre();
        let r = (start - c).norm();
        let segs = [seg(0.2, 0.01), seg(0.7, 0.02), seg(1.0, 0.015)];
        let q = check_split(&p, i, &segs);
        let mut prev = start;
        let full = (end - c).angle(&(start - c));
        for (s, sub) in segs.iter().zip(&q.motions[i..i + 3]) {
            let Interpolation::Circular { via } = &sub.interpolation else { panic!() };
            let Target::Pose { pose: v, .. } = via.as_ref() else { panic!() };
            for x in [pose(sub).translation.vector, v.translation.vector] {
                assert_relative_eq!((x - c).norm(), r, epsilon = 2e-6);
            }
            let x = pose(sub).translation.vector;
            if needle.starts_with("CIRC {") {
                // a half circle: the angle from the start is the fraction of 180 degrees
                // (coordinates written with 3 decimals on a 2 mm radius)
                assert_relative_eq!((x - c).angle(&(start - c)), s.end_fraction * std::f64::consts::PI, epsilon = 1e-3);
            } else {
                assert_relative_eq!((x - c).angle(&(start - c)), s.end_fraction * full, epsilon = 1e-3);
            }
            assert!((x - prev).norm() > 0.0);
            prev = x;
        }
    }
}

#[test]
fn split_of_an_inline_form_motion_stays_in_its_fold() {
    let p = parse(face());
    let i = motion_at(&p, "LIN XP3");
    let q = check_split(&p, i, &[seg(0.5, 0.03), seg(1.0, 0.05)]);
    let t = &q.files[0].text;
    let k = t.find("FDAT_ACT=FP3\r\n").unwrap();
    assert!(t[k..].starts_with("FDAT_ACT=FP3\r\nBAS(#CP_PARAMS,0.05)\r\nSET_CD_PARAMS (0)\r\n$VEL.CP=0.03\r\nLIN {X 45.000,Y 5.000,Z 0.000,A 0.0000,B 0.0000,C 180.0000,E1 0.000,E2 0.000,E3 0.000,E4 0.000,E5 0.000,E6 0.000} C_DIS\r\n$VEL.CP=0.05\r\nLIN XP3 C_DIS C_DIS\r\n;ENDFOLD\r\n;FOLD CIRC"), "{}", &t[k..k + 400]);
}

// ---------------------------------------------------------------------------------------------
// Placement
// ---------------------------------------------------------------------------------------------

fn placement(old: Isometry3<f64>, new: Isometry3<f64>) -> ProgramEdits {
    ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..Default::default() }
}

fn some_frame() -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(1.2, 0.3, 0.55), UnitQuaternion::from_euler_angles(0.01, -0.02, 1.2))
}

#[test]
fn placement_rewrites_the_base_frame_literal() {
    let p = parse(pocket());
    let old = p.frames[0].pose;
    let new = some_frame();
    let out = rewrite(&p, &placement(old, new));
    // only the $BASE line changed
    let (a, b) = (lines_of(&p.files[0].text), lines_of(&out[0].text));
    assert_eq!(a.len(), b.len());
    let diff: Vec<usize> = (0..a.len()).filter(|&k| a[k] != b[k]).collect();
    assert_eq!(diff.len(), 1);
    assert!(b[diff[0]].starts_with("$BASE = {FRAME: X 1200.000,Y 300.000,Z 550.000,A "), "{}", b[diff[0]]);
    assert_eq!(out[1], p.files[1]);
    let q = parse(out);
    assert!((q.frames[0].pose.translation.vector - new.translation.vector).norm() < 1e-6);
    assert!(q.frames[0].pose.rotation.angle_to(&new.rotation) < 1e-6, "{}", q.frames[0].pose.rotation.angle_to(&new.rotation));
    for (x, y) in p.motions.iter().zip(&q.motions) {
        assert!(same_motion(x, y));
    }
    // moving by D: a base that is not the old frame moves with it
    let d = Isometry3::translation(0.1, 0.0, 0.0);
    let q = parse(rewrite(&p, &placement(Isometry3::identity(), d)));
    assert!((q.frames[0].pose.translation.vector - (old.translation.vector + Vector3::new(0.1, 0.0, 0.0))).norm() < 1e-9);
}

#[test]
fn placement_inserts_base_after_controller_frame_selections() {
    let new = some_frame();
    for (files, selections) in [(face(), 7usize), (slot(), 1)] {
        let p = parse(files);
        let out = rewrite(&p, &placement(Isometry3::identity(), new));
        let (removed, added) = line_diff(&p.files[0].text, &out[0].text);
        assert!(removed.is_empty());
        assert_eq!(added.len(), selections);
        assert!(added.iter().all(|l| l.trim_start().starts_with("$BASE={FRAME: X 1200.000")), "{added:?}");
        assert!(
            out[0].text.contains("$BASE={FRAME: X 1200.000,Y 300.000,Z 550.000,A 68.7549,B -1.1459,C 0.5730}"),
            "{}",
            out[0].text
        );
        let q = parse(out);
        for (x, y) in p.motions.iter().zip(&q.motions) {
            assert_eq!(x.target, y.target);
            match (&x.frame, &y.frame) {
                (FrameId::Number(_), FrameId::Name(n)) => {
                    let f = q.frames.iter().find(|f| f.id == FrameId::Name(n.clone())).unwrap();
                    assert!((f.pose.translation.vector - new.translation.vector).norm() < 1e-6);
                    assert!(f.pose.rotation.angle_to(&new.rotation) < 1e-4);
                }
                (a, b) => assert_eq!(a, b, "axis targets keep their frame"),
            }
        }
    }
}

#[test]
fn placement_transforms_targets_in_the_robot_base() {
    let src = "DEF T( )\r\n$VEL.CP=0.1\r\nBAS(#VEL_PTP,20)\r\nPTP {A1 0,A2 -90,A3 90,A4 0,A5 0,A6 0}\r\nPTP XP1\r\nLIN {X 1000.0,Y 200.0,Z 300.0,A 0.0,B 90.0,C 0.0} C_DIS\r\nCIRC XP2, {X 1000.0,Y 300.0,Z 300.0,A 0.0,B 90.0,C 0.0}\r\nLIN XP1\r\nPTP {A1 0,A2 -90,A3 90,A4 0,A5 0,A6 0}\r\nEND\r\n";
    let dat = "DEFDAT T\r\nDECL E6POS XP1={X 900.0,Y 200.0,Z 400.0,A 0.0,B 90.0,C 0.0,S 2,T 10}\r\nDECL E6POS XP2={X 1050.0,Y 250.0,Z 300.0,A 10.0,B 90.0,C 0.0}\r\nENDDAT\r\n";
    let p = parse(vec![file("T.src", src), file("T.dat", dat)]);
    let old = Isometry3::translation(1.0, 0.0, 0.0);
    let new = some_frame();
    let d = new * old.inverse();
    let out = rewrite(&p, &placement(old, new));
    assert!(out[1].text.contains(",S 2,T 10}"), "S and T kept");
    let q = parse(out);
    for (x, y) in p.motions.iter().zip(&q.motions) {
        match (&x.target, &y.target) {
            (Target::Joints(a), Target::Joints(b)) => assert_eq!(a, b),
            (Target::Pose { pose: a, .. }, Target::Pose { pose: b, .. }) => {
                let e = d * a;
                assert!((e.translation.vector - b.translation.vector).norm() < 1e-6, "{e} vs {b}");
                assert!(e.rotation.angle_to(&b.rotation) < 1e-6);
            }
            _ => panic!(),
        }
        if let (Interpolation::Circular { via: a }, Interpolation::Circular { via: b }) = (&x.interpolation, &y.interpolation) {
            let (Target::Pose { pose: a, .. }, Target::Pose { pose: b, .. }) = (a.as_ref(), b.as_ref()) else { panic!() };
            assert!(((d * a).translation.vector - b.translation.vector).norm() < 1e-6);
        }
    }
    // an axis target between Cartesian motions cannot follow
    let bad = src.replacen("CIRC XP2", "PTP {A1 10,A2 -90,A3 90,A4 0,A5 0,A6 0}\r\nCIRC XP2", 1);
    let p = parse(vec![file("T.src", &bad), file("T.dat", dat)]);
    let d = rewrite_err(&p, &placement(old, new));
    assert!(d.to_string().contains("T.src:7:1: error: motion 3 has an axis target between Cartesian motions"), "{d}");
}

// ---------------------------------------------------------------------------------------------
// Pages
// ---------------------------------------------------------------------------------------------

fn check_pages(files: Vec<SourceFile>, n: usize) -> Vec<SourceFile> {
    let p = parse(files);
    let out = rewrite(&p, &ProgramEdits { max_lines_per_file: Some(n), ..Default::default() });
    for f in &out {
        assert!(f.text.lines().count() <= n, "{} has {} lines", f.name, f.text.lines().count());
        assert!(f.text.ends_with("\r\n"));
    }
    let q = parse(out.clone());
    assert_eq!(q.motions.len(), p.motions.len());
    for (a, b) in p.motions.iter().zip(&q.motions) {
        assert!(same_motion(a, b), "{a:?} vs {b:?}");
    }
    assert_eq!(
        q.frames.iter().map(|f| (&f.id, f.pose)).collect::<Vec<_>>(),
        p.frames.iter().map(|f| (&f.id, f.pose)).collect::<Vec<_>>()
    );
    out
}

#[test]
fn pages_are_complete_programs_called_from_the_main_program() {
    let out = check_pages(pocket(), 40);
    let names: Vec<&str> = out.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "POCKET_MILL.src",
            "POCKET_MILL.dat",
            "POCKET_MILL_1.src",
            "POCKET_MILL_1.dat",
            "POCKET_MILL_2.src",
            "POCKET_MILL_2.dat",
            "POCKET_MILL_3.src",
            "POCKET_MILL_3.dat",
            "POCKET_MILL_4.src",
            "POCKET_MILL_4.dat"
        ]
    );
    assert!(out[0].text.contains("\r\nPOCKET_MILL_1( )\r\nPOCKET_MILL_2( )\r\nPOCKET_MILL_3( )\r\nPOCKET_MILL_4( )\r\nEND\r\n"));
    assert!(out[2].text.starts_with("&ACCESS RVP\r\n&REL 3\r\n"));
    assert!(out[3].text.contains("DEFDAT POCKET_MILL_1\r\nEXT  BAS (BAS_COMMAND  :IN,REAL  :IN )\r\nDECL E6POS XSTART="));
    assert!(!out[1].text.contains("XSTART"), "moved out of the main .dat");
    // each page is a complete program with its .dat (speeds, base and tool carry over from the
    // main program: system variables are global)
    for k in 1..=4 {
        let (s, d) = (&out[2 * k].text, &out[2 * k + 1].text);
        assert!(s.contains(&format!("\r\nDEF POCKET_MILL_{k}( )\r\n")) && s.ends_with("\r\nEND\r\n"), "{s}");
        assert!(d.contains(&format!("\r\nDEFDAT POCKET_MILL_{k}\r\n")) && d.ends_with("\r\nENDDAT\r\n"), "{d}");
        let mut sink = read::Sink::new(&out[2 * k..2 * k + 2]);
        let parsed = read::parse_modules(&out[2 * k..2 * k + 2], &mut sink, false);
        assert!(sink.errors.is_empty() && parsed.modules.len() == 1, "{:?}", sink.errors);
    }
    check_pages(face(), 30);
    // edits and pages together
    let p = parse(pocket());
    let out = rewrite(
        &p,
        &ProgramEdits {
            max_lines_per_file: Some(45),
            feeds: [(10, FeedEdit::Set(0.02))].into_iter().collect(),
            ..Default::default()
        },
    );
    let q = parse(out);
    assert_eq!(tcp(&q.motions[10]), 0.02);
    assert_eq!(tcp(&q.motions[11]), 0.025);
}

#[test]
fn paging_errors() {
    let p = parse(slot());
    let d = rewrite_err(&p, &ProgramEdits { max_lines_per_file: Some(20), ..Default::default() });
    assert!(d.to_string().contains("local subprogram SLOT_A"), "{d}");
    let p = parse(pocket());
    let d = rewrite_err(&p, &ProgramEdits { max_lines_per_file: Some(12), ..Default::default() });
    assert!(d.to_string().contains("too small"), "{d}");
}

// ---------------------------------------------------------------------------------------------
// Robustness
// ---------------------------------------------------------------------------------------------

#[test]
fn hostile_inputs_are_bounded() {
    // deep recursion
    let d = parse_err(vec![file("R.src", "DEF R( )\nR( )\nEND\n")]);
    assert!(d.to_string().contains("nested deeper"), "{d}");
    // exponential call tree
    let mut src = String::from("DEF E( )\n$BASE=$NULLFRAME\n$VEL.CP=0.1\nS0( )\nEND\n");
    for k in 0..30 {
        src.push_str(&format!("DEF S{k}( )\nS{}( )\nS{}( )\nEND\n", k + 1, k + 1));
    }
    src.push_str("DEF S30( )\nLIN {X 1,Y 2,Z 3,A 0,B 0,C 0}\nEND\n");
    let t = std::time::Instant::now();
    let d = parse_err(vec![file("E.src", &src)]);
    assert!(d.to_string().contains("too large"), "{d}");
    assert!(t.elapsed().as_secs_f64() < 30.0);
    // many errors stop at the cap
    let bad = "DEF B( )\n".to_string() + &"LIN ?\n".repeat(1000) + "END\n";
    let d = parse_err(vec![file("B.src", &bad)]);
    assert_eq!(d.error_count(), MAX_ERRORS + 1);
    // a huge line does not make huge diagnostics
    let long = format!("DEF L( )\nLIN {}\nEND\n", "{".repeat(100_000));
    let d = parse_err(vec![file("L.src", &long)]);
    assert!(d.to_string().len() < 10_000);
    // empty and garbage
    parse_err(vec![file("x.src", "")]);
    parse_err(vec![file("x.dat", "DEFDAT X\nENDDAT\n")]);
    fuzz_parse(b"DEF A( )\n$VEL.CP=1\nLIN {X 1,Y 2,Z 3,A 0,B 0,C 0}\nEND\n\0DEFDAT A\nENDDAT\n");
}

fn sample_bytes() -> Vec<Vec<u8>> {
    [pocket(), face(), slot()].iter().map(|f| format!("{}\0{}", f[0].text, f[1].text).into_bytes()).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(data in proptest::collection::vec(any::<u8>(), 0..400)) {
        fuzz_parse(&data);
    }

    #[test]
    fn mutated_samples_never_panic(which in 0usize..3, edits in proptest::collection::vec((any::<u16>(), any::<u8>(), 0u8..3), 1..8)) {
        let mut data = sample_bytes()[which].clone();
        for (pos, byte, op) in edits {
            let k = pos as usize % (data.len() + 1);
            match op {
                0 => data.insert(k, byte),
                1 if k < data.len() => { data.remove(k); }
                _ if k < data.len() => data[k] = byte,
                _ => {}
            }
        }
        fuzz_parse(&data);
    }

    #[test]
    fn random_edit_sets_round_trip(
        which in 0usize..3,
        picks in proptest::collection::vec((any::<u16>(), 1u32..400, 0u8..4), 0..8),
        place in any::<bool>(),
    ) {
        let files = [pocket(), face(), slot()][which].clone();
        let p = parse(files.clone());
        let mut edits = std::collections::BTreeMap::new();
        for (i, v, kind) in picks {
            let i = i as usize % p.motions.len();
            let m = &p.motions[i];
            if matches!(m.interpolation, Interpolation::Joint) {
                continue;
            }
            let v = v as f64 * 1e-4;
            let e = match kind {
                0 | 1 => FeedEdit::Set(v),
                2 => FeedEdit::Split(vec![seg(0.5, v), seg(1.0, v * 1.5)]),
                _ => FeedEdit::Split(vec![seg(0.1, v * 0.5), seg(0.6, v), seg(1.0, v * 2.0)]),
            };
            edits.insert(i, e);
        }
        let placement = place.then(|| PlacementEdit { old_frame: Isometry3::identity(), new_frame: some_frame() });
        let out = rewrite(&p, &ProgramEdits { feeds: edits.clone(), placement, ..Default::default() });
        // only speed, motion, inline-form and base lines are touched; the .dat files not at all
        for (a, b) in files.iter().zip(&out) {
            let (removed, added) = line_diff(&a.text, &b.text);
            for l in &removed {
                let l = l.trim_start();
                prop_assert!(["$VEL.CP", "BAS(#CP_PARAMS", ";FOLD ", "$BASE", "CIRC "].iter().any(|k| l.starts_with(k)), "removed {:?}", l);
            }
            for l in &added {
                let l = l.trim_start();
                prop_assert!(["$VEL.CP", "BAS(#CP_PARAMS", ";FOLD ", "$BASE", "CIRC ", "LIN ", "lin "].iter().any(|k| l.starts_with(k)), "added {:?}", l);
            }
            if a.name.ends_with(".dat") {
                prop_assert!(removed.is_empty() && added.is_empty());
            }
        }
        let q = parse(out);
        let mut k = 0;
        for (i, m) in p.motions.iter().enumerate() {
            match edits.get(&i) {
                None => {
                    prop_assert_eq!(&m.target, &q.motions[k].target);
                    prop_assert_eq!(m.feed, q.motions[k].feed, "motion {}", i);
                    if !place {
                        prop_assert!(same_motion(m, &q.motions[k]), "motion {}", i);
                    }
                    k += 1;
                }
                Some(FeedEdit::Set(v)) => {
                    prop_assert!((tcp(&q.motions[k]) - v).abs() < 1e-9 * v.max(1.0));
                    prop_assert_eq!(&m.target, &q.motions[k].target);
                    k += 1;
                }
                Some(FeedEdit::Corrected(_)) => unreachable!("the strategy makes no target corrections"),
                Some(FeedEdit::Split(s)) => {
                    for (sub, sg) in q.motions[k..k + s.len()].iter().zip(s) {
                        prop_assert!((tcp(sub) - sg.feed).abs() < 1e-9);
                    }
                    k += s.len();
                    prop_assert_eq!(&m.target, &q.motions[k - 1].target);
                }
            }
        }
        prop_assert_eq!(k, q.motions.len());
    }
}

/// Lines removed from `a` and added in `b` (longest common subsequence of lines; a line that is
/// both removed and added, i.e. the alignment moved it, counts as unchanged).
fn line_diff<'x>(a: &'x str, b: &'x str) -> (Vec<&'x str>, Vec<&'x str>) {
    let (a, b): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    let mut l = vec![vec![0u32; b.len() + 1]; a.len() + 1];
    for i in (0..a.len()).rev() {
        for j in (0..b.len()).rev() {
            l[i][j] = if a[i] == b[j] { l[i + 1][j + 1] + 1 } else { l[i + 1][j].max(l[i][j + 1]) };
        }
    }
    let (mut i, mut j, mut removed, mut added) = (0, 0, Vec::new(), Vec::new());
    while i < a.len() || j < b.len() {
        if i < a.len() && j < b.len() && a[i] == b[j] {
            i += 1;
            j += 1;
        } else if j < b.len() && (i == a.len() || l[i][j + 1] >= l[i + 1][j]) {
            added.push(b[j]);
            j += 1;
        } else {
            removed.push(a[i]);
            i += 1;
        }
    }
    let mut kept_removed = Vec::new();
    for r in removed {
        match added.iter().position(|x| *x == r) {
            Some(k) => {
                added.remove(k);
            }
            None => kept_removed.push(r),
        }
    }
    (kept_removed, added)
}

#[test]
fn replaced_numbers_stay_separate_from_names() {
    // "Y-320.0" (no space) is valid KRL: a positive replacement must not read "Y1521.6"
    let src = "DEF T( )\n$BASE = {X 1450.0,Y-320.0,Z 615.5,A 90.0,B 0,C 0}\n$VEL.CP=0.1\nLIN {X 1,Y 2,Z 3,A 0,B 0,C 0}\nEND\n";
    let p = parse(vec![file("T.src", src)]);
    let out = rewrite(&p, &placement(Isometry3::identity(), Isometry3::translation(0.0, 2.0, 0.0)));
    assert!(out[0].text.contains(",Y 1680.000,"), "{}", out[0].text);
    parse(out);
}

#[test]
fn split_and_placement_together_in_the_robot_base() {
    let src = "DEF T( )\r\n$VEL.CP=0.1\r\nLIN {X 1000.0,Y 200.0,Z 300.0,A 0.0,B 90.0,C 0.0} C_DIS\r\nLIN {X 1100.0,Y 200.0,Z 300.0,A 0.0,B 90.0,C 0.0}\r\nCIRC {X 1150.0,Y 250.0,Z 300.0,A 0.0,B 90.0,C 0.0}, {X 1100.0,Y 300.0,Z 300.0,A 0.0,B 90.0,C 0.0}\r\nEND\r\n";
    let p = parse(vec![file("T.src", src)]);
    let (old, new) = (Isometry3::translation(1.0, 0.0, 0.0), some_frame());
    let d = new * old.inverse();
    let edits = ProgramEdits {
        feeds: [
            (1, FeedEdit::Split(vec![seg(0.5, 0.05), seg(1.0, 0.1)])),
            (2, FeedEdit::Split(vec![seg(0.5, 0.05), seg(1.0, 0.1)])),
        ]
        .into_iter()
        .collect(),
        placement: Some(PlacementEdit { old_frame: old, new_frame: new }),
        ..Default::default()
    };
    let q = parse(rewrite(&p, &edits));
    assert_eq!(q.motions.len(), 5);
    let moved = |m: &Motion| d * pose(m);
    // the intermediate point is in the middle of the moved segment
    let (a, b) = (moved(&p.motions[0]).translation.vector, moved(&p.motions[1]).translation.vector);
    assert!((pose(&q.motions[1]).translation.vector - (a + b) / 2.0).norm() < 1e-6);
    assert!((pose(&q.motions[2]).translation.vector - b).norm() < 1e-6);
    // the arc halves stay on the moved circle
    let Interpolation::Circular { via } = &p.motions[2].interpolation else { panic!() };
    let Target::Pose { pose: v, .. } = via.as_ref() else { panic!() };
    let arc = write::Arc::through(&b, &(d * v).translation.vector, &moved(&p.motions[2]).translation.vector).unwrap();
    let r = (b - arc.centre()).norm();
    for m in &q.motions[3..5] {
        let Interpolation::Circular { via } = &m.interpolation else { panic!() };
        let Target::Pose { pose: v, .. } = via.as_ref() else { panic!() };
        for x in [pose(m).translation.vector, v.translation.vector] {
            assert!(((x - arc.centre()).norm() - r).abs() < 2e-6);
        }
    }
    assert!((pose(&q.motions[4]).translation.vector - moved(&p.motions[2]).translation.vector).norm() < 1e-6);
}

// ---------------------------------------------------------------------------------------------
// Speed
// ---------------------------------------------------------------------------------------------

fn big_program(n: usize) -> Vec<SourceFile> {
    let mut src = String::with_capacity(n * 70);
    src.push_str("&ACCESS RVP\r\nDEF BIG( )\r\n$BASE = {FRAME: X 1450.000,Y -320.000,Z 615.500,A 90.000,B 0.000,C 0.000}\r\nBAS(#VEL_PTP,30)\r\nPTP XSTART\r\n$VEL.CP=0.025\r\n");
    let mut dat = String::from("DEFDAT BIG\r\nDECL E6POS XSTART={X 0.0,Y 0.0,Z 50.0,A 0.0,B 0.0,C 180.0,S 6,T 50}\r\n");
    for k in 0..n {
        let x = (k % 1000) as f64 * 0.1;
        let y = (k / 1000) as f64 * 0.5;
        if k % 50 == 25 {
            src.push_str(&format!("CIRC {{X {:.3},Y {:.3},Z -3.000,A 0.000,B 0.000,C 180.000}},{{X {:.3},Y {:.3},Z -3.000,A 0.000,B 0.000,C 180.000}} C_DIS\r\n", x + 1.0, y + 1.0, x, y + 2.0));
        } else if k % 100 == 0 {
            src.push_str(&format!("LIN XP{k} C_DIS\r\n$VEL.CP = 0.0{}\r\n", 20 + k % 7));
            dat.push_str(&format!("DECL E6POS XP{k}={{X {x:.3},Y {y:.3},Z -3.000,A 0.000,B 0.000,C 180.000,S 6,T 50,E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}\r\n"));
        } else {
            src.push_str(&format!("LIN {{X {x:.3},Y {y:.3},Z -3.000,A 0.000,B 0.000,C 180.000}} C_DIS\r\n"));
        }
    }
    src.push_str("END\r\n");
    dat.push_str("ENDDAT\r\n");
    vec![file("BIG.src", &src), file("BIG.dat", &dat)]
}

#[test]
fn big_program_round_trips() {
    let files = big_program(5_000);
    let p = parse(files.clone());
    assert_eq!(p.motions.len(), 5_001);
    assert_eq!(rewrite(&p, &ProgramEdits::default()), files);
    let edits = feeds(&[(100, FeedEdit::Set(0.01)), (2_000, FeedEdit::Split(vec![seg(0.5, 0.01), seg(1.0, 0.02)]))]);
    let q = parse(rewrite(&p, &edits));
    assert_eq!(q.motions.len(), 5_002);
}

/// CPU time of this thread [s] (Linux; wall time elsewhere), so that a loaded machine does not
/// distort the figure.
fn cpu_seconds(wall: std::time::Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|n| n.parse::<f64>().ok()))
        .map_or_else(|| wall.elapsed().as_secs_f64(), |ns| ns * 1e-9)
}

/// `cargo test --release -p robomach-postproc krl::tests::speed -- --ignored --nocapture`
#[test]
#[ignore]
fn speed() {
    println!(
        "sizes: Motion {} B, MotionExtra {} B, statement {} B, point {} B",
        std::mem::size_of::<Motion>(),
        std::mem::size_of::<read::MotionExtra>(),
        read::STMT_SIZE,
        std::mem::size_of::<read::PointVal>()
    );
    let n = std::env::var("KRL_SPEED_MOTIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(1_000_000usize);
    let files = big_program(n);
    let bytes: usize = files.iter().map(|f| f.text.len()).sum();
    let mb = bytes as f64 / 1e6;
    let edits = feeds(&[(n / 2, FeedEdit::Set(0.01))]);
    for _ in 0..2 {
        let input = files.clone();
        let w = std::time::Instant::now();
        let c0 = cpu_seconds(w);
        let p = parse(input);
        let (c1, w1) = (cpu_seconds(w), w.elapsed().as_secs_f64());
        let out = rewrite(&p, &edits);
        let (c2, w2) = (cpu_seconds(w), w.elapsed().as_secs_f64());
        assert_eq!(out.len(), 2);
        drop(p);
        println!(
            "{mb:.1} MB: CPU time: parse {:.0} MB/s, rewrite with an edit (re-reads the program) {:.0} MB/s, parse + rewrite {:.0} MB/s (wall: {:.0} MB/s)",
            mb / (c1 - c0),
            mb / (c2 - c1),
            mb / (c2 - c0),
            mb / w2.max(w1)
        );
    }
}

/// Long mutation fuzzing of the samples (parse, rewrite without and with edits):
/// `cargo test -p robomach-postproc krl::tests::fuzz_long -- --ignored` (KRL_FUZZ_ROUNDS).
#[test]
#[ignore]
fn fuzz_long() {
    let rounds = std::env::var("KRL_FUZZ_ROUNDS").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000usize);
    let samples = sample_bytes();
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let alphabet = b"{},;:=[]()$#.-+0123456789 \r\n\"'XYZABCSTE1LINPTCRVD_";
    for _ in 0..rounds {
        let which = (next() % 3) as usize;
        let mut data = samples[which].clone();
        for _ in 0..(next() % 6 + 1) {
            let k = (next() as usize) % (data.len() + 1);
            let byte = if next() % 2 == 0 { alphabet[(next() as usize) % alphabet.len()] } else { next() as u8 };
            match next() % 3 {
                0 => data.insert(k, byte),
                1 if k < data.len() => {
                    data.remove(k);
                }
                _ if k < data.len() => data[k] = byte,
                _ => {}
            }
        }
        fuzz_parse(&data);
        // edits on whatever still parses
        let text = String::from_utf8_lossy(&data).into_owned();
        let mut files = match text.split_once('\0') {
            Some((s, d)) => vec![file("F.src", s), file("F.dat", d)],
            None => vec![file("F.src", &text)],
        };
        if which == 1 {
            files.push(file("$config.dat", sample!("$config.dat")));
        }
        if let Ok(p) = Krl.parse(files, &NcOptions::default()) {
            let cp: Vec<usize> =
                (0..p.motions.len()).filter(|&i| !matches!(p.motions[i].interpolation, Interpolation::Joint)).collect();
            let mut edits = ProgramEdits::default();
            for _ in 0..3 {
                if let Some(&i) = cp.get((next() as usize) % cp.len().max(1)) {
                    let e =
                        if next() % 2 == 0 { FeedEdit::Set(0.01) } else { FeedEdit::Split(vec![seg(0.5, 0.01), seg(1.0, 0.02)]) };
                    edits.feeds.insert(i, e);
                }
            }
            if next() % 2 == 0 {
                edits.placement = Some(PlacementEdit { old_frame: Isometry3::identity(), new_frame: some_frame() });
            }
            if next() % 4 == 0 {
                edits.max_lines_per_file = Some(40);
            }
            if let Ok(out) = Krl.rewrite(&p, &edits, &NcOptions::default()) {
                // what the writer writes, the reader reads
                if let Err(d) = Krl.parse(out.clone(), &NcOptions::default()) {
                    panic!("rewritten program does not parse: {d}\n{}", out[0].text);
                }
            }
        }
    }
}

#[test]
fn program_defined_base_data_and_tool_forms() {
    let src = "DEF T( )\n$VEL.CP=0.1\nBASE_DATA[3] = {FRAME: X 100.0,Y 0.0,Z 50.0,A 0.0,B 0.0,C 0.0}\n$BASE = BASE_DATA[3]\n$TOOL = TOOL_DATA[1]\nLIN {X 1,Y 2,Z 3,A 0,B 0,C 0}\n$BASE = $NULLFRAME\n$TOOL = {X 0,Y 0,Z 200,A 0,B 0,C 0}\nLIN {X 4,Y 2,Z 3,A 0,B 0,C 0}\nBAS(#BASE, 3)\nBAS(#TOOL, 0)\nLIN {X 5,Y 2,Z 3,A 0,B 0,C 0}\nEND\n";
    let p = parse(vec![file("T.src", src)]);
    let ids: Vec<(&FrameId, &Option<FrameId>)> = p.motions.iter().map(|m| (&m.frame, &m.tool)).collect();
    assert_eq!(
        ids,
        vec![
            (&FrameId::Number(3), &Some(FrameId::Number(1))),
            (&FrameId::Base, &Some(FrameId::Name("$TOOL".into()))),
            (&FrameId::Number(3), &Some(FrameId::Number(0)))
        ]
    );
    assert_eq!(p.frames.len(), 1);
    assert_eq!(p.frames[0].id, FrameId::Number(3));
    assert_relative_eq!(p.frames[0].pose.translation.vector, Vector3::new(0.1, 0.0, 0.05), epsilon = 1e-15);
    // re-placement: the BASE_DATA literal moves (no $BASE inserted), the base-frame target moves
    let d = Isometry3::translation(0.0, 0.01, 0.0);
    let out = rewrite(&p, &placement(Isometry3::identity(), d));
    assert!(out[0].text.contains("BASE_DATA[3] = {FRAME: X 100.000,Y 10.000,Z 50.000,"), "{}", out[0].text);
    assert!(out[0].text.contains("LIN {X 4.000,Y 12.000,Z 3.000,A 0.0000,B 0.0000,C 0.0000}"), "{}", out[0].text);
    assert!(!out[0].text.contains("$BASE={"));
    let q = parse(out);
    assert_eq!(q.motions[0].target, p.motions[0].target);
    // BASE_DATA assigned twice is refused
    let twice = src.replacen("$BASE = BASE_DATA[3]", "BASE_DATA[3] = {X 1,Y 0,Z 0,A 0,B 0,C 0}", 1);
    assert!(parse_err(vec![file("T.src", &twice)]).to_string().contains("assigned a second time"));
}

#[test]
fn inline_form_header_differing_from_bas_is_warned() {
    let files = face();
    let mut src = files[0].text.clone();
    src = src.replacen("FDAT_ACT=FP2\r\nBAS(#CP_PARAMS,0.2)", "FDAT_ACT=FP2\r\nBAS(#CP_PARAMS,0.3)", 1);
    let p = parse(vec![file("FACE_ILF.src", &src), files[1].clone(), files[2].clone()]);
    assert_eq!(tcp(&p.motions[2]), 0.3);
    assert!(p.warnings.iter().any(|w| w.message.contains("header says Vel=0.2 but BAS sets 0.3")), "{:?}", p.warnings);
}
