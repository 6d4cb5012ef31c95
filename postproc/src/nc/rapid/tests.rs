#![allow(clippy::unwrap_used)]

use super::lex;
use super::paging;
use super::read;
use super::*;
use crate::nc::{Feed, Interpolation, Motion, Target};
use approx::assert_relative_eq;
use nalgebra::{UnitQuaternion, Vector3};

const POCKET: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/rapid/PocketMill.mod"));
const FACE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/rapid/FaceMill.prg"));
const SURFACE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/rapid/SurfaceFinish.mod"));

fn file(name: &str, text: &str) -> SourceFile {
    SourceFile { name: name.into(), path: None, text: text.into() }
}

fn parse1(name: &str, text: &str) -> NcProgram {
    match Rapid.parse(vec![file(name, text)], &NcOptions::default()) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

fn errors(text: &str) -> Vec<(usize, usize, String)> {
    match Rapid.parse(vec![file("t.mod", text)], &NcOptions::default()) {
        Ok(_) => panic!("expected errors"),
        Err(e) => e.0.iter().map(|d| (d.line, d.column, d.message.clone())).collect(),
    }
}

fn pos_mm(m: &Motion) -> Vector3<f64> {
    match &m.target {
        Target::Pose { pose, .. } => pose.translation.vector * 1000.0,
        _ => panic!("not a pose"),
    }
}

fn samples() -> Vec<(&'static str, &'static str)> {
    vec![("PocketMill.mod", POCKET), ("FaceMill.prg", FACE), ("SurfaceFinish.mod", SURFACE)]
}

#[test]
fn fast_number_path_rounds_like_the_std_parser() {
    for s in [
        "0",
        "12.5",
        ".5",
        "5.",
        "9E9",
        "9E+09",
        "1e-3",
        "0.0436194",
        "1025.513",
        "123456789012345",
        "0.1",
        "3.14159265358979",
        "7E22",
        "1E-22",
        "00012.5000",
    ] {
        let fast = read::fast_f64(s);
        let std: f64 = s.parse().unwrap();
        assert_eq!(fast, Some(std), "{s}");
    }
    for s in ["1234567890123456", "1e23", "1e-23", "1e", "1e1000", "abc"] {
        assert_eq!(read::fast_f64(s), None, "{s}");
    }
}

proptest::proptest! {
    #[test]
    fn fast_number_path_is_exact(m in 0u64..999_999_999_999_999, frac in 0u32..15) {
        let digits = m.to_string();
        let f = frac.min(digits.len() as u32) as usize;
        let s = format!("{}.{}", &digits[..digits.len() - f], &digits[digits.len() - f..]);
        let std: f64 = s.parse().unwrap();
        proptest::prop_assert_eq!(read::fast_f64(&s), Some(std), "{}", s);
    }
}

#[test]
fn every_sample_parses_and_rewrites_byte_identical() {
    for (name, text) in samples() {
        let p = parse1(name, text);
        assert!(!p.motions.is_empty(), "{name}");
        let out = Rapid.rewrite(&p, &ProgramEdits::default(), &NcOptions::default()).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].text, text, "{name}");
    }
}

#[test]
fn pocket_values_are_read_exactly() {
    let p = parse1("PocketMill.mod", POCKET);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    assert_eq!(p.motions.len(), 20);
    // MoveAbsJ jHome, v500, fine, tSpindle;
    let m0 = &p.motions[0];
    assert_eq!(m0.interpolation, Interpolation::Joint);
    match &m0.target {
        Target::Joints(q) => {
            let deg = [0.0f64, -10.0, 30.0, 0.0, 70.0, 0.0];
            for i in 0..6 {
                assert_relative_eq!(q[i], deg[i].to_radians(), epsilon = 1e-15);
            }
        }
        _ => panic!(),
    }
    assert_eq!(m0.feed, Feed::Tcp(0.5));
    assert_eq!(m0.frame, FrameId::Base);
    assert_eq!(m0.tool, Some(FrameId::Name("tSpindle".into())));
    // MoveJ pApproach, v1000 .. \WObj:=wobjPart
    let m1 = &p.motions[1];
    assert_eq!(m1.interpolation, Interpolation::Joint);
    assert_eq!(m1.feed, Feed::Tcp(1.0));
    assert_eq!(m1.frame, FrameId::Name("wobjPart".into()));
    assert_relative_eq!(pos_mm(m1), Vector3::new(10.0, 10.0, 100.0), epsilon = 1e-12);
    match &m1.target {
        Target::Pose { pose, configuration } => {
            // [0,0,1,0] = w 0, x 0, y 1, z 0: 180 deg about y, tool z down
            let z = pose.rotation * Vector3::z();
            assert_relative_eq!(z, -Vector3::z(), epsilon = 1e-15);
            let c = configuration.as_ref().unwrap();
            assert_eq!(c.raw, "[0,0,0,0]");
            assert_eq!(c.decoded, Some(robomach::deviation::Configuration { back: false, elbow_down: false, flip: false }));
        }
        _ => panic!(),
    }
    // vPlunge = 4 mm/s, declared; vMill = 12.5 mm/s
    assert_eq!(p.motions[3].feed, Feed::Tcp(0.004));
    assert_eq!(p.motions[4].feed, Feed::Tcp(0.0125));
    // arrays: pCorner{2} = [90,90,-3] with conf [-1,0,-1,0]
    assert_relative_eq!(pos_mm(&p.motions[5]), Vector3::new(90.0, 90.0, -3.0), epsilon = 1e-12);
    // MoveC: via and end
    let mc = &p.motions[8];
    match &mc.interpolation {
        Interpolation::Circular { via } => match via.as_ref() {
            Target::Pose { pose, .. } => {
                assert_relative_eq!(pose.translation.vector * 1e3, Vector3::new(25.0, 45.0, -3.0), epsilon = 1e-12)
            }
            _ => panic!(),
        },
        _ => panic!("{:?}", mc.interpolation),
    }
    assert_relative_eq!(pos_mm(mc), Vector3::new(40.0, 60.0, -3.0), epsilon = 1e-12);
    // \V:=300 and \T:=4
    let mv = &p.motions[18];
    assert_eq!(mv.feed, Feed::Tcp(0.3));
    let fs = mv.feed_span.unwrap();
    assert_eq!(&POCKET[fs.start..fs.end], "300");
    let mt = &p.motions[19];
    assert_eq!(mt.feed, Feed::Duration(4.0));
    let fs = mt.feed_span.unwrap();
    assert_eq!(&POCKET[fs.start..fs.end], "v500 \\T:=4");
    // spans
    let m2 = &p.motions[2];
    assert_eq!(&POCKET[m2.statement.start..m2.statement.end], "MoveL p10, v200, z1, tSpindle\\WObj:=wobjPart;");
    let fs = m2.feed_span.unwrap();
    assert_eq!(&POCKET[fs.start..fs.end], "v200");
    let ts = m2.target_span.unwrap();
    assert!(POCKET[ts.start..ts.end].starts_with("[[10,10,5]"));
    assert_eq!(ts.line, 14);
    assert_eq!(m2.statement.line, 26);
    // the frame: uframe * oframe
    assert_eq!(p.frames.len(), 1);
    let f = &p.frames[0];
    assert_eq!(f.id, FrameId::Name("wobjPart".into()));
    let rz = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.9961947, 0.0, 0.0, 0.0871557));
    let expected = Vector3::new(1.25 + 0.05, -0.32 + 0.02, 0.48);
    assert_relative_eq!(f.pose.translation.vector, expected, epsilon = 1e-12);
    assert_relative_eq!(f.pose.rotation.angle_to(&rz), 0.0, epsilon = 1e-9);
    assert_relative_eq!(f.pose.rotation.angle(), 10f64.to_radians(), epsilon = 1e-6);
}

