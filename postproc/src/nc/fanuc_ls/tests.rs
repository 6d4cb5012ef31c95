//! Tests of the Fanuc .LS reader and writer (samples under `samples/fanuc/`).

use super::read::{Numbering, analyse, decode_config, pose_from_xyzwpr, xyzwpr_from_pose};
use super::*;
use crate::nc::{Feed, FeedEdit, FeedSegment, FrameId, Interpolation, Motion, PlacementEdit, Target};
use approx::assert_relative_eq;
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use robomach::deviation::Configuration;
use robomach::robot::Joints;

const POCKET: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/fanuc/POCKET_FINISH.LS"));
const FACE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/fanuc/FACE_WORLD.LS"));
const DRILL_MAIN: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/fanuc/DRILL_MAIN.LS"));
const TOOL_CHECK: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/fanuc/TOOL_CHECK.LS"));

fn files(list: &[(&str, &str)]) -> Vec<SourceFile> {
    list.iter().map(|(n, t)| SourceFile { name: (*n).into(), path: None, text: (*t).into() }).collect()
}

fn parse(list: &[(&str, &str)]) -> NcProgram {
    match FanucLs.parse(files(list), &NcOptions::default()) {
        Ok(p) => p,
        Err(d) => panic!("{d}"),
    }
}

fn pocket() -> NcProgram {
    parse(&[("POCKET_FINISH.LS", POCKET)])
}

fn face() -> NcProgram {
    parse(&[("FACE_WORLD.LS", FACE)])
}

fn drill() -> NcProgram {
    parse(&[("DRILL_MAIN.LS", DRILL_MAIN), ("TOOL_CHECK.LS", TOOL_CHECK)])
}

fn rewrite(p: &NcProgram, edits: &ProgramEdits) -> Vec<SourceFile> {
    rewrite_with(p, edits, &NcOptions::default())
}

fn rewrite_with(p: &NcProgram, edits: &ProgramEdits, opts: &NcOptions) -> Vec<SourceFile> {
    match FanucLs.rewrite(p, edits, opts) {
        Ok(f) => f,
        Err(d) => panic!("{d}"),
    }
}

fn reparse(out: Vec<SourceFile>) -> NcProgram {
    match FanucLs.parse(out, &NcOptions::default()) {
        Ok(p) => p,
        Err(d) => panic!("{d}"),
    }
}

fn feeds(edits: Vec<(usize, FeedEdit)>) -> ProgramEdits {
    ProgramEdits { feeds: edits.into_iter().collect(), ..ProgramEdits::default() }
}

fn pose(t: &Target) -> Isometry3<f64> {
    match t {
        Target::Pose { pose, .. } => *pose,
        other => panic!("expected a pose, got {other:?}"),
    }
}

fn tcp(f: &Feed) -> f64 {
    match f {
        Feed::Tcp(v) => *v,
        other => panic!("expected a TCP feed, got {other:?}"),
    }
}

fn same_motion(a: &Motion, b: &Motion) -> bool {
    a.interpolation == b.interpolation && a.target == b.target && a.feed == b.feed && a.frame == b.frame && a.tool == b.tool
}

fn close_pose(a: &Isometry3<f64>, b: &Isometry3<f64>, tol_m: f64, tol_rad: f64) -> bool {
    (a.translation.vector - b.translation.vector).norm() < tol_m && a.rotation.angle_to(&b.rotation) < tol_rad
}