#[test]
fn tools_are_listed() {
    let p = parse_rapid(vec![file("PocketMill.mod", POCKET)]).unwrap();
    assert_eq!(p.tools.len(), 1);
    assert_eq!(p.tools[0].id, FrameId::Name("tSpindle".into()));
    assert_relative_eq!(p.tools[0].tframe.translation.vector, Vector3::new(0.0, 0.0, 0.2365), epsilon = 1e-15);
}

#[test]
fn face_mill_prg_header_base_frame_and_instructions() {
    let p = parse1("FaceMill.prg", FACE);
    assert_eq!(p.motions.len(), 10);
    assert!(p.frames.is_empty());
    assert!(p.motions.iter().all(|m| m.frame == FrameId::Base));
    // TriggL pFace{1}, v100, tgSpindle, fine, tFace;
    assert_eq!(p.motions[2].interpolation, Interpolation::Linear);
    assert_eq!(p.motions[2].feed, Feed::Tcp(0.1));
    assert_eq!(p.motions[3].feed, Feed::Tcp(0.025));
    // conf [0,-1,0,1]: cfx 1 = axis 5 negative
    match &p.motions[3].target {
        Target::Pose { configuration: Some(c), .. } => {
            assert_eq!(c.raw, "[0,-1,0,1]");
            assert!(c.decoded.unwrap().flip);
        }
        _ => panic!(),
    }
    assert_eq!(p.motions[8].interpolation, Interpolation::Linear);
    assert_eq!(p.motions[8].feed, Feed::Tcp(0.5));
    assert_eq!(p.motions[0].statement.line, 21);
}

#[test]
fn surface_has_many_motions() {
    let p = parse1("SurfaceFinish.mod", SURFACE);
    assert_eq!(p.motions.len(), 1247);
    assert_eq!(p.motions[1].feed, Feed::Tcp(0.15));
    assert_eq!(p.motions[2].feed, Feed::Tcp(0.04));
}

// ---------------------------------------------------------------------------------------------
// helpers for edit tests
// ---------------------------------------------------------------------------------------------

fn rewrite(p: &NcProgram, edits: &ProgramEdits) -> Vec<SourceFile> {
    match Rapid.rewrite(p, edits, &NcOptions::default()) {
        Ok(f) => f,
        Err(e) => panic!("{e}"),
    }
}

fn rewrite_err(p: &NcProgram, edits: &ProgramEdits) -> String {
    match Rapid.rewrite(p, edits, &NcOptions::default()) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

fn reparse(files: Vec<SourceFile>) -> NcProgram {
    match Rapid.parse(files, &NcOptions::default()) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

/// Same motion apart from spans.
fn same_motion(a: &Motion, b: &Motion) -> bool {
    a.interpolation == b.interpolation && a.target == b.target && a.feed == b.feed && a.frame == b.frame && a.tool == b.tool
}

/// Lines removed from `old` and added in `new` (longest common subsequence).
fn diff_lines<'a>(old: &'a str, new: &'a str) -> (Vec<&'a str>, Vec<&'a str>) {
    let a: Vec<&str> = old.split_inclusive('\n').collect();
    let b: Vec<&str> = new.split_inclusive('\n').collect();
    let (n, m) = (a.len(), b.len());
    let mut l = vec![0u32; (n + 1) * (m + 1)];
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            l[i * (m + 1) + j] = if a[i] == b[j] {
                l[(i + 1) * (m + 1) + j + 1] + 1
            } else {
                l[(i + 1) * (m + 1) + j].max(l[i * (m + 1) + j + 1])
            };
        }
    }
    let (mut i, mut j) = (0, 0);
    let (mut rem, mut add) = (Vec::new(), Vec::new());
    while i < n || j < m {
        if i < n && j < m && a[i] == b[j] {
            i += 1;
            j += 1;
        } else if j < m && (i == n || l[i * (m + 1) + j + 1] >= l[(i + 1) * (m + 1) + j]) {
            add.push(b[j]);
            j += 1;
        } else {
            rem.push(a[i]);
            i += 1;
        }
    }
    (rem, add)
}

fn feeds(edits: &[(usize, FeedEdit)]) -> ProgramEdits {
    ProgramEdits { feeds: edits.iter().cloned().collect(), ..Default::default() }
}

fn tcp(m: &Motion) -> f64 {
    match m.feed {
        Feed::Tcp(v) => v,
        other => panic!("{other:?}"),
    }
}

use crate::nc::{FeedEdit, FeedSegment, PlacementEdit};

#[test]
fn feed_set_declares_a_new_speeddata_and_changes_nothing_else() {
    let p = parse1("PocketMill.mod", POCKET);
    // motions 10 and 12 use the shared vMill; 13 gets the same value as 10
    let out = rewrite(&p, &feeds(&[(10, FeedEdit::Set(0.02)), (12, FeedEdit::Set(0.0083)), (13, FeedEdit::Set(0.02))]));
    let (rem, add) = diff_lines(POCKET, &out[0].text);
    assert_eq!(rem.len(), 3, "{rem:?}");
    assert_eq!(
        add,
        [
            "    VAR speeddata vRm1:=[20,500,5000,1000];\r\n",
            "    VAR speeddata vRm2:=[8.3,500,5000,1000];\r\n",
            "        MoveL [[20,20,-3],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]],   vRm1, z1, tSpindle \\WObj:=wobjPart;\r\n",
            "        MoveL [[80,26,-3],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vRm2, z1, tSpindle \\WObj:=wobjPart;\r\n",
            "        MoveL [[20,26,-3],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vRm1, z1, tSpindle \\WObj:=wobjPart;\r\n",
        ]
    );
    // the shared declaration is untouched
    assert!(out[0].text.contains("    VAR speeddata vMill := [12.5,500,5000,1000];\r\n"));
    let q = reparse(out);
    assert_eq!(q.motions.len(), p.motions.len());
    for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
        match i {
            10 | 13 => assert_eq!(b.feed, Feed::Tcp(0.02)),
            12 => assert_relative_eq!(tcp(b), 0.0083, epsilon = 1e-12),
            _ => assert!(same_motion(a, b), "motion {i} changed"),
        }
        assert_eq!(a.target, b.target);
    }
}

#[test]
fn feed_set_on_v_and_t_arguments() {
    let p = parse1("PocketMill.mod", POCKET);
    let out = rewrite(&p, &feeds(&[(18, FeedEdit::Set(0.25)), (19, FeedEdit::Set(0.4))]));
    let (rem, add) = diff_lines(POCKET, &out[0].text);
    assert_eq!(rem.len(), 2);
    assert_eq!(
        add,
        [
            "    VAR speeddata vRm1:=[400,500,5000,1000];\r\n",
            "        MoveL [[50,50,100],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v500 \\V:=250, z10, tSpindle \\WObj:=wobjPart;\r\n",
            "        MoveAbsJ jHome, vRm1, fine, tSpindle;\r\n",
        ]
    );
    let q = reparse(out);
    assert_eq!(q.motions[18].feed, Feed::Tcp(0.25));
    assert_eq!(q.motions[19].feed, Feed::Tcp(0.4));
}

#[test]
fn feed_set_follows_the_number_style_and_template() {
    // FaceMill: `CONST speeddata vFace := [ 25, 300, 5000, 1000 ];` is the template
    let p = parse1("FaceMill.prg", FACE);
    let out = rewrite(&p, &feeds(&[(3, FeedEdit::Set(0.03125)), (2, FeedEdit::Set(0.05))]));
    let (_, add) = diff_lines(FACE, &out[0].text);
    assert_eq!(
        add,
        [
            "\tCONST speeddata vRm1 := [ 50, 500, 5000, 1000 ];\n",
            "\tCONST speeddata vRm2 := [ 31.2, 300, 5000, 1000 ];\n",
            "\t\tTriggL pFace{1}, vRm1, tgSpindle, fine, tFace;\n",
            "\t\tMoveL pFace{2}, vRm2, z5, tFace;\n",
        ]
    );
    let q = reparse(out);
    assert_eq!(q.motions[2].feed, Feed::Tcp(0.05));
    assert_relative_eq!(tcp(&q.motions[3]), 0.0312, epsilon = 1e-12);
}

#[test]
fn split_inserts_points_on_the_line_and_keeps_the_end() {
    let p = parse1("PocketMill.mod", POCKET);
    // motion 11: [[20,20,-3]] -> [[80,20,-3]]
    let segs = vec![
        FeedSegment { end_fraction: 0.25, feed: 0.01 },
        FeedSegment { end_fraction: 0.6, feed: 0.015 },
        FeedSegment { end_fraction: 1.0, feed: 0.02 },
    ];
    let out = rewrite(&p, &feeds(&[(11, FeedEdit::Split(segs))]));
    let (rem, add) = diff_lines(POCKET, &out[0].text);
    assert_eq!(
        rem,
        ["        MoveL [[80,20,-3],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vMill, z1, tSpindle \\WObj:=wobjPart;\r\n"]
    );
    assert_eq!(
        add,
        [
            "    VAR speeddata vRm1:=[10,500,5000,1000];\r\n",
            "    VAR speeddata vRm2:=[15,500,5000,1000];\r\n",
            "    VAR speeddata vRm3:=[20,500,5000,1000];\r\n",
            "        MoveL [[35,20,-3],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vRm1, z1, tSpindle \\WObj:=wobjPart;\r\n",
            "        MoveL [[56,20,-3],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vRm2, z1, tSpindle \\WObj:=wobjPart;\r\n",
            "        MoveL [[80,20,-3],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vRm3, z1, tSpindle \\WObj:=wobjPart;\r\n",
        ]
    );
    let q = reparse(out);
    assert_eq!(q.motions.len(), p.motions.len() + 2);
    for i in 0..11 {
        assert!(same_motion(&p.motions[i], &q.motions[i]));
    }
    for i in 12..p.motions.len() {
        assert!(same_motion(&p.motions[i], &q.motions[i + 2]), "motion {i}");
    }
    assert_relative_eq!(pos_mm(&q.motions[11]), Vector3::new(35.0, 20.0, -3.0), epsilon = 1e-9);
    assert_relative_eq!(pos_mm(&q.motions[12]), Vector3::new(56.0, 20.0, -3.0), epsilon = 1e-9);
    assert_eq!(q.motions[13].target, p.motions[11].target);
    assert_eq!([tcp(&q.motions[11]), tcp(&q.motions[12]), tcp(&q.motions[13])], [0.01, 0.015, 0.02]);
}

#[test]
fn split_interpolates_orientation_by_slerp() {
    let p = parse1("SurfaceFinish.mod", SURFACE);
    let (a, b) = match (&p.motions[1].target, &p.motions[2].target) {
        (Target::Pose { pose: a, .. }, Target::Pose { pose: b, .. }) => (*a, *b),
        _ => panic!(),
    };
    assert!(a.rotation.angle_to(&b.rotation) > 1e-5, "the sample turns the tool");
    let fr = [0.1, 0.37, 0.8];
    let segs: Vec<FeedSegment> = fr.iter().chain([1.0].iter()).map(|&f| FeedSegment { end_fraction: f, feed: 0.03 }).collect();
    let out = rewrite(&p, &feeds(&[(2, FeedEdit::Split(segs))]));
    let q = reparse(out);
    assert_eq!(q.motions.len(), p.motions.len() + 3);
    let len = (b.translation.vector - a.translation.vector).norm();
    let mut prev = a.translation.vector;
    for (k, &f) in fr.iter().enumerate() {
        let Target::Pose { pose, configuration } = &q.motions[2 + k].target else { panic!() };
        let pt = pose.translation.vector;
        // on the segment, at the fraction
        let along = (pt - a.translation.vector).dot(&(b.translation.vector - a.translation.vector)) / len;
        let off = ((pt - a.translation.vector) - (b.translation.vector - a.translation.vector) * (along / len)).norm();
        assert!(off < 1e-6, "{off}");
        let at_f = a.translation.vector + (b.translation.vector - a.translation.vector) * f;
        assert!((pt - at_f).norm() < 1e-6, "{along} {len} {f}");
        assert!((pt - prev).norm() > 0.0);
        prev = pt;
        let expected = a.rotation.slerp(&b.rotation, f);
        assert!(pose.rotation.angle_to(&expected) < 2e-6);
        assert_eq!(configuration.as_ref().unwrap().raw, "[0,0,-1,0]");
        assert_eq!(q.motions[2 + k].feed, Feed::Tcp(0.03));
    }
    assert_eq!(q.motions[5].target, p.motions[2].target);
}