/// The text with the `n:` numbers of /MN statements removed (renumbering is expected).
fn without_numbers(text: &str) -> Vec<String> {
    text.split_inclusive('\n')
        .map(|l| {
            let t = l.trim_start();
            let d = t.bytes().take_while(u8::is_ascii_digit).count();
            if d > 0 && t.as_bytes().get(d) == Some(&b':') { t[d..].to_owned() } else { l.to_owned() }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

#[test]
fn every_sample_rewrites_byte_identical_without_edits() {
    for list in [
        vec![("POCKET_FINISH.LS", POCKET)],
        vec![("FACE_WORLD.LS", FACE)],
        vec![("DRILL_MAIN.LS", DRILL_MAIN), ("TOOL_CHECK.LS", TOOL_CHECK)],
        vec![("TOOL_CHECK.LS", TOOL_CHECK)],
    ] {
        let p = parse(&list);
        assert_eq!(rewrite(&p, &ProgramEdits::default()), files(&list));
        assert!(POCKET.contains("\r\n"));
    }
}

#[test]
fn pocket_motions_frames_feeds_and_orientations() {
    let p = pocket();
    // 2 J + 5 passes x (approach, plunge, 4 L + 4 C, retract) + floor plunge + 31 zig-zag + retract + J home.
    assert_eq!(p.motions.len(), 2 + 5 * 11 + 1 + 31 + 2);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    let m0 = &p.motions[0];
    assert_eq!(m0.interpolation, Interpolation::Joint);
    assert_eq!(m0.feed, Feed::JointFraction(0.2));
    assert_eq!((m0.frame.clone(), m0.tool.clone()), (FrameId::Number(1), Some(FrameId::Number(1))));
    let deg = [0.0f64, -10.0, 5.0, 0.0, -85.0, 0.0];
    assert_eq!(m0.target, Target::Joints(Joints::from_fn(|i, _| deg[i].to_radians())));
    assert_eq!(m0.statement.line, 28);
    // P[2:"Above pocket"]: X 100 Y 60 Z 80, W 180 (tool down).
    let m1 = &p.motions[1];
    let q = pose(&m1.target);
    assert_relative_eq!(q.translation.vector, Vector3::new(0.1, 0.06, 0.08), epsilon = 1e-12);
    assert_relative_eq!(q.rotation * Vector3::z(), -Vector3::z(), epsilon = 1e-12);
    let Target::Pose { configuration: Some(c), .. } = &m1.target else { panic!() };
    assert_eq!(c.raw, "N U T, 0, 0, 0");
    assert_eq!(c.decoded, Some(Configuration { back: false, elbow_down: false, flip: false }));
    assert_eq!(m1.feed, Feed::JointFraction(1.0));
    let text = &p.files[0].text;
    let ts = m1.target_span.unwrap();
    assert!(text[ts.start..ts.end].starts_with("P[2:\"Above pocket\"]{") && text[ts.start..ts.end].ends_with("};"));
    // Pass 2 approach P[18]: X 30 Y 20 Z 5, W 180 P 0.5: R = Ry(0.5) Rx(180) by hand.
    let m = &p.motions[2 + 11];
    let (c5, s5) = (0.5f64.to_radians().cos(), 0.5f64.to_radians().sin());
    let want = Matrix3::new(c5, 0.0, -s5, 0.0, -1.0, 0.0, -s5, 0.0, -c5);
    assert_relative_eq!(pose(&m.target).rotation.to_rotation_matrix().into_inner(), want, epsilon = 1e-12);
    assert_relative_eq!(pose(&m.target).translation.vector, Vector3::new(0.03, 0.02, 0.005), epsilon = 1e-12);
    assert_eq!(tcp(&m.feed), 0.1);
    // First arc of pass 1: from (170, 20) around (170, 30) through 45 deg to (180, 30), Z -2.
    let arc = &p.motions[5];
    let Interpolation::Circular { via } = &arc.interpolation else { panic!("{:?}", arc.interpolation) };
    let h = 10.0 * std::f64::consts::FRAC_1_SQRT_2;
    assert_relative_eq!(pose(via).translation.vector, Vector3::new(0.170 + h * 1e-3, 0.030 - h * 1e-3, -0.002), epsilon = 1e-6);
    assert_relative_eq!(pose(&arc.target).translation.vector, Vector3::new(0.18, 0.03, -0.002), epsilon = 1e-12);
    assert_relative_eq!(tcp(&arc.feed), 0.025, epsilon = 1e-15);
    let fs = arc.feed_span.unwrap();
    assert_eq!(&text[fs.start..fs.end], "25");
    assert_eq!(fs.line, arc.statement.line + 1);
    assert!(text[arc.statement.start..arc.statement.end].starts_with("  12:C P[6]"));
    // Pass 5 at 12 mm/s.
    assert_relative_eq!(tcp(&p.motions[2 + 4 * 11 + 2].feed), 0.012, epsilon = 1e-15);
}

#[test]
fn face_speed_units_in_si() {
    let p = face();
    assert_eq!(p.motions.len(), 11, "the disabled `//L` line is no motion");
    let f: Vec<Feed> = p.motions.iter().map(|m| m.feed).collect();
    assert_eq!(f[0], Feed::JointFraction(0.3));
    assert_eq!(f[1], Feed::Duration(2.5));
    assert_relative_eq!(tcp(&f[2]), 0.9 / 60.0, epsilon = 1e-15); // 90 cm/min
    assert_relative_eq!(tcp(&f[3]), 47.0 * 0.0254 / 60.0, epsilon = 1e-15); // 47 inch/min
    assert_relative_eq!(tcp(&f[4]), 0.04, epsilon = 1e-15);
    // 1500 cm/min.
    assert_relative_eq!(tcp(&f[5]), 0.25, epsilon = 1e-15);

    // R 90 -> 60 at 30 deg/s: 1 s.
    let Feed::Duration(t) = f[8] else { panic!("{:?}", f[8]) };
    assert_relative_eq!(t, 1.0, epsilon = 1e-9);
    assert_eq!(f[9], Feed::Maximum);
    assert!(p.motions.iter().all(|m| m.frame == FrameId::Base && m.tool == Some(FrameId::Number(2))));
    let text = &p.files[0].text;
    let fs = p.motions[3].feed_span.unwrap();
    assert_eq!(&text[fs.start..fs.end], "47");
    let fs = p.motions[9].feed_span.unwrap();
    assert_eq!(&text[fs.start..fs.end], "max_speed");
    assert!(text[p.motions[3].statement.start..].starts_with("   9:L P[5:Row 1] 47inch/min"));
    // World frame: P[12] X 1300 Y 0 Z 900, W 180 P -30.
    let q = pose(&p.motions[10].target);
    assert_relative_eq!(q.translation.vector, Vector3::new(1.3, 0.0, 0.9), epsilon = 1e-12);
    let want = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -30f64.to_radians())
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    assert!(q.rotation.angle_to(&want) < 1e-12);
}

#[test]
fn wpr_are_fixed_axis_rotations_x_then_y_then_z() {
    let r = |w: f64, p: f64, r: f64| pose_from_xyzwpr(&[0.0, 0.0, 0.0, w, p, r]).rotation;
    assert_relative_eq!(r(90.0, 0.0, 0.0) * Vector3::y(), Vector3::z(), epsilon = 1e-12);
    assert_relative_eq!(r(0.0, 90.0, 0.0) * Vector3::z(), Vector3::x(), epsilon = 1e-12);
    assert_relative_eq!(r(0.0, 0.0, 90.0) * Vector3::x(), Vector3::y(), epsilon = 1e-12);
    // W first (about fixed X): y -> z, then P (about fixed Y): z -> x.
    assert_relative_eq!(r(90.0, 90.0, 0.0) * Vector3::y(), Vector3::x(), epsilon = 1e-12);
    let v = [12.5, -3.0, 400.0, 170.0, -20.0, 35.0];
    let back = xyzwpr_from_pose(&pose_from_xyzwpr(&v), Some(&v));
    for k in 0..6 {
        assert_relative_eq!(back[k], v[k], epsilon = 1e-9);
    }
    assert_eq!(decode_config("F D B, 0, 1, -1"), Some(Configuration { back: true, elbow_down: true, flip: true }));
    assert_eq!(decode_config("N, 0, 0, 0"), None);
}

#[test]
fn calls_are_inlined_and_program_frames_read() {
    let p = drill();
    // J P1, hole 1 (3), TOOL_CHECK (3), hole 2 (3), TOOL_CHECK (3); the PR[1] moves are left out.
    assert_eq!(p.motions.len(), 13);
    assert_eq!(p.motions.iter().map(|m| m.statement.file).collect::<Vec<_>>(), [0, 0, 0, 0, 1, 1, 1, 0, 0, 0, 1, 1, 1]);
    assert!(p.motions.iter().all(|m| m.frame == FrameId::Number(2)));
    assert_eq!(p.warnings.iter().filter(|w| w.message.contains("position register")).count(), 2, "{:?}", p.warnings);
    assert_eq!(p.warnings[0].line, 34);
    assert_eq!(p.frames.len(), 1);
    let fr = &p.frames[0];
    assert_eq!(fr.id, FrameId::Number(2));
    assert_relative_eq!(fr.pose.translation.vector, Vector3::new(0.85, -0.1205, 0.312), epsilon = 1e-12);
    assert!(fr.pose.rotation.angle_to(&UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians())) < 1e-12);
    assert_eq!(fr.span.line, 31);
    assert_relative_eq!(tcp(&p.motions[3].feed), 0.05, epsilon = 1e-15);
}

#[test]
fn diagnostics_name_file_line_and_column_of_every_bad_line() {
    let pos = |n: u32, z: &str| {
        format!(
            "P[{n}]{{\n   GP1:\n\tUF : 1, UT : 1,\t\tCONFIG : 'N U T, 0, 0, 0',\n\tX =   1.000  mm,\tY =   2.000  mm,\tZ =   {z}  mm,\n\tW =    .000 deg,\tP =    .000 deg,\tR =    .000 deg\n}};\n"
        )
    };
    let text = format!(
        "/PROG  BAD\n/ATTR\nLINE_COUNT\t= 6;\n/MN\n   1:  UFRAME_NUM=1 ;\n   2:L P[1] 25mm/min CNT100 ;\n   3:L P[2] 25mm/sec ;\n   4:L P[9] 25mm/sec FINE ;\n   5:J P[1] 50% FINE\n   6:L P[2] 20mm/sec FINE ;\n/POS\n{}{}{}/END\n",
        pos(1, "3.000"),
        pos(2, "3.000"),
        pos(3, "abc")
    );
    let err = FanucLs.parse(files(&[("bad.LS", &text)]), &NcOptions::default()).unwrap_err();
    let mut at: Vec<(usize, usize)> = err.0.iter().map(|d| (d.line, d.column)).collect();
    at.sort_unstable();
    assert_eq!(at, [(6, 15), (7, 22), (8, 8), (9, 1), (27, 42)], "{err}");
    let s = err.to_string();
    assert!(s.contains("bad.LS:6:15: error: expected a speed unit"), "{s}");
    assert!(s.contains("bad.LS:8:8: error: P[9] is not in /POS"), "{s}");
    assert!(s.contains("bad.LS:27:42: error: expected a number after Z ="), "{s}");
    assert!(s.contains("\n7 |    3:L P[2] 25mm/sec ;\n"), "{s}");
    assert!(s.contains("expected the termination type"), "{s}");
}

#[test]
fn unsupported_and_register_targets() {
    let head = "/PROG  X\n/ATTR\n/MN\n";
    let pos = "/POS\nP[1]{\n   GP1:\n\tUF : 0, UT : 1,\n\tJ1= 0 deg, J2= 0 deg, J3= 0 deg, J4= 0 deg, J5= -90 deg, J6= 0 deg\n};\n/END\n";
    let run = |mn: &str| FanucLs.parse(files(&[("x.LS", &format!("{head}{mn}{pos}"))]), &NcOptions::default());
    let e = run("   1:A P[1] 20mm/sec CNT100 ;\n").unwrap_err();
    assert!(e.to_string().contains("x.LS:4:6: error: A (circular arc) motions are not supported"), "{e}");
    let e = run("   1:L P[1] 20mm/sec CNT100 Offset,PR[3] ;\n").unwrap_err();
    assert!(e.to_string().contains("x.LS:4:29: error: motion option `Offset,PR[3]`"), "{e}");
    let e = run("   1:L P[1] R[4]mm/sec CNT100 ;\n").unwrap_err();
    assert!(e.to_string().contains("x.LS:4:13: error: speed from a register"), "{e}");
    let p =
        run("   1:J P[1] R[4]% FINE ;\n   2:L PR[7] 20mm/sec FINE ;\n   3:  CALL ELSEWHERE ;\n   4:  JMP LBL[1] ;\n").unwrap();
    assert_eq!(p.motions.len(), 1);
    assert_eq!(p.motions[0].feed, Feed::JointFraction(1.0));
    let msgs: Vec<&str> = p.warnings.iter().map(|w| w.message.as_str()).collect();
    assert_eq!(msgs.len(), 4, "{msgs:?}");
    assert!(p.warnings.iter().any(|w| w.line == 5 && w.column == 8), "{:?}", p.warnings);
}

// ---------------------------------------------------------------------------------------------
// Feed edits
// ---------------------------------------------------------------------------------------------

#[test]
fn feed_set_replaces_only_the_speed_in_the_lines_unit() {
    let p = face();
    let edits = feeds(vec![
        (1, FeedEdit::Set(0.03)),   // 2.5sec -> 30mm/sec
        (2, FeedEdit::Set(0.02)),   // cm/min: 120
        (3, FeedEdit::Set(0.01)),   // inch/min: 23.6 -> 24
        (4, FeedEdit::Set(0.0125)), // mm/sec: 12.5 -> 13
        (9, FeedEdit::Set(0.1)),    // max_speed -> 100mm/sec
    ]);
    let out = rewrite(&p, &edits);
    let q = reparse(out.clone());
    assert_eq!(q.motions.len(), p.motions.len());
    assert_relative_eq!(tcp(&q.motions[1].feed), 0.03, epsilon = 1e-15);
    assert_relative_eq!(tcp(&q.motions[2].feed), 0.02, epsilon = 1e-15);
    assert_relative_eq!(tcp(&q.motions[3].feed), 24.0 * 0.0254 / 60.0, epsilon = 1e-15);
    assert_relative_eq!(tcp(&q.motions[4].feed), 0.013, epsilon = 1e-15);
    assert_relative_eq!(tcp(&q.motions[9].feed), 0.1, epsilon = 1e-15);
    for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
        assert_eq!(a.target, b.target);
        assert_eq!(a.interpolation, b.interpolation);
        if ![1, 2, 3, 4, 9].contains(&i) {
            assert!(same_motion(a, b), "motion {i} changed");
        }
    }
    let (old, new): (Vec<&str>, Vec<&str>) = (FACE.lines().collect(), out[0].text.lines().collect());
    assert_eq!(old.len(), new.len());
    let changed: Vec<usize> = (0..old.len()).filter(|&i| old[i] != new[i]).map(|i| i + 1).collect();
    assert_eq!(changed, [28, 29, 31, 32, 37]);
    assert_eq!(new[27], "   6:L P[2] 30mm/sec FINE ;");
    assert_eq!(new[28], "   7:L P[3] 120cm/min FINE ACC50 ;");
    assert_eq!(new[30], "   9:L P[5:Row 1] 24inch/min CNT100 ;");
    assert_eq!(new[36], "  15:L P[11] 100mm/sec CNT100 ;");
}

#[test]
fn feed_edit_errors_are_clear() {
    let p = face();
    let e = FanucLs.rewrite(&p, &feeds(vec![(0, FeedEdit::Set(0.05))]), &NcOptions::default()).unwrap_err();
    assert!(e.to_string().contains("FACE_WORLD.LS:27:13: error: a joint motion's speed is a joint speed"), "{e}");
    let e = FanucLs.rewrite(&p, &feeds(vec![(4, FeedEdit::Set(-1.0))]), &NcOptions::default()).unwrap_err();
    assert!(e.to_string().contains("expected a positive finite TCP speed"), "{e}");
    let e = FanucLs.rewrite(&p, &feeds(vec![(99, FeedEdit::Set(0.01))]), &NcOptions::default()).unwrap_err();
    assert!(e.to_string().contains("feed edit for motion 99"), "{e}");
    // A statement of a program called twice: one edit for one call only is refused ...
    let d = drill();
    let e = FanucLs.rewrite(&d, &feeds(vec![(5, FeedEdit::Set(0.01))]), &NcOptions::default()).unwrap_err();
    assert!(e.to_string().contains("motions 5, 11 are this one statement"), "{e}");
    // ... the same edit for both is fine.
    let out = rewrite(&d, &feeds(vec![(5, FeedEdit::Set(0.01)), (11, FeedEdit::Set(0.01))]));
    let q = reparse(out);
    assert_relative_eq!(tcp(&q.motions[5].feed), 0.01, epsilon = 1e-15);
    assert_relative_eq!(tcp(&q.motions[11].feed), 0.01, epsilon = 1e-15);
}