#[test]
fn split_errors_are_clear() {
    let p = parse1("PocketMill.mod", POCKET);
    let seg = |f: f64| vec![FeedSegment { end_fraction: f, feed: 0.01 }, FeedSegment { end_fraction: 1.0, feed: 0.01 }];
    let e = rewrite_err(&p, &feeds(&[(8, FeedEdit::Split(seg(0.5)))]));
    assert!(e.contains("circular motions cannot be split exactly"), "{e}");
    let e = rewrite_err(&p, &feeds(&[(1, FeedEdit::Split(seg(0.5)))]));
    assert!(e.contains("only MoveL and MoveLDO can be split"), "{e}");
    let e = rewrite_err(&p, &feeds(&[(2, FeedEdit::Split(seg(1.5)))]));
    assert!(e.contains("must increase within (0, 1]"), "{e}");
    let e = rewrite_err(&p, &feeds(&[(50, FeedEdit::Set(0.1))]));
    assert!(e.contains("the program has 20 motions"), "{e}");
    let e = rewrite_err(&p, &feeds(&[(4, FeedEdit::Set(-1.0))]));
    assert!(e.contains("PocketMill.mod:36:9: error: motion 4: invalid feed -1 m/s"), "{e}");
}

#[test]
fn placement_goes_into_the_uframe() {
    let p = parse1("PocketMill.mod", POCKET);
    let old = p.frames[0].pose;
    let new =
        Isometry3::from_parts(nalgebra::Translation3::new(1.1, 0.25, 0.6), UnitQuaternion::from_euler_angles(0.0, 0.0, -0.4))
            * old;
    let edits = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..Default::default() };
    let out = rewrite(&p, &edits);
    let (rem, add) = diff_lines(POCKET, &out[0].text);
    assert_eq!(rem.len(), 1);
    assert!(rem[0].contains("PERS wobjdata wobjPart"));
    assert_eq!(add.len(), 1);
    assert!(add[0].starts_with("    PERS wobjdata wobjPart:=[FALSE,TRUE,\"\",[["), "{}", add[0]);
    assert!(add[0].ends_with(",[[50,20,0],[0.9961947,0,0,0.0871557]]];\r\n"), "oframe kept: {}", add[0]);
    let q = reparse(out);
    let f = &q.frames[0];
    assert!((f.pose.translation.vector - new.translation.vector).norm() < 1e-6);
    assert!(f.pose.rotation.angle_to(&new.rotation) < 1e-6);
    for (a, b) in p.motions.iter().zip(&q.motions) {
        assert!(same_motion(a, b));
    }
}

#[test]
fn placement_transforms_base_targets() {
    let p = parse1("FaceMill.prg", FACE);
    let old = Isometry3::translation(1.4, 0.0, 0.6);
    let new =
        Isometry3::from_parts(nalgebra::Translation3::new(1.3, 0.2, 0.65), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5));
    let d = new * old.inverse();
    let edits = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..Default::default() };
    let out = rewrite(&p, &edits);
    let q = reparse(out.clone());
    assert_eq!(q.motions.len(), p.motions.len());
    for (a, b) in p.motions.iter().zip(&q.motions) {
        let (Target::Pose { pose: pa, configuration: ca }, Target::Pose { pose: pb, configuration: cb }) = (&a.target, &b.target)
        else {
            panic!()
        };
        let expected = d * pa;
        assert!((pb.translation.vector - expected.translation.vector).norm() < 1e-6);
        assert!(pb.rotation.angle_to(&expected.rotation) < 2e-6);
        assert_eq!(ca, cb, "confdata kept");
        assert_eq!(a.feed, b.feed);
    }
    // only target lines changed: 6 array elements, pSafe, 2 inline targets
    let (rem, add) = diff_lines(FACE, &out[0].text);
    assert_eq!(rem.len(), 9, "{rem:?}");
    assert_eq!(add.len(), 9);
    // and a MoveAbsJ in wobj0 cannot follow
    let text = "MODULE m\n  PROC main()\n    MoveAbsJ [[0,0,0,0,90,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, fine, tool0;\n    MoveL [[900,0,500],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, fine, tool0;\n  ENDPROC\nENDMODULE\n";
    let p = parse1("m.mod", text);
    let e = rewrite_err(&p, &edits);
    assert!(e.contains("m.mod:3:5: error: motion 0: 1 MoveAbsJ joint target(s) cannot follow a re-placement"), "{e}");
}