#[test]
fn linear_split_inserts_points_on_the_segment_and_renumbers() {
    let p = pocket();
    // Motion 4: pass 1 bottom edge, P[4] (30, 20, -2) -> P[5] (170, 20, -2).
    let segs = vec![
        FeedSegment { end_fraction: 0.25, feed: 0.02 },
        FeedSegment { end_fraction: 0.5, feed: 0.015 },
        FeedSegment { end_fraction: 1.0, feed: 0.03 },
    ];
    let out = rewrite(&p, &feeds(vec![(4, FeedEdit::Split(segs))]));
    let q = reparse(out.clone());
    assert_eq!(q.motions.len(), p.motions.len() + 2);
    let start = pose(&p.motions[3].target);
    let end = pose(&p.motions[4].target);
    for (k, (f, v)) in [(0.25, 0.02), (0.5, 0.015), (1.0, 0.03)].iter().enumerate() {
        let m = &q.motions[4 + k];
        assert_eq!(m.interpolation, Interpolation::Linear);
        let want = start.translation.vector.lerp(&end.translation.vector, *f);
        assert_relative_eq!(pose(&m.target).translation.vector, want, epsilon = 1e-9);
        assert!(pose(&m.target).rotation.angle_to(&end.rotation) < 1e-9);
        assert_relative_eq!(tcp(&m.feed), *v, epsilon = 1e-15);
    }
    assert_eq!(q.motions[6].target, p.motions[4].target, "end point unchanged");
    for i in 0..p.motions.len() {
        let j = if i < 4 {
            i
        } else if i == 4 {
            6
        } else {
            i + 2
        };
        if i != 4 {
            assert!(same_motion(&p.motions[i], &q.motions[j]), "motion {i}");
        }
    }
    let text = &out[0].text;
    assert!(text.contains("LINE_COUNT\t= 105;"));
    assert!(text.contains(
        "  11:L P[111] 20mm/sec CNT100    ;\r\n  12:L P[112] 15mm/sec CNT100    ;\r\n  13:L P[5] 30mm/sec CNT100    ;\r\n"
    ));
    assert!(text.contains("\r\n 105:  !End of program ;\r\n/POS\r\n"));
    assert!(text.contains("P[111]{\r\n   GP1:\r\n\tUF : 1, UT : 1,\t\tCONFIG : 'N U T, 0, 0, 0',\r\n\tX =    65.000  mm,\tY =    20.000  mm,\tZ =    -2.000  mm,\r\n"), "{}", &text[text.len() - 600..]);
    assert!(text.ends_with("};\r\n/END\r\n"));
    // Everything else identical up to the renumbering.
    let mut old = without_numbers(POCKET);
    let new = without_numbers(text);
    let ins = old.iter().position(|l| l.starts_with(":L P[5] ")).unwrap();
    old[ins] = ":L P[5] 30mm/sec CNT100    ;\r\n".into();
    old.insert(ins, ":L P[112] 15mm/sec CNT100    ;\r\n".into());
    old.insert(ins, ":L P[111] 20mm/sec CNT100    ;\r\n".into());
    let lc = old.iter().position(|l| l.starts_with("LINE_COUNT")).unwrap();
    old[lc] = "LINE_COUNT\t= 105;\r\n".into();
    assert_eq!(&new[..old.len() - 1], &old[..old.len() - 1]);
    assert_eq!(new.len(), old.len() + 12, "two new /POS entries of 6 lines");
}

#[test]
fn circular_split_follows_the_arc() {
    let p = pocket();
    let segs = vec![FeedSegment { end_fraction: 0.5, feed: 0.02 }, FeedSegment { end_fraction: 1.0, feed: 0.01 }];
    let out = rewrite(&p, &feeds(vec![(5, FeedEdit::Split(segs))]));
    let q = reparse(out.clone());
    assert_eq!(q.motions.len(), p.motions.len() + 1);
    let centre = Vector3::new(0.170, 0.030, -0.002);
    let ang = |v: &Vector3<f64>| (v.y - centre.y).atan2(v.x - centre.x).to_degrees();
    let (a, b) = (&q.motions[5], &q.motions[6]);
    for (m, via_deg, end_deg, feed) in [(a, -67.5, -45.0, 0.02), (b, -22.5, 0.0, 0.01)] {
        let Interpolation::Circular { via } = &m.interpolation else { panic!() };
        for (t, want) in [(pose(via), via_deg), (pose(&m.target), end_deg)] {
            let v = t.translation.vector;
            assert_relative_eq!((v - centre).norm(), 0.010, epsilon = 1e-6);
            assert_relative_eq!(v.z, -0.002, epsilon = 1e-12);
            assert_relative_eq!(ang(&v), want, epsilon = 1e-2);
        }
        assert_relative_eq!(tcp(&m.feed), feed, epsilon = 1e-15);
    }
    assert_eq!(b.target, p.motions[5].target);
    for i in (0..p.motions.len()).filter(|&i| i != 5) {
        assert!(same_motion(&p.motions[i], &q.motions[if i < 5 { i } else { i + 1 }]), "motion {i}");
    }
    // The original via P[6] holds the last sub-arc's via; the first sub-arc got P[111], P[112].
    let text = &out[0].text;
    assert!(text.contains(
        "  12:C P[111]    \r\n    :  P[112] 20mm/sec CNT100    ;\r\n  13:C P[6]    \r\n    :  P[7] 10mm/sec CNT100    ;\r\n"
    ));
}

#[test]
fn split_errors_are_clear() {
    let p = pocket();
    let bad = |e: usize, segs: Vec<(f64, f64)>| {
        let segs = segs.into_iter().map(|(f, v)| FeedSegment { end_fraction: f, feed: v }).collect();
        FanucLs.rewrite(&p, &feeds(vec![(e, FeedEdit::Split(segs))]), &NcOptions::default()).unwrap_err().to_string()
    };
    assert!(bad(1, vec![(0.5, 0.01), (1.0, 0.01)]).contains("a joint motion cannot be split"));
    assert!(bad(4, vec![(0.6, 0.01), (0.5, 0.01), (1.0, 0.01)]).contains("fractions must increase"));
    assert!(bad(4, vec![(0.5, 0.01), (0.9, 0.01)]).contains("must end at fraction 1"));
    // Motion 2 starts at P[2] reached by a J motion to a Cartesian point: fine; motion 1 -> joint start.
    let f = face();
    let e = FanucLs.rewrite(
        &f,
        &feeds(vec![(
            8,
            FeedEdit::Split(vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }, FeedSegment { end_fraction: 1.0, feed: 0.01 }]),
        )]),
        &NcOptions::default(),
    );
    assert!(e.is_ok(), "pure rotation splits by fraction");
}

// ---------------------------------------------------------------------------------------------
// Placement
// ---------------------------------------------------------------------------------------------

fn new_frame() -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(1.2, -0.35, 0.62), UnitQuaternion::from_euler_angles(0.01, -0.02, 0.6))
}

#[test]
fn user_frame_placement_is_written_as_uframe_from_a_register() {
    let p = pocket();
    let edits = ProgramEdits {
        placement: Some(PlacementEdit { old_frame: Isometry3::identity(), new_frame: new_frame() }),
        ..ProgramEdits::default()
    };
    let e = FanucLs.rewrite(&p, &edits, &NcOptions::default()).unwrap_err();
    assert!(e.to_string().contains("set the Fanuc frame register option"), "{e}");
    let opts = NcOptions { fanuc_frame_register: Some(50), ..NcOptions::default() };
    let out = rewrite_with(&p, &edits, &opts);
    let q = reparse(out.clone());
    assert_eq!(q.frames.len(), 1);
    assert_eq!(q.frames[0].id, FrameId::Number(1));
    assert!(close_pose(&q.frames[0].pose, &new_frame(), 1e-6, 1e-5));
    assert_eq!(q.motions.len(), p.motions.len());
    assert!(p.motions.iter().zip(&q.motions).all(|(a, b)| same_motion(a, b)), "targets stay in the user frame");
    let text = &out[0].text;
    assert!(text.contains("LINE_COUNT\t= 112;"));
    assert!(text.contains(
        "   2:  !Setup: vise on table, UF1 = part corner ;\r\n   3:  !robomach: UFRAME[1] placement ;\r\n   4:  PR[50]=LPOS-LPOS ;\r\n   5:  PR[50,1]=1200.000 ;\r\n"
    ));
    assert!(text.contains("  11:  UFRAME[1]=PR[50] ;\r\n  12:  UFRAME_NUM=1 ;\r\n"));
    // A second placement edits the values in place.
    let again = ProgramEdits {
        placement: Some(PlacementEdit { old_frame: new_frame(), new_frame: Isometry3::translation(0.5, 0.0, 0.0) }),
        ..ProgramEdits::default()
    };
    let out2 = rewrite_with(&q, &again, &opts);
    assert_eq!(out2[0].text.lines().count(), text.lines().count());
    assert!(out2[0].text.contains("PR[50,1]=500.000 ;\r\n   6:  PR[50,2]=0.000 ;"));
    // A register the program uses is refused.
    let d = drill();
    let used = NcOptions { fanuc_frame_register: Some(20), ..NcOptions::default() };
    let moved = rewrite_with(&d, &edits, &used);
    assert!(!moved[0].text.contains("robomach"), "the program's own UFRAME[2] definition is edited instead");
}

#[test]
fn program_frame_placement_edits_the_register_values_in_place() {
    let p = drill();
    let edits = ProgramEdits {
        placement: Some(PlacementEdit { old_frame: p.frames[0].pose, new_frame: new_frame() }),
        ..ProgramEdits::default()
    };
    let out = rewrite(&p, &edits);
    assert_eq!(out[1], p.files[1]);
    let (old, new): (Vec<&str>, Vec<&str>) = (DRILL_MAIN.lines().collect(), out[0].text.lines().collect());
    let changed: Vec<usize> = (0..old.len()).filter(|&i| old[i] != new[i]).map(|i| i + 1).collect();
    assert_eq!(changed, [25, 26, 27, 28, 29, 30]);
    assert_eq!(new[24], "   3:  PR[20,1]=1200.000 ;");
    let q = reparse(out);
    assert!(close_pose(&q.frames[0].pose, &new_frame(), 1e-6, 1e-5));
    assert!(p.motions.iter().zip(&q.motions).all(|(a, b)| same_motion(a, b)));
}