#[test]
fn diagnostics_name_every_bad_line_with_its_column() {
    let text = "MODULE Bad
  CONST robtarget p1 := [[1,2,3],[1,0,0,0],[0,0,0,0]];
  VAR speeddata vX := [10,500,5000];
  PROC main()
    MoveL [[0,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1;
    MoveL pNope, v100, z1, tool0;
    MoveL Offs(p1,0,0,10), v100, z1, tool0;
    MoveL [[0,0,0],[0,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;
    MoveL [[0,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vWho, z1, tool0;
    IF TRUE THEN
      MoveL [[0,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;
    ENDIF
    WaitTime 1
  ENDPROC
ENDMODULE
";
    let mut e = errors(text);
    e.sort();
    let expected: [(usize, usize, &str); 9] = [
        (2, 53, "expected ',' before the external axes"),
        (3, 35, "expected ',' and 1 more values in the speeddata [v_tcp,v_ori,v_leax,v_reax] (4 values)"),
        (5, 5, "MoveL expects 4 arguments (ToPoint, Speed, Zone, Tool), found 3"),
        (6, 11, "unknown target pNope"),
        (7, 11, "function calls such as Offs(...) are not supported as targets"),
        (8, 20, "the orientation quaternion [q1,q2,q3,q4] has length 0"),
        (9, 68, "unknown speeddata vWho"),
        (11, 7, "motion inside IF/FOR/WHILE/TEST"),
        (13, 15, "expected ';' ending the statement"),
    ];
    assert_eq!(e.len(), expected.len(), "{e:#?}");
    for ((l, c, m), (el, ec, em)) in e.iter().zip(expected) {
        assert_eq!((*l, *c), (el, ec), "{m}");
        assert!(m.contains(em), "{m} / {em}");
    }
    // rendered like rustc, with the line
    let d = Rapid.parse(vec![file("t.mod", text)], &NcOptions::default()).unwrap_err();
    let s = d.to_string();
    assert!(s.contains("t.mod:6:11: error: unknown target pNope"), "{s}");
    assert!(s.contains("6 |     MoveL pNope, v100, z1, tool0;"), "{s}");
    assert!(s.ends_with("9 errors"), "{s}");
}

#[test]
fn calls_are_inlined_in_order_across_modules_with_guards() {
    let main = "MODULE MainModule
  PROC main()
    MoveL [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;
    Part;
    Part;
    SetDO doSpindle, 0;
    MoveL [[4,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;
    RETURN;
    MoveL [[5,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;
  ENDPROC
ENDMODULE
";
    let paths = "MODULE Paths
  CONST robtarget pA := [[2,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];
  PROC Part()
    movel pa, V200, Z1, TOOL0;
    Lift;
  ENDPROC
  LOCAL PROC Lift()
    MoveL Offset, v300, z1, tool0;
  ENDPROC
  LOCAL CONST robtarget Offset := [[3,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];
ENDMODULE
";
    let p = reparse(vec![file("MainModule.mod", main), file("Paths.mod", paths)]);
    let xs: Vec<f64> = p.motions.iter().map(|m| pos_mm(m).x).collect();
    assert_eq!(xs, [1.0, 2.0, 3.0, 2.0, 3.0, 4.0]);
    assert_eq!(p.motions[1].feed, Feed::Tcp(0.2));
    assert_eq!(p.motions[1].statement.file, 1);
    assert_eq!(p.motions[1].statement, p.motions[3].statement, "one statement, run twice");
    // the same statement must get the same edit
    let e = rewrite_err(&p, &feeds(&[(1, FeedEdit::Set(0.1))]));
    assert!(e.contains("motions [1, 3] are one statement"), "{e}");
    let out = rewrite(&p, &feeds(&[(1, FeedEdit::Set(0.1)), (3, FeedEdit::Set(0.1))]));
    let q = reparse(out);
    assert_eq!(q.motions[3].feed, Feed::Tcp(0.1));

    let rec = "MODULE R
  PROC main()
    A;
  ENDPROC
  PROC A()
    MoveL [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;
    FOR i FROM 1 TO 3 DO
      B;
    ENDFOR
    IF bFlag B;
    A;
  ENDPROC
  PROC B()
    MoveL [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;
  ENDPROC
ENDMODULE
";
    let e = errors(rec);
    let msgs: Vec<String> = e.iter().map(|(l, c, m)| format!("{l}:{c}: {m}")).collect();
    assert_eq!(msgs.len(), 3, "{msgs:#?}");
    assert!(msgs[0].starts_with("8:7: call of B (which moves the robot) inside IF/FOR/WHILE/TEST"), "{msgs:#?}");
    assert!(msgs[1].starts_with("10:14: call of B (which moves the robot) in a compact IF"), "{msgs:#?}");
    assert!(msgs[2].starts_with("11:5: recursive call of A"), "{msgs:#?}");
}

#[test]
fn warnings_and_unsupported_things() {
    let text = "MODULE W
  PERS wobjdata wConv := [FALSE,FALSE,\"CNV1\",[[0,0,0],[1,0,0,0]],[[0,0,0],[1,0,0,0]]];
  PERS wobjdata wHeld := [TRUE,TRUE,\"\",[[0,0,0],[1,0,0,0]],[[0,0,0],[1,0,0,0]]];
  PROC main()
    VelSet 50, 800;
    MoveL [[1,0,0],[2,0,0,0],[0,0,0,0],[100,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0 \\WObj:=wConv;
    MoveL [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vmax, z1, tool0 \\WObj:=wobjElsewhere;
  ERROR
    MoveL [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;
  ENDPROC
ENDMODULE
";
    let p = parse1("w.mod", text);
    assert_eq!(p.motions.len(), 2);
    assert_eq!(p.motions[1].feed, Feed::Maximum);
    assert_eq!(p.motions[1].frame, FrameId::Name("wobjElsewhere".into()));
    let w: Vec<String> = p.warnings.iter().map(|d| format!("{}:{}: {}", d.line, d.column, d.message)).collect();
    assert_eq!(w.len(), 5, "{w:#?}");
    assert!(w[0].starts_with("5:5: VelSet"));
    assert!(w.iter().any(|m| m.contains("length 2.000000: normalized")), "{w:#?}");
    assert!(w.iter().any(|m| m.contains("moving user frame (ufprog FALSE, ufmec \"CNV1\")")), "{w:#?}");
    assert!(w.iter().any(|m| m.contains("external axis values")), "{w:#?}");
    assert!(w.iter().any(|m| m.starts_with("9:5: motions in ERROR")), "{w:#?}");
    // the quaternion [2,0,0,0] is read normalized
    match &p.motions[0].target {
        Target::Pose { pose, .. } => assert_relative_eq!(pose.rotation.angle(), 0.0),
        _ => panic!(),
    }
    let bad = "MODULE U
  PERS wobjdata wHeld := [TRUE,TRUE,\"\",[[0,0,0],[1,0,0,0]],[[0,0,0],[1,0,0,0]]];
  PERS tooldata tFixed := [FALSE,[[0,0,100],[1,0,0,0]],[1,[0,0,1],[1,0,0,0],0,0,0]];
  VAR speeddata vVar := [10,500,5000,1000];
  PROC main()
    MoveL [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0 \\WObj:=wHeld;
    MoveL [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tFixed;
    vVar.v_tcp := 20;
    MoveL [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vVar, z1, tool0;
    SearchL di1, sp, [[1,0,0],[1,0,0,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, tool0;
    PDispOn \\ExeP:=p1, p2, tool0;
  ENDPROC
ENDMODULE
";
    let e = errors(bad);
    let msgs: Vec<String> = e.iter().map(|(l, _, m)| format!("{l}: {m}")).collect();
    assert_eq!(msgs.len(), 5, "{msgs:#?}");
    assert!(msgs.iter().any(|m| m.starts_with("6: work object wHeld is held by the robot")));
    assert!(msgs.iter().any(|m| m.starts_with("7: tool tFixed is stationary")));
    assert!(msgs.iter().any(|m| m.starts_with("9: vVar is changed by an assignment on line 8")));
    assert!(msgs.iter().any(|m| m.starts_with("10: motion instruction SearchL is not supported")));
    assert!(msgs.iter().any(|m| m.starts_with("11: PDispOn displaces the targets")));
}

fn check_pages(original: &NcProgram, out: &[SourceFile], n: usize) -> NcProgram {
    for f in out {
        assert!(paging::line_count(&f.text) <= n, "{}: {} lines", f.name, paging::line_count(&f.text));
    }
    let q = reparse(out.to_vec());
    assert_eq!(q.motions.len(), original.motions.len());
    for (i, (a, b)) in original.motions.iter().zip(&q.motions).enumerate() {
        assert!(same_motion(a, b), "motion {i}: {a:?} / {b:?}");
    }
    q
}

#[test]
fn paging_moves_long_bodies_into_called_modules() {
    let p = parse1("samples/rapid/SurfaceFinish.mod", SURFACE);
    let edits = ProgramEdits { max_lines_per_file: Some(200), ..Default::default() };
    let out = rewrite(&p, &edits);
    assert!(out.len() >= 8, "{}", out.len());
    assert_eq!(out[0].name, "samples/rapid/SurfaceFinish.mod");
    assert_eq!(out[1].name, "samples/rapid/SurfaceFinish_1.mod");
    assert!(out[1].text.starts_with("MODULE SurfaceFinish_1\n  PROC Finish_1()\n    ! pass 1\n"), "{}", &out[1].text[..200]);
    assert!(out[1].text.ends_with("  ENDPROC\nENDMODULE\n"));
    assert!(out[0].text.contains("  PROC Finish()\n    Finish_1;\n    Finish_2;\n"), "{}", out[0].text);
    check_pages(&p, &out, 200);
    // within the limit: nothing changes
    let edits = ProgramEdits { max_lines_per_file: Some(2000), ..Default::default() };
    assert_eq!(rewrite(&p, &edits)[0].text, SURFACE);
    // too small a page
    let edits = ProgramEdits { max_lines_per_file: Some(4), ..Default::default() };
    let e = rewrite_err(&p, &edits);
    assert!(e.contains("a page needs at least 5 lines"), "{e}");
}

#[test]
fn paging_moves_declared_targets_with_their_page_and_keeps_crlf_and_headers() {
    let mut text = String::from(
        "%%%\r\n  VERSION:1\r\n  LANGUAGE:ENGLISH\r\n%%%\r\n\r\nMODULE Decl\r\n  VAR speeddata vCut:=[20,500,5000,1000];\r\n",
    );
    for i in 0..300 {
        text.push_str(&format!("  CONST robtarget p{i}:=[[{i},0,{}],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\r\n", i % 7));
    }
    text.push_str("  CONST robtarget pShared:=[[0,0,50],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\r\n");
    text.push_str("  PROC main()\r\n    MoveJ pShared, v1000, z10, tool0;\r\n");
    for i in 0..300 {
        text.push_str(&format!("    MoveL p{i}, vCut, z1, tool0;\r\n"));
    }
    text.push_str("    MoveJ pShared, v1000, fine, tool0;\r\n  ENDPROC\r\nENDMODULE\r\n");
    let p = parse1("Decl.mod", &text);
    let edits = ProgramEdits {
        max_lines_per_file: Some(120),
        feeds: [(5, FeedEdit::Set(0.03))].into_iter().collect(),
        ..Default::default()
    };
    let out = rewrite(&p, &edits);
    let q = reparse(out.clone());
    assert_eq!(q.motions[5].feed, Feed::Tcp(0.03));
    for f in &out {
        assert!(paging::line_count(&f.text) <= 120, "{}: {}", f.name, paging::line_count(&f.text));
        assert!(!f.text.replace("\r\n", "").contains('\n'), "CRLF kept in {}", f.name);
    }
    assert!(
        out[1].text.starts_with("%%%\r\n  VERSION:1\r\n  LANGUAGE:ENGLISH\r\n%%%\r\nMODULE Decl_1\r\n  CONST robtarget p0:="),
        "{}",
        &out[1].text[..300]
    );
    assert!(out[0].text.contains("pShared:="), "the shared target stays");
    assert!(out[0].text.contains("vRm1:=[30,500,5000,1000]"));
    // the same motions except the edited feed
    let mut expected = p.clone();
    expected.motions[5].feed = Feed::Tcp(0.03);
    check_pages(&expected, &out, 120);
}

#[test]
fn paging_refuses_what_it_cannot_do() {
    let mut text = String::from(
        "MODULE L\n  LOCAL CONST robtarget pL:=[[0,0,50],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\n  PROC main()\n",
    );
    for i in 0..50 {
        text.push_str(&format!("    MoveL [[{i},0,0],[0,0,1,0],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]], v100, z1, tool0;\n"));
    }
    text.push_str("    MoveL pL, v100, z1, tool0;\n    MoveL pL, v100, z1, tool0;\n  ENDPROC\n  PROC other()\n    MoveL pL, v100, z1, tool0;\n  ENDPROC\nENDMODULE\n");
    let p = parse1("L.mod", &text);
    let e = rewrite_err(&p, &ProgramEdits { max_lines_per_file: Some(30), ..Default::default() });
    assert!(e.contains("uses the LOCAL pl of module L"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// properties
// ---------------------------------------------------------------------------------------------

use proptest::prelude::*;

fn splittable(p: &NcProgram, i: usize) -> bool {
    let m = &p.motions[i];
    let text = &p.files[m.statement.file].text[m.statement.start..m.statement.end];
    let word: String = text.chars().take_while(|c| c.is_ascii_alphabetic()).collect::<String>().to_ascii_lowercase();
    i > 0
        && (word == "movel" || word == "moveldo")
        && matches!(p.motions[i - 1].target, Target::Pose { .. })
        && p.motions[i - 1].frame == m.frame
        && p.motions[i - 1].tool == m.tool
        && (pos_mm(&p.motions[i - 1]) - pos_mm(m)).norm() > 1e-6
}

#[derive(Debug, Clone)]
enum Ed {
    Keep,
    Set(f64),
    Split(Vec<f64>, f64),
}

fn ed() -> impl Strategy<Value = Ed> {
    prop_oneof![
        4 => Just(Ed::Keep),
        2 => (0.001f64..0.5).prop_map(Ed::Set),
        1 => (proptest::collection::btree_set(1u32..999, 1..4), 0.001f64..0.5)
            .prop_map(|(s, v)| Ed::Split(s.into_iter().map(|x| f64::from(x) / 1000.0).collect(), v)),
    ]
}

fn check_random_edits(name: &str, text: &str, eds: &[Ed]) -> Result<(), TestCaseError> {
    let p = parse1(name, text);
    let mut edits = ProgramEdits::default();
    for (i, e) in eds.iter().enumerate().take(p.motions.len()) {
        match e {
            Ed::Keep => {}
            Ed::Set(v) => {
                edits.feeds.insert(i, FeedEdit::Set(*v));
            }
            Ed::Split(fr, v) if splittable(&p, i) => {
                let mut segs: Vec<FeedSegment> =
                    fr.iter().map(|&f| FeedSegment { end_fraction: f, feed: *v * (1.0 + f) }).collect();
                segs.push(FeedSegment { end_fraction: 1.0, feed: *v });
                edits.feeds.insert(i, FeedEdit::Split(segs));
            }
            Ed::Split(..) => {}
        }
    }
    let out = rewrite(&p, &edits);
    let q = reparse(out);
    let near = |a: f64, b: f64| (a - b).abs() <= 0.005 * b + 1e-12;
    let mut j = 0;
    for (i, m) in p.motions.iter().enumerate() {
        match edits.feeds.get(&i) {
            None => {
                prop_assert!(same_motion(m, &q.motions[j]), "motion {} -> {}", i, j);
                j += 1;
            }
            Some(FeedEdit::Set(v)) => {
                let n = &q.motions[j];
                prop_assert_eq!(&n.target, &m.target);
                match (m.feed, n.feed) {
                    (_, Feed::Tcp(x)) => prop_assert!(near(x, *v), "{} vs {}", x, v),
                    other => prop_assert!(false, "{:?}", other),
                }
                j += 1;
            }
            Some(FeedEdit::Corrected(_)) => unreachable!("the strategy makes no target corrections"),
            Some(FeedEdit::Split(segs)) => {
                let a = pos_mm(&p.motions[i - 1]);
                let b = pos_mm(m);
                for (k, s) in segs.iter().enumerate() {
                    let n = &q.motions[j + k];
                    prop_assert!(near(tcp(n), s.feed));
                    let expected = a + (b - a) * s.end_fraction;
                    prop_assert!((pos_mm(n) - expected).norm() < 1e-3, "{} {}", pos_mm(n), expected);
                }
                prop_assert_eq!(&q.motions[j + segs.len() - 1].target, &m.target);
                j += segs.len();
            }
        }
    }
    prop_assert_eq!(j, q.motions.len());
    Ok(())
}

/// Bytes that make RAPID-looking noise.
fn noise() -> impl Strategy<Value = u8> {
    prop_oneof![any::<u8>(), proptest::sample::select(b"[],;:=\\!\"0123456789.-+E MoveLCJ\n\r{}()%".to_vec())]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(data in proptest::collection::vec(noise(), 0..1500)) {
        fuzz_parse(&data);
        let mut with_module = b"MODULE m\nPROC main()\n".to_vec();
        with_module.extend_from_slice(&data);
        fuzz_parse(&with_module);
    }

    #[test]
    fn mutated_samples_never_panic(which in 0usize..2, muts in proptest::collection::vec((any::<proptest::sample::Index>(), 0u8..3, noise()), 1..6)) {
        let mut bytes = [POCKET, FACE][which].as_bytes().to_vec();
        for (at, op, b) in muts {
            if bytes.is_empty() {
                break;
            }
            let i = at.index(bytes.len());
            match op {
                0 => bytes[i] = b,
                1 => {
                    let end = (i + usize::from(b % 40)).min(bytes.len());
                    bytes.drain(i..end);
                }
                _ => bytes.insert(i, b),
            }
        }
        fuzz_parse(&bytes);
    }

    #[test]
    fn random_edit_sets_round_trip_pocket(eds in proptest::collection::vec(ed(), 20)) {
        check_random_edits("PocketMill.mod", POCKET, &eds)?;
    }

    #[test]
    fn random_edit_sets_round_trip_face(eds in proptest::collection::vec(ed(), 10)) {
        check_random_edits("FaceMill.prg", FACE, &eds)?;
    }

    #[test]
    fn random_placements_round_trip(x in -0.5f64..0.5, y in -0.5f64..0.5, z in -0.2f64..0.2, yaw in -3.0f64..3.0, tilt in -0.2f64..0.2, set in 0.002f64..0.2) {
        let d = Isometry3::from_parts(nalgebra::Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(tilt, 0.0, yaw));
        for (name, text) in [("PocketMill.mod", POCKET), ("FaceMill.prg", FACE)] {
            let p = parse1(name, text);
            let old = p.frames.first().map_or(Isometry3::identity(), |f| f.pose);
            let edits = ProgramEdits {
                placement: Some(PlacementEdit { old_frame: old, new_frame: d * old }),
                feeds: [(4, FeedEdit::Set(set))].into_iter().collect(),
                ..Default::default()
            };
            let q = reparse(rewrite(&p, &edits));
            for f in &q.frames {
                let o = p.frames.iter().find(|g| g.id == f.id).unwrap();
                let e = d * o.pose;
                prop_assert!((f.pose.translation.vector - e.translation.vector).norm() < 2e-6);
                prop_assert!(f.pose.rotation.angle_to(&e.rotation) < 2e-6);
            }
            for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
                if i == 4 {
                    prop_assert!((tcp(b) - set).abs() <= 0.005 * set);
                } else {
                    prop_assert_eq!(a.feed, b.feed);
                }
                match (&a.target, &b.target, &a.frame) {
                    (Target::Pose { pose: pa, .. }, Target::Pose { pose: pb, .. }, FrameId::Base) => {
                        let e = d * pa;
                        prop_assert!((pb.translation.vector - e.translation.vector).norm() < 2e-6);
                        prop_assert!(pb.rotation.angle_to(&e.rotation) < 3e-6);
                    }
                    _ => prop_assert_eq!(&a.target, &b.target),
                }
            }
        }
    }
}

/// Parse + rewrite throughput on a big generated program (run with
/// `cargo test --release -p robomach-postproc rapid_throughput -- --ignored --nocapture`).
#[test]
#[ignore]
fn rapid_throughput() {
    let mut text = String::with_capacity(64 << 20);
    text.push_str("MODULE Big\r\n  VAR speeddata vMill:=[12.5,500,5000,1000];\r\n  PERS wobjdata wP:=[FALSE,TRUE,\"\",[[1000,0,500],[1,0,0,0]],[[0,0,0],[1,0,0,0]]];\r\n  PROC main()\r\n");
    let mut i = 0usize;
    while text.len() < 50 << 20 {
        let x = (i % 1000) as f64 * 0.5;
        let y = (i / 1000) as f64 * 1.25;
        text.push_str(&format!(
            "    MoveL [[{x:.3},{y:.3},-2.5],[0.0436194,0,0.9990482,0],[0,0,-1,0],[9E9,9E9,9E9,9E9,9E9,9E9]], vMill, z1, tSpindle \\WObj:=wP;\r\n"
        ));
        i += 1;
    }
    text.push_str("  ENDPROC\r\nENDMODULE\r\n");
    let mb = text.len() as f64 / 1e6;
    // CPU time of this thread (the machine is shared): /proc/thread-self/schedstat, ns
    let cpu = || -> f64 {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()
            .and_then(|s| s.split_whitespace().next().and_then(|x| x.parse::<f64>().ok()))
            .map_or(f64::NAN, |ns| ns * 1e-9)
    };
    // best of 3 (the machine is shared)
    let (mut a, mut b, mut ca, mut cb) = (f64::INFINITY, f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..3 {
        let (t0, c0) = (std::time::Instant::now(), cpu());
        let p = parse1("Big.mod", &text);
        let (t1, c1) = (std::time::Instant::now(), cpu());
        let out = rewrite(&p, &feeds(&[(10, FeedEdit::Set(0.02))]));
        let (t2, c2) = (std::time::Instant::now(), cpu());
        assert_eq!(p.motions.len(), i);
        assert!(out[0].text.len() > text.len());
        a = a.min((t1 - t0).as_secs_f64());
        b = b.min((t2 - t1).as_secs_f64());
        ca = ca.min(c1 - c0);
        cb = cb.min(c2 - c1);
    }
    // many edits: every 4th motion a new feed (40 distinct values), every 50th split in 3
    let p = parse1("Big.mod", &text);
    let mut edits = ProgramEdits::default();
    for k in (1..p.motions.len()).step_by(4) {
        let v = 0.01 + (k % 40) as f64 * 0.0005;
        let e = if k % 50 == 1 {
            FeedEdit::Split(vec![
                FeedSegment { end_fraction: 0.3, feed: v },
                FeedSegment { end_fraction: 0.7, feed: v * 1.1 },
                FeedSegment { end_fraction: 1.0, feed: v },
            ])
        } else {
            FeedEdit::Set(v)
        };
        edits.feeds.insert(k, e);
    }
    let (t0, c0) = (std::time::Instant::now(), cpu());
    let out = rewrite(&p, &edits);
    let (t1, c1) = (std::time::Instant::now(), cpu());
    assert!(out[0].text.len() > text.len());
    println!(
        "RAPID rewrite with {} feed edits: wall {:.0} MB/s, cpu {:.0} MB/s",
        edits.feeds.len(),
        mb / (t1 - t0).as_secs_f64(),
        mb / (c1 - c0)
    );
    println!(
        "RAPID {mb:.1} MB, {i} motions: wall: parse {:.0} MB/s, rewrite {:.0} MB/s, parse+rewrite {:.0} MB/s; \
         cpu: parse {:.0} MB/s, rewrite {:.0} MB/s, parse+rewrite {:.0} MB/s",
        mb / a,
        mb / b,
        mb / (a + b),
        mb / ca,
        mb / cb,
        mb / (ca + cb)
    );
}

/// A number as a CAM post or a person may write it.
fn num_text() -> impl Strategy<Value = String> {
    prop_oneof![
        (-99999i64..99999).prop_map(|v| v.to_string()),
        (-99999.0f64..99999.0, 0usize..8).prop_map(|(v, d)| format!("{v:.d$}")),
        Just("9E9".to_owned()),
        Just("9E+09".to_owned()),
        Just("-0".to_owned()),
        Just(".5".to_owned()),
        Just("5.".to_owned()),
        Just("1e-3".to_owned()),
        Just("12345678901234567".to_owned()),
        Just("+3".to_owned()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// The byte-level robtarget reader agrees with the token parser (values, spans) whenever it
    /// accepts, and the token parser is used otherwise.
    #[test]
    fn fast_robtarget_agrees_with_the_token_parser(
        nums in proptest::collection::vec(num_text(), 17),
        pads in proptest::collection::vec(proptest::sample::select(vec!["", "", " ", "\t", "  "]), 40),
    ) {
        let mut t = String::new();
        let mut k = 0;
        let mut pad = |t: &mut String| { t.push_str(pads[k % pads.len()]); k += 1; };
        let mut n = 0;
        t.push('[');
        for (g, len) in [3usize, 4, 4, 6].iter().enumerate() {
            if g > 0 { pad(&mut t); t.push(','); }
            pad(&mut t);
            t.push('[');
            for i in 0..*len {
                if i > 0 { pad(&mut t); t.push(','); }
                pad(&mut t);
                t.push_str(&nums[n]);
                n += 1;
            }
            pad(&mut t);
            t.push(']');
        }
        pad(&mut t);
        t.push(']');
        let mut lex = lex::Lexer::new(&t, 0);
        let mut toks = Vec::new();
        loop {
            let x = lex.next_tok();
            if x.kind == lex::Kind::Eof { break; }
            toks.push(x);
        }
        let mut c = read::SliceCursor::new(&toks, &t, t.len() as u32, 1);
        let slow = read::robtarget(&mut c);
        if let Some((fast, end)) = read::fast_robtarget(t.as_bytes(), 0) {
            let slow = slow.map_err(|e| e.msg);
            prop_assert_eq!(Ok(fast.clone()), slow.clone(), "{}", t);
            prop_assert_eq!(end, t.len());
            let slow = slow.unwrap();
            let bits = |r: &read::RobTarget| r.pose.pos.iter().chain(&r.pose.quat).chain(&r.conf).map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&fast), bits(&slow), "{}", t);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Any page limit gives pages within the limit that read back as the same motions, or a
    /// clear error.
    #[test]
    fn random_page_limits(n in 6usize..700, which in 0usize..3) {
        let (name, text) = samples()[which];
        let p = parse1(name, text);
        match Rapid.rewrite(&p, &ProgramEdits { max_lines_per_file: Some(n), ..Default::default() }, &NcOptions::default()) {
            Ok(out) => {
                check_pages(&p, &out, n);
            }
            Err(e) => prop_assert!(e.to_string().contains("cannot page"), "{}", e),
        }
    }
}

#[test]
fn motions_become_a_toolpath_in_the_part_frame() {
    use crate::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
    use robomach::kinematics::Chain;
    use robomach::robot::{Frame, Robot};
    let p = parse1("PocketMill.mod", POCKET);
    let robot = Robot::gp225();
    let chain = Chain::new(&robot);
    let part = Frame::from(&p.frames[0].pose);
    let ctx = ToolpathContext { robot: Some(&robot), chain: &chain, tcp: Frame::identity(), part_in_base: part };
    let v = motions_to_toolpath(&p, &ctx, 1e-5).unwrap();
    // MoveL p10 (motion 2) lands at its robtarget in the part frame (wobjPart = the part)
    let at = v.iter().find(|x| x.motion == 2).unwrap();
    assert!((at.position * 1e3 - Vector3::new(10.0, 10.0, 5.0)).norm() < 1e-9);
    // the tool axis (tip toward spindle) is +z for the tool-down orientation [0,0,1,0]
    assert!((at.tool_axis.into_inner() - Vector3::z()).norm() < 1e-12);
    // cutting feed of a vMill motion
    let cut = v.iter().find(|x| x.motion == 10).unwrap();
    assert!((cut.feed - 0.0125).abs() < 1e-15);
}