#[test]
fn world_frame_placement_transforms_the_targets() {
    let p = face();
    let old = Isometry3::from_parts(Translation3::new(1.5, 0.0, 0.4), UnitQuaternion::identity());
    let edits =
        ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new_frame() }), ..ProgramEdits::default() };
    let out = rewrite(&p, &edits);
    let q = reparse(out.clone());
    let t = new_frame() * old.inverse();
    for (a, b) in p.motions.iter().zip(&q.motions) {
        assert!(close_pose(&pose(&b.target), &(t * pose(&a.target)), 2e-6, 2e-5), "{:?} vs {:?}", a.target, b.target);
        match (a.feed, b.feed) {
            // deg/sec: the duration follows the rotation between the rounded orientations.
            (Feed::Duration(x), Feed::Duration(y)) => assert_relative_eq!(x, y, epsilon = 1e-4),
            (x, y) => assert_eq!(x, y),
        }
    }
    // The P[4] of the disabled line is not a target: unchanged. /MN unchanged.
    let mn = |s: &str| s[s.find("/MN").unwrap()..s.find("/POS").unwrap()].to_owned();
    assert_eq!(mn(&out[0].text), mn(FACE));
    assert!(out[0].text.contains(
        "P[4]{\r\n   GP1:\r\n\tUF : 0, UT : 2,\t\tCONFIG : 'N U T, 0, 0, 0',\r\n\tX =  1450.000  mm,\tY =   300.000  mm,"
    ));
    // Joint targets in the world frame cannot follow.
    let text = FACE.replace(
        "P[12]{\r\n   GP1:\r\n\tUF : 0, UT : 2,\t\tCONFIG : 'N U T, 0, 0, 0',\r\n\tX =  1300.000  mm,\tY =      .000  mm,\tZ =   900.000  mm,\r\n\tW =   180.000 deg,\tP =   -30.000 deg,\tR =      .000 deg\r\n",
        "P[12]{\r\n   GP1:\r\n\tUF : 0, UT : 2,\r\n\tJ1= 0 deg, J2= 0 deg, J3= 0 deg, J4= 0 deg, J5= -90 deg, J6= 0 deg\r\n",
    );
    let j = parse(&[("FACE_WORLD.LS", &text)]);
    let e = FanucLs.rewrite(&j, &edits, &NcOptions::default()).unwrap_err();
    assert!(e.to_string().contains("FACE_WORLD.LS:38:8: error: P[12] is a joint position in the world frame"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Pages
// ---------------------------------------------------------------------------------------------

#[test]
fn pages_are_complete_programs_called_from_the_main() {
    let p = pocket();
    let out = rewrite(&p, &ProgramEdits { max_lines_per_file: Some(30), ..ProgramEdits::default() });
    let names: Vec<&str> = out.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        names,
        ["POCKET_FINISH.LS", "POCKET_FINISH_1.LS", "POCKET_FINISH_2.LS", "POCKET_FINISH_3.LS", "POCKET_FINISH_4.LS"]
    );
    let main = &out[0].text;
    assert!(main.starts_with("/PROG  POCKET_FINISH\r\n/ATTR\r\n"));
    assert!(main.contains("LINE_COUNT\t= 4;"));
    assert!(main.ends_with("/MN\r\n   1:  CALL POCKET_FINISH_1 ;\r\n   2:  CALL POCKET_FINISH_2 ;\r\n   3:  CALL POCKET_FINISH_3 ;\r\n   4:  CALL POCKET_FINISH_4 ;\r\n/POS\r\n/END\r\n"));
    let mut total = 0;
    for f in &out[1..] {
        let single = parse(&[(&f.name, &f.text)]);
        let statements = single.files[0]
            .text
            .lines()
            .filter(|l| l.trim_start().split(':').next().is_some_and(|n| !n.is_empty() && n.bytes().all(|c| c.is_ascii_digit())))
            .count();
        assert!(statements <= 30);
        assert!(f.text.contains(&format!("LINE_COUNT\t= {statements};")));
        assert!(f.text.starts_with(&format!("/PROG  {}\r\n", f.name.trim_end_matches(".LS"))));
        total += single.motions.len();
    }
    assert_eq!(total, p.motions.len());
    assert!(out[2].text.contains("/MN\r\n   1:  UFRAME_NUM=1 ;\r\n   2:  UTOOL_NUM=1 ;\r\n   3:"));
    let q = reparse(out);
    assert_eq!(q.motions.len(), p.motions.len());
    assert!(p.motions.iter().zip(&q.motions).all(|(a, b)| same_motion(a, b)));
    // Small files are left alone; a too small limit is an error.
    let d = drill();
    let out = rewrite(&d, &ProgramEdits { max_lines_per_file: Some(25), ..ProgramEdits::default() });
    assert_eq!(out, d.files);
    assert!(
        FanucLs
            .rewrite(&d, &ProgramEdits { max_lines_per_file: Some(2), ..ProgramEdits::default() }, &NcOptions::default())
            .is_err()
    );
}

#[test]
fn all_edits_together() {
    let p = pocket();
    let mut edits = feeds(vec![
        (3, FeedEdit::Set(0.004)),
        (4, FeedEdit::Split(vec![FeedSegment { end_fraction: 0.5, feed: 0.02 }, FeedSegment { end_fraction: 1.0, feed: 0.03 }])),
        (60, FeedEdit::Split(vec![FeedSegment { end_fraction: 0.1, feed: 0.02 }, FeedSegment { end_fraction: 1.0, feed: 0.03 }])),
    ]);
    edits.placement = Some(PlacementEdit { old_frame: Isometry3::identity(), new_frame: new_frame() });
    edits.max_lines_per_file = Some(40);
    let opts = NcOptions { fanuc_frame_register: Some(77), ..NcOptions::default() };
    let out = rewrite_with(&p, &edits, &opts);
    let q = reparse(out);
    assert_eq!(q.motions.len(), p.motions.len() + 2);
    assert_eq!(q.frames.len(), 1);
    assert_relative_eq!(tcp(&q.motions[3].feed), 0.004, epsilon = 1e-15);
    assert_eq!(q.motions[62].target, p.motions[60].target);
}

#[test]
fn decimals_as_the_file_writes_them_and_frame_mismatch_warning() {
    let text = "/PROG  D\r\n/ATTR\r\n/MN\r\n   1:  UFRAME_NUM=2 ;\r\n   2:J P[1] 10% FINE ;\r\n   3:L P[2] 12.5mm/sec FINE ;\r\n   4:L P[1] 40mm/sec FINE ;\r\n/POS\r\nP[1]{\r\n   GP1:\r\n\tUF : 2, UT : 1,\t\tCONFIG : 'N U T, 0, 0, 0',\r\n\tX =     0.000  mm,\tY =     0.000  mm,\tZ =     0.000  mm,\r\n\tW =   180.000 deg,\tP =      .000 deg,\tR =      .000 deg\r\n};\r\nP[2]{\r\n   GP1:\r\n\tUF : 1, UT : 1,\t\tCONFIG : 'N U T, 0, 0, 0',\r\n\tX =    10.000  mm,\tY =     0.000  mm,\tZ =     0.000  mm,\r\n\tW =   180.000 deg,\tP =      .000 deg,\tR =      .000 deg\r\n};\r\n/END\r\n";
    let p = parse(&[("D.LS", text)]);
    assert_eq!(p.warnings.len(), 1);
    assert_eq!((p.warnings[0].line, p.warnings[0].column), (6, 8));
    assert!(p.warnings[0].message.contains("P[2] was taught in UF 1 but UFRAME_NUM=2 is in force"));
    assert!(p.motions.iter().all(|m| m.frame == FrameId::Number(2)));
    let out = rewrite(&p, &feeds(vec![(1, FeedEdit::Set(0.00834)), (2, FeedEdit::Set(0.02))]));
    assert!(out[0].text.contains("   3:L P[2] 8.3mm/sec FINE ;\r\n   4:L P[1] 20.0mm/sec FINE ;\r\n"), "{}", out[0].text);
}

#[test]
fn a_called_statement_with_different_starts_cannot_be_split() {
    let d = drill();
    let segs = vec![FeedSegment { end_fraction: 0.5, feed: 0.1 }, FeedSegment { end_fraction: 1.0, feed: 0.1 }];
    let e = FanucLs
        .rewrite(&d, &feeds(vec![(4, FeedEdit::Split(segs.clone())), (10, FeedEdit::Split(segs.clone()))]), &NcOptions::default())
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("TOOL_CHECK.LS:23:1: error: this statement of a program called several times starts from different points"),
        "{e}"
    );
    // Its second statement starts at P[1] of TOOL_CHECK both times: fine.
    let q = reparse(rewrite(&d, &feeds(vec![(5, FeedEdit::Split(segs.clone())), (11, FeedEdit::Split(segs))])));
    assert_eq!(q.motions.len(), d.motions.len() + 2);
    assert_relative_eq!(pose(&q.motions[5].target).translation.vector, Vector3::new(-0.06, 0.03, 0.061), epsilon = 1e-9);
}

#[test]
fn motions_become_a_toolpath() {
    use crate::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
    use robomach::kinematics::Chain;
    use robomach::robot::{Frame, Robot};
    let p = pocket();
    let robot = Robot::gp225();
    let chain = Chain::new(&robot);
    let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.25) };
    let part = Frame::from(&Isometry3::translation(1.6, -0.1, 0.3));
    let ctx = ToolpathContext { robot: Some(&robot), chain: &chain, tcp, part_in_base: part };
    let path = motions_to_toolpath(&p, &ctx, 0.01e-3).unwrap();
    assert!(path.len() > p.motions.len() + 100, "arcs linearized: {}", path.len());
    let cutting = path.iter().filter(|v| v.feed > 0.0).count();
    assert!(cutting > 80);
    // The zig-zag rows at 30 mm/s on the floor, tool down.
    let v = path.iter().rev().find(|v| (v.feed - 0.03).abs() < 1e-12).unwrap();
    assert_relative_eq!(v.position.z, -0.010, epsilon = 1e-12);
    assert_relative_eq!(v.tool_axis.into_inner(), Vector3::z(), epsilon = 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Robustness and speed
// ---------------------------------------------------------------------------------------------

#[test]
fn odd_layouts_parse() {
    // Tab-indented numbers, bare `:` statements, LF line ends, labels, PR comments.
    let text = "/PROG x\n/ATTR\n/MN\n\t1:  UFRAME_NUM=0 ;\n\t2:L P[1:first] 200mm/sec CNT60 \t;\n:  !bare ;\n/POS\nP[1]{\n   GP1:\n\tUF : 0, UT : 1,\t\tCONFIG : 'N U T, 0, 0, 0',\n\tX =\t653.350855\tmm,\tY =\t600.959864\tmm,\tZ =\t660.701574\tmm,\n\tW =\t4.261677\tdeg,\tP =\t13.559316\tdeg,\tR =\t-.384\tdeg\n   GP2:\n\tUF : 0, UT : 0,\t\n\tJ1=     6.378 deg\n};\n/END\n";
    let p = parse(&[("x.ls", text)]);
    assert_eq!(p.motions.len(), 1);
    assert_relative_eq!(
        pose(&p.motions[0].target).translation.vector,
        Vector3::new(0.653350855, 0.600959864, 0.660701574),
        epsilon = 1e-12
    );
    assert_eq!(p.warnings.len(), 1, "GP2 ignored: {:?}", p.warnings);
    let out = rewrite(&p, &feeds(vec![(0, FeedEdit::Set(0.1))]));
    assert!(out[0].text.contains("\t2:L P[1:first] 100mm/sec CNT60 \t;\n"));
    let ls = analyse(&p.files);
    assert_eq!(ls.ls[0].numbering, Numbering::Irregular);
    let e = FanucLs.rewrite(
        &p,
        &feeds(vec![(
            0,
            FeedEdit::Split(vec![FeedSegment { end_fraction: 0.5, feed: 0.1 }, FeedSegment { end_fraction: 1.0, feed: 0.1 }]),
        )]),
        &NcOptions::default(),
    );
    assert!(e.is_err(), "no start point");
    let _ = Point3::<f64>::origin();
}

#[test]
fn hostile_input_is_capped() {
    let mut text = String::from("/PROG X\n/MN\n");
    for _ in 0..5000 {
        text.push_str("   1:L P[1] 10zz/sec FINE ;\n");
    }
    text.push_str("/POS\n/END\n");
    let e = FanucLs.parse(files(&[("x.LS", &text)]), &NcOptions::default()).unwrap_err();
    assert!(e.0.len() <= MAX_ERRORS + 1);
    fuzz_parse(format!("/PROG X\n/MN\n{}", "   1:L P[99999999999999999999] 1e999mm/sec FINE ;\n").as_bytes());
    fuzz_parse(format!("/PROG X\n/MN\n   1:C P[1]\n{}", "    :\n".repeat(100)).as_bytes());
}

fn big_program(motions: usize) -> String {
    let mut s = String::with_capacity(motions * 240);
    s.push_str("/PROG  BIG\r\n/ATTR\r\nLINE_COUNT\t= 0;\r\n/MN\r\n   1:  UFRAME_NUM=1 ;\r\n");
    for i in 0..motions {
        s.push_str(&format!("{:>4}:L P[{}] {}mm/sec CNT100    ;\r\n", i + 2, i + 1, 20 + i % 7));
    }
    s.push_str("/POS\r\n");
    for i in 0..motions {
        let x = (i % 1000) as f64 * 0.5;
        s.push_str(&format!(
            "P[{}]{{\r\n   GP1:\r\n\tUF : 1, UT : 1,\t\tCONFIG : 'N U T, 0, 0, 0',\r\n\tX = {:>9.3}  mm,\tY = {:>9.3}  mm,\tZ = {:>9.3}  mm,\r\n\tW = {:>9.3} deg,\tP = {:>9.3} deg,\tR = {:>9.3} deg\r\n}};\r\n",
            i + 1,
            x,
            (i / 1000) as f64,
            -5.0,
            180.0,
            0.0,
            (i % 90) as f64
        ));
    }
    s.push_str("/END\r\n");
    s
}

/// CPU time of this thread [s] (the machine is shared: wall time would measure the others).
fn cpu_time() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|t| t.parse::<f64>().ok()))
        .map_or_else(|| std::time::UNIX_EPOCH.elapsed().map_or(0.0, |d| d.as_secs_f64()), |ns| ns * 1e-9)
}

#[test]
#[ignore = "speed measurement: cargo test --release -p robomach-postproc fanuc_ls -- --ignored --nocapture"]
fn parse_and_rewrite_speed() {
    let text = big_program(220_000);
    let list = files(&[("BIG.LS", &text)]);
    let mb = text.len() as f64 / 1e6;
    let t0 = cpu_time();
    let p = FanucLs.parse(list, &NcOptions::default()).unwrap();
    let t1 = cpu_time();
    let out = FanucLs.rewrite(&p, &ProgramEdits::default(), &NcOptions::default()).unwrap();
    let t2 = cpu_time();
    assert_eq!(out[0].text, text);
    println!(
        "{mb:.1} MB, {} motions (CPU time): parse {:.0} MB/s, rewrite {:.0} MB/s, parse + rewrite {:.0} MB/s",
        p.motions.len(),
        mb / (t1 - t0),
        mb / (t2 - t1),
        mb / (t2 - t0)
    );
    let mut e = ProgramEdits::default();
    for i in (0..p.motions.len()).step_by(3) {
        e.feeds.insert(i, FeedEdit::Set(0.031));
    }
    let t3 = cpu_time();
    let out = FanucLs.rewrite(&p, &e, &NcOptions::default()).unwrap();
    println!("rewrite with {} feed edits: {:.0} MB/s", e.feeds.len(), mb / (cpu_time() - t3));
    assert!(out[0].text.len() == text.len());
}

fn mutate(text: &str, ops: &[(usize, u8, u8)]) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    for &(pos, op, c) in ops {
        if b.is_empty() {
            break;
        }
        let i = pos % b.len();
        match op % 4 {
            0 => {
                let table = b" :;[]{}P=,.-0123456789\r\nLJC%'";
                b[i] = table[c as usize % table.len()];
            }
            1 => {
                b.remove(i);
            }
            2 => {
                let j = (i + c as usize).min(b.len());
                b.drain(i..j);
            }
            _ => {
                let line_end = b[i..].iter().position(|&x| x == b'\n').map_or(b.len(), |p| i + p + 1);
                let dup: Vec<u8> = b[i..line_end].to_vec();
                b.splice(i..i, dup);
            }
        }
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        fuzz_parse(&bytes);
        let mut b = b"/PROG X\n/MN\n".to_vec();
        b.extend_from_slice(&bytes);
        fuzz_parse(&b);
    }

    #[test]
    fn mutated_samples_never_panic(ops in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..6), which in 0..2usize) {
        let text = if which == 0 { FACE } else { DRILL_MAIN };
        fuzz_parse(&mutate(text, &ops));
    }

    #[test]
    fn random_edit_sets_round_trip(picks in proptest::collection::vec((2usize..91, 0.001f64..0.2, any::<bool>(), 0.05f64..0.95), 1..8)) {
        let p = pocket();
        let mut edits = ProgramEdits::default();
        for (i, v, split, f) in picks {
            let lin = matches!(p.motions[i].interpolation, Interpolation::Linear | Interpolation::Circular { .. });
            if !lin { continue; }
            let e = if split {
                FeedEdit::Split(vec![FeedSegment { end_fraction: f, feed: v }, FeedSegment { end_fraction: 1.0, feed: v * 0.5 + 0.001 }])
            } else {
                FeedEdit::Set(v)
            };
            edits.feeds.insert(i, e);
        }
        let out = FanucLs.rewrite(&p, &edits, &NcOptions::default());
        let Ok(out) = out else { return Err(TestCaseError::fail(format!("{:?}", out.err()))) };
        let q = FanucLs.parse(out, &NcOptions::default()).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let inserted = edits.feeds.values().filter(|e| matches!(e, FeedEdit::Split(_))).count();
        prop_assert_eq!(q.motions.len(), p.motions.len() + inserted);
        let mut shift = 0;
        for (i, a) in p.motions.iter().enumerate() {
            match edits.feeds.get(&i) {
                None => prop_assert!(same_motion(a, &q.motions[i + shift]), "motion {}", i),
                Some(FeedEdit::Set(v)) => {
                    let b = &q.motions[i + shift];
                    prop_assert_eq!(&a.target, &b.target);
                    prop_assert!((tcp(&b.feed) - (v * 1e3).round().max(1.0) * 1e-3).abs() < 1e-12);
                }
                Some(FeedEdit::Corrected(_)) => unreachable!("the strategy makes no target corrections"),
                Some(FeedEdit::Split(s)) => {
                    shift += 1;
                    let b = &q.motions[i + shift];
                    prop_assert_eq!(&a.target, &b.target);
                    prop_assert!((tcp(&b.feed) - (s[1].feed * 1e3).round().max(1.0) * 1e-3).abs() < 1e-12);
                    let mid = &q.motions[i + shift - 1];
                    prop_assert!((tcp(&mid.feed) - (s[0].feed * 1e3).round().max(1.0) * 1e-3).abs() < 1e-12);
                }
            }
        }
    }
}
