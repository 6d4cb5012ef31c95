#![allow(clippy::unwrap_used)]
use super::*;
use crate::nc::gcode_program::slerp_axis;
use crate::nc::{Feed, FeedEdit, FeedSegment, FrameId, Interpolation, Motion, PlacementEdit, SourceSpan};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

const SAMPLE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/apt/bracket-5axis.cl"));

fn file(text: &str) -> Vec<SourceFile> {
    vec![SourceFile { name: "bracket-5axis.cl".into(), path: None, text: text.into() }]
}

fn parse(text: &str) -> NcProgram {
    AptCldata.parse(file(text), &NcOptions::default()).unwrap_or_else(|e| panic!("unexpected errors:\n{e}"))
}

fn errors(text: &str) -> Diagnostics {
    match AptCldata.parse(file(text), &NcOptions::default()) {
        Ok(p) => panic!("expected errors, got {} motions", p.motions.len()),
        Err(d) => d,
    }
}

fn pos(m: &Motion) -> Vector3<f64> {
    match &m.target {
        Target::ToolAxis { position, .. } => *position,
        _ => panic!(),
    }
}

fn axis(m: &Motion) -> Vector3<f64> {
    match &m.target {
        Target::ToolAxis { axis, .. } => axis.into_inner(),
        _ => panic!(),
    }
}

fn tcp(m: &Motion) -> f64 {
    match m.feed {
        Feed::Tcp(v) => v,
        f => panic!("not a TCP feed: {f:?}"),
    }
}

fn text<'a>(p: &'a NcProgram, s: &SourceSpan) -> &'a str {
    &p.files[0].text[s.start..s.end]
}

fn mm(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z) * 1e-3
}

fn edits(feeds: Vec<(usize, FeedEdit)>) -> ProgramEdits {
    ProgramEdits { feeds: feeds.into_iter().collect(), ..ProgramEdits::default() }
}

fn rewrite_parse(p: &NcProgram, e: &ProgramEdits) -> (String, NcProgram) {
    let out = AptCldata.rewrite(p, e, &NcOptions::default()).unwrap_or_else(|d| panic!("rewrite failed:\n{d}"));
    let t = out[0].text.clone();
    (t.clone(), parse(&t))
}

/// Lines of `new` not matched (in order) by the lines of `old` outside `changed` (1-based).
fn added_lines<'a>(old: &str, new: &'a str, changed: &[usize]) -> Vec<&'a str> {
    let new_lines: Vec<&str> = new.split_inclusive('\n').collect();
    let mut added = Vec::new();
    let mut j = 0;
    for (i, l) in old.split_inclusive('\n').enumerate() {
        if changed.contains(&(i + 1)) {
            continue;
        }
        while j < new_lines.len() && new_lines[j] != l {
            added.push(new_lines[j]);
            j += 1;
        }
        assert!(j < new_lines.len(), "line {} ({l:?}) is missing in:\n{new}", i + 1);
        j += 1;
    }
    added.extend(&new_lines[j..]);
    added
}

fn same(a: &Motion, b: &Motion) -> bool {
    (&a.interpolation, &a.target, &a.feed, &a.frame, &a.tool) == (&b.interpolation, &b.target, &b.feed, &b.frame, &b.tool)
}

#[test]
fn sample_round_trips_byte_identical() {
    let p = parse(SAMPLE);
    assert_eq!(AptCldata.rewrite(&p, &ProgramEdits::default(), &NcOptions::default()).unwrap(), file(SAMPLE));
    assert!(text_edits(&p, &ProgramEdits::default(), &NcOptions::default()).unwrap().is_empty());
    let lf = SAMPLE.replace("\r\n", "\n");
    let q = parse(&lf);
    assert_eq!(AptCldata.rewrite(&q, &ProgramEdits::default(), &NcOptions::default()).unwrap(), file(&lf));
    fuzz_parse(SAMPLE.as_bytes());
}

#[test]
fn sample_values() {
    let p = parse(SAMPLE);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    assert_eq!(p.motions.len(), 77);
    let m = &p.motions;
    assert_eq!(m[0].interpolation, Interpolation::Rapid);
    assert_eq!(m[0].feed, Feed::Maximum);
    assert_eq!(pos(&m[0]), mm(-100.0, 0.0, 50.0));
    assert_eq!(m[0].tool, Some(FrameId::Number(1)));
    assert_eq!(m[0].frame, FrameId::Number(0));
    // GOTO / -100.0000, 0.0000, 5.0000: spaces, three values, the axis stays.
    assert_eq!(text(&p, &m[1].statement), "GOTO / -100.0000, 0.0000, 5.0000");
    assert_eq!(text(&p, m[1].target_span.as_ref().unwrap()), "-100.0000, 0.0000, 5.0000");
    assert_eq!(m[1].interpolation, Interpolation::Rapid);
    assert_eq!(axis(&m[1]), Vector3::z());
    // FEDRAT/600.0000,MMPM
    assert_eq!(m[2].interpolation, Interpolation::Linear);
    assert!((tcp(&m[2]) - 0.01).abs() < 1e-15);
    assert_eq!(text(&p, m[2].feed_span.as_ref().unwrap()), "600.0000");
    assert_eq!(m[2].statement.line, 18);
    // MOVARC: clockwise about -z, a quarter from (-108, 40) to (-80, 68).
    let Interpolation::Circular { via } = &m[4].interpolation else { panic!("{:?}", m[4].interpolation) };
    let Target::ToolAxis { position: v, .. } = via.as_ref() else { panic!() };
    let h = 28.0 * std::f64::consts::FRAC_1_SQRT_2;
    assert!((v - mm(-80.0 - h, 40.0 + h, -10.0)).norm() < 1e-12, "{v}");
    assert!((tcp(&m[4]) - 0.033).abs() < 1e-15);
    assert_eq!(text(&p, m[4].feed_span.as_ref().unwrap()), "1980.0000");
    // Lower-case movarc with a continuation, GOTO with a $$ comment.
    assert!(matches!(m[8].interpolation, Interpolation::Circular { .. }));
    assert_eq!(text(&p, &m[8].statement), "GOTO/80.0000,-68.0000,-10.0000,0.000000,0.000000,1.000000");
    // MMPR: 0.09 mm/rev at 11000 rpm = 16.5 mm/s; a GOTO continued on the next line.
    assert!((tcp(&m[14]) - 0.0165).abs() < 1e-15);
    assert_eq!(text(&p, &m[14].statement), "GOTO/-90.0000,-30.0000,-8.0000,$\r\n     0.000000,-0.382683,0.923880");
    assert_eq!(text(&p, m[14].feed_span.as_ref().unwrap()), "0.0900");
    let a = Vector3::new(0.0, -0.382683, 0.923880);
    assert!((axis(&m[14]) - a.normalize()).norm() < 1e-15);
    assert!(m.iter().all(|x| (axis(x).norm() - 1.0).abs() < 1e-15));
    assert_eq!(m[76].interpolation, Interpolation::Rapid);
}

#[test]
fn set_feed_keeps_the_sign_that_separates_fedrat_from_its_number() {
    // Minimized from the fuzzer's finding: `FEDRAT+600` has no '/', the '+' separates.
    let src = "FEDRAT+600.0000,MMPM\r\nGOTO/-100.0000,0.0000,1.0000\r\nGOTO/-90.0000,0.0000,1.0000\r\n";
    let p = parse(src);
    assert!((tcp(&p.motions[0]) - 0.01).abs() < 1e-15);
    let (new, q) = rewrite_parse(&p, &edits(vec![(0, FeedEdit::Set(0.02))]));
    assert!(new.starts_with("FEDRAT+1200.0000,MMPM\r\n"), "{new}");
    assert_eq!(q.motions.len(), 2);
    // Only motion 0 changes: the next one gets the original feed back.
    assert!((tcp(&q.motions[0]) - 0.02).abs() < 1e-15 && (tcp(&q.motions[1]) - 0.01).abs() < 1e-15, "{new}");
}

#[test]
fn set_feed_keeps_its_precision_for_tiny_per_revolution_feeds() {
    // From the fuzzer: 0.01 m/s at 110,000,005 rpm is 5.45e-6 mm/rev, which six decimals
    // would round to 0.000005 (8 % off).
    let src = "SPINDL/110000005,RPM\r\nFEDRAT/ 0.000005, MMPR\r\nGOTO/-100.0000,0.0000,1.0000\r\n";
    let p = parse(src);
    let (new, q) = rewrite_parse(&p, &edits(vec![(0, FeedEdit::Set(0.01))]));
    assert!((tcp(&q.motions[0]) - 0.01).abs() < 1e-4 * 0.01, "{new}");
}

#[test]
fn set_feed_inserts_and_restores_fedrat() {
    let p = parse(SAMPLE);
    // Motion 5 (GOTO/80,68 after the first arc) uses FEDRAT/1980 first used by motion 3.
    let (new, q) = rewrite_parse(&p, &edits(vec![(5, FeedEdit::Set(0.02))]));
    assert_eq!(added_lines(SAMPLE, &new, &[]), ["FEDRAT/1200.0000,MMPM\r\n", "FEDRAT/1980.0000,MMPM\r\n"]);
    assert!(new.contains("FEDRAT/1200.0000,MMPM\r\nGOTO/80.0000,68.0000,-10.0000,0.000000,0.000000,1.000000\r\nFEDRAT/1980.0000,MMPM\r\nMOVARC/80.0000,40.0000"));
    for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
        assert_eq!(a.target, b.target);
        if i == 5 {
            assert!((tcp(b) - 0.02).abs() < 1e-15);
        } else {
            assert_eq!(a.feed, b.feed, "{i}");
        }
    }
    // Motion 3 is the first user of its FEDRAT: replaced in place. MMPR stays per revolution.
    let (new, q) = rewrite_parse(&p, &edits(vec![(3, FeedEdit::Set(0.02)), (14, FeedEdit::Set(0.011))]));
    assert_eq!(
        added_lines(SAMPLE, &new, &[20, 40]),
        ["FEDRAT/1200.0000,MMPM\r\n", "FEDRAT/1980.0000,MMPM\r\n", "FEDRAT/ 0.0600, MMPR\r\n", "FEDRAT/ 0.0900, MMPR\r\n"]
    );
    assert!((tcp(&q.motions[3]) - 0.02).abs() < 1e-15);
    assert!((tcp(&q.motions[14]) - 0.011).abs() < 1e-15);
    assert_eq!(q.motions[15].feed, p.motions[15].feed);
    let d = AptCldata.rewrite(&p, &edits(vec![(0, FeedEdit::Set(0.02))]), &NcOptions::default()).unwrap_err();
    assert!(d.0[0].message.contains("rapid"), "{d}");
    assert_eq!(d.0[0].line, 14);
}

#[test]
fn splits_keep_the_path() {
    let p = parse(SAMPLE);
    let seg = vec![FeedSegment { end_fraction: 0.25, feed: 0.02 }, FeedSegment { end_fraction: 1.0, feed: 0.033 }];
    // A straight GOTO and the arc after it.
    let (new, q) = rewrite_parse(&p, &edits(vec![(5, FeedEdit::Split(seg.clone())), (6, FeedEdit::Split(seg.clone()))]));
    assert_eq!(added_lines(SAMPLE, &new, &[]).len(), 7);
    let expect = "FEDRAT/1200.0000,MMPM\r\n\
                  GOTO/-40.0000,68.0000,-10.0000,0.000000,0.000000,1.000000\r\n\
                  FEDRAT/1980.0000,MMPM\r\n\
                  GOTO/80.0000,68.0000,-10.0000,0.000000,0.000000,1.000000\r\n\
                  FEDRAT/1200.0000,MMPM\r\n\
                  MOVARC/80.0000,40.0000,-10.0000,0.000000,0.000000,-1.000000,28.0000\r\n\
                  GOTO/90.7151,65.8686,-10.0000,0.000000,0.000000,1.000000\r\n\
                  FEDRAT/1980.0000,MMPM\r\n\
                  MOVARC/80.0000,40.0000,-10.0000,0.000000,0.000000,-1.000000,28.0000\r\n\
                  GOTO/108.0000,40.0000,";
    assert!(new.contains(expect), "{new}");
    assert_eq!(q.motions.len(), p.motions.len() + 2);
    assert!((pos(&q.motions[5]) - mm(-40.0, 68.0, -10.0)).norm() < 1e-15);
    assert_eq!(q.motions[6].target, p.motions[5].target);
    assert_eq!(q.motions[8].target, p.motions[6].target);
    let piece = pos(&q.motions[7]);
    assert!(((piece - mm(80.0, 40.0, -10.0)).norm() - 0.028).abs() < 1e-7);
    for (m, v) in [(&q.motions[5], 0.02), (&q.motions[6], 0.033), (&q.motions[7], 0.02), (&q.motions[8], 0.033)] {
        assert!((tcp(m) - v).abs() < 1e-12);
    }
    for i in 9..q.motions.len() {
        assert!(same(&p.motions[i - 2], &q.motions[i]));
    }
    // A tilted GOTO continued over two lines (MMPR): position and axis interpolated.
    let half = vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }, FeedSegment { end_fraction: 1.0, feed: 0.0165 }];
    let (new, q) = rewrite_parse(&p, &edits(vec![(20, FeedEdit::Split(half))]));
    assert!(new.contains("FEDRAT/ 0.05455, MMPR\r\nGOTO/-73.5000,-30.0000,-7.7280,0.000000,-0.416747,0.909023\r\nFEDRAT/ 0.0900, MMPR\r\nGOTO/-72.0000"), "{new}");
    let (s, e) = (pos(&p.motions[19]), pos(&p.motions[20]));
    assert!((pos(&q.motions[20]) - (s + e) / 2.0).norm() < 1e-7);
    let mid = slerp_axis(&axis(&p.motions[19]), &axis(&p.motions[20]), 0.5);
    assert!((axis(&q.motions[20]) - mid).norm() < 1e-6);
    assert_eq!(q.motions[21].target, p.motions[20].target);
    // Errors: rapids, zero-length moves.
    let d = AptCldata.rewrite(
        &p,
        &edits(vec![(0, FeedEdit::Split(vec![FeedSegment { end_fraction: 1.0, feed: 0.01 }]))]),
        &NcOptions::default(),
    );
    assert!(d.unwrap_err().to_string().contains("rapid"));
    let d = AptCldata.rewrite(
        &p,
        &edits(vec![(
            75,
            FeedEdit::Split(vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }, FeedSegment { end_fraction: 1.0, feed: 0.01 }]),
        )]),
        &NcOptions::default(),
    );
    assert!(d.unwrap_err().to_string().contains("zero length"));
}

#[test]
fn placement_transforms_the_cutter_locations() {
    let p = parse(SAMPLE);
    let old = Isometry3::translation(1.45, 0.2, 0.7);
    let new = Isometry3::from_parts(Translation3::new(1.5, 0.25, 0.7), UnitQuaternion::from_euler_angles(0.1, 0.0, 0.4));
    let e = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..ProgramEdits::default() };
    let (_, q) = rewrite_parse(&p, &e);
    let t = old.inverse() * new;
    assert_eq!(q.motions.len(), p.motions.len());
    for (a, b) in p.motions.iter().zip(&q.motions) {
        assert!((pos(b) - t.transform_point(&Point3::from(pos(a))).coords).norm() < 1e-7);
        assert!((axis(b) - t.rotation * axis(a)).norm() < 2e-6);
        assert_eq!(a.feed, b.feed);
        assert_eq!(std::mem::discriminant(&a.interpolation), std::mem::discriminant(&b.interpolation));
    }
    // A 3-axis file (no i, j, k) cannot follow a tilt, but follows a turn about Z.
    let flat = "UNITS/MM\nFEDRAT/1000,MMPM\nGOTO/0,0,0\nGOTO/10,0,0\n";
    let fp = parse(flat);
    let d = AptCldata.rewrite(&fp, &e, &NcOptions::default()).unwrap_err();
    assert!(d.0[0].message.contains("tilts the tool axis"), "{d}");
    let turn = Isometry3::from_parts(Translation3::new(1.5, 0.25, 0.7), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5));
    let e = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: turn }), ..ProgramEdits::default() };
    let (new, _) = rewrite_parse(&fp, &e);
    assert_eq!(new, "UNITS/MM\nFEDRAT/1000,MMPM\nGOTO/50,50,0\nGOTO/58.776,54.794,0\n");
}

#[test]
fn no_paging() {
    let p = parse(SAMPLE);
    let e = ProgramEdits { max_lines_per_file: Some(50), ..ProgramEdits::default() };
    let d = AptCldata.rewrite(&p, &e, &NcOptions::default()).unwrap_err();
    assert!(d.to_string().contains("CLDATA files are not paged"), "{d}");
    let e = ProgramEdits { max_lines_per_file: Some(500), ..ProgramEdits::default() };
    assert_eq!(AptCldata.rewrite(&p, &e, &NcOptions::default()).unwrap(), file(SAMPLE));
}

#[test]
fn diagnostics_with_positions() {
    let text = "UNITS/MM\n\
                GOTO/1,2\n\
                FEDRAT/100,XYZ\n\
                GOTO/1,,2,3\n\
                goto/1 2 3\n\
                GOTO/0,0,0\n\
                GOTO/1,2,3,0,0,0\n\
                FEDRAT/0.1,MMPR\n\
                GOTO/5,5,5\n\
                MOVARC/0,0,0,0,0,1,5\n\
                GOTO/1.2.3,0,0\n\
                42,1\n\
                GOFWD/(CIRCLE/0,0,0,5),ON,(LINE/1,1,1,2,2,2)\n\
                FEDRAT/500\n\
                MOVARC/0,0,0,0,0,1,5\n\
                GOTO/7,0,0\n";
    let d = errors(text);
    let got: Vec<(usize, usize)> = d.0.iter().map(|e| (e.line, e.column)).collect();
    assert_eq!(got, [(2, 1), (3, 12), (4, 8), (5, 8), (6, 1), (7, 12), (9, 1), (11, 6), (12, 1), (13, 1), (16, 1)], "{d}");
    let has = |i: usize, s: &str| assert!(d.0[i].message.contains(s), "{}", d.0[i]);
    has(0, "GOTO has 2 values: expected 3 or 6");
    has(1, "unexpected 'XYZ'");
    has(2, "empty parameter");
    has(3, "expected ','");
    has(4, "without a feed rate");
    has(5, "zero length");
    has(6, "no spindle speed");
    has(7, "malformed number '1.2.3'");
    has(8, "expected a major word");
    has(9, "APT source motion statement");
    has(10, "not at the MOVARC radius");
    assert!(d.to_string().contains("bracket-5axis.cl:3:12: error: FEDRAT: unexpected 'XYZ'"));
    let w = AptCldata.parse(file("FEDRAT/100\nGOTO/1,0,0\nFINI\nGOTO/2,0,0\n"), &NcOptions::default()).unwrap();
    assert_eq!(w.motions.len(), 1);
    assert_eq!(w.warnings.len(), 2);
    assert!(w.warnings[0].message.contains("no UNITS"));
    assert!(w.warnings[1].message.contains("after FINI"));
    let inch = NcOptions { default_units_inch: true, ..NcOptions::default() };
    let q = AptCldata.parse(file("FEDRAT/10\nGOTO/1,0,0\n"), &inch).unwrap();
    assert!((pos(&q.motions[0]).x - 0.0254).abs() < 1e-16);
    assert!((tcp(&q.motions[0]) - 10.0 * 0.0254 / 60.0).abs() < 1e-16);
}

#[test]
fn fedrat_between_movarc_and_goto() {
    let text = "UNITS/MM\nFEDRAT/600,MMPM\nGOTO/10,0,0\nMOVARC/0,0,0,0,0,1,10\nFEDRAT/900,MMPM\nGOTO/0,10,0\nGOTO/0,20,0\n";
    let p = parse(text);
    let (new, q) = rewrite_parse(&p, &edits(vec![(1, FeedEdit::Set(0.02))]));
    assert_eq!(
        new,
        "UNITS/MM\nFEDRAT/600,MMPM\nGOTO/10,0,0\nMOVARC/0,0,0,0,0,1,10\nFEDRAT/1200,MMPM\nGOTO/0,10,0\nFEDRAT/900,MMPM\nGOTO/0,20,0\n"
    );
    assert!((tcp(&q.motions[1]) - 0.02).abs() < 1e-15);
    let seg = vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }, FeedSegment { end_fraction: 1.0, feed: 0.02 }];
    let (new, q) = rewrite_parse(&p, &edits(vec![(1, FeedEdit::Split(seg))]));
    assert_eq!(
        new,
        "UNITS/MM\nFEDRAT/600,MMPM\nGOTO/10,0,0\nMOVARC/0,0,0,0,0,1,10\nGOTO/7.071,7.071,0\nMOVARC/0,0,0,0,0,1,10\nFEDRAT/1200,MMPM\nGOTO/0,10,0\nFEDRAT/900,MMPM\nGOTO/0,20,0\n"
    );
    assert_eq!(q.motions.len(), 4);
    assert!((tcp(&q.motions[1]) - 0.01).abs() < 1e-15);
    assert!((tcp(&q.motions[2]) - 0.02).abs() < 1e-15);
    assert!((tcp(&q.motions[3]) - 0.015).abs() < 1e-15);
}

#[test]
fn helical_and_full_circle_movarc() {
    let text = "UNITS/MM\nFEDRAT/600,MMPM\nGOTO/10,0,0\nMOVARC/0,0,0,0,0,1,10\nGOTO/-10,0,-2\nCIRCLE/0,0,0,0,0,1,10,0.01\nGOTO/-10,0,-2\n";
    let p = parse(text);
    let Interpolation::Helical { centre, axis: a, sweep } = &p.motions[1].interpolation else {
        panic!("{:?}", p.motions[1].interpolation)
    };
    assert_eq!((*centre, a.into_inner()), (Vector3::zeros(), Vector3::z()));
    assert!((sweep - std::f64::consts::PI).abs() < 1e-12);
    let Interpolation::Helical { sweep, .. } = &p.motions[2].interpolation else { panic!() };
    assert!((sweep - std::f64::consts::TAU).abs() < 1e-12);
}

/// `cargo test -p robomach-postproc --release -- --ignored apt_throughput --nocapture`
#[test]
#[ignore = "timing, run by hand"]
fn apt_throughput() {
    let mut text = String::from("PARTNO/BIG\r\nUNITS/MM\r\nMULTAX/ON\r\nSPINDL/11000,RPM,CLW\r\nFEDRAT/1980.0000,MMPM\r\n");
    let mut k = 0u64;
    while text.len() < 40_000_000 {
        k += 1;
        let x = (k % 1000) as f64 * 0.137;
        text.push_str(&format!("GOTO/{x:.4},{:.4},-1.2500,0.000000,0.100000,0.994987\r\n", 100.0 - x));
    }
    let files = file(&text);
    let (t, c) = (std::time::Instant::now(), crate::nc::gcode_program::thread_cpu_seconds());
    let p = AptCldata.parse(files, &NcOptions::default()).unwrap();
    let (parsed, parsed_cpu) = (t.elapsed().as_secs_f64(), crate::nc::gcode_program::thread_cpu_seconds() - c);
    let e = edits(vec![(10, FeedEdit::Set(0.01)), (p.motions.len() / 2, FeedEdit::Set(0.02))]);
    let out = AptCldata.rewrite(&p, &e, &NcOptions::default()).unwrap();
    let (dt, cpu) = (t.elapsed().as_secs_f64(), crate::nc::gcode_program::thread_cpu_seconds() - c);
    let mb = text.len() as f64 / 1e6;
    println!(
        "{mb:.1} MB, {} motions: parse {:.0} MB/s ({:.0} MB/s CPU), parse + rewrite {:.0} MB/s ({:.0} MB/s CPU)",
        p.motions.len(),
        mb / parsed,
        mb / parsed_cpu,
        mb / dt,
        mb / cpu
    );
    assert!(out[0].text.len() > text.len());
}

fn feed_motions(p: &NcProgram) -> Vec<usize> {
    p.motions
        .iter()
        .enumerate()
        .filter(|(i, m)| {
            matches!(m.interpolation, Interpolation::Linear | Interpolation::Circular { .. })
                && *i > 0
                && (pos(m) - pos(&p.motions[i - 1])).norm() > 1e-6
        })
        .map(|(i, _)| i)
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        fuzz_parse(&bytes);
    }

    #[test]
    fn mutated_sample_never_panics(changes in proptest::collection::vec((any::<usize>(), proptest::sample::select(b"GOTFEDRA/,$ .-019\nMPVC".to_vec())), 1..8)) {
        let mut bytes = SAMPLE.as_bytes().to_vec();
        for (at, b) in changes {
            let i = at % bytes.len();
            bytes[i] = b;
        }
        fuzz_parse(&bytes);
        let text = String::from_utf8_lossy(&bytes).into_owned();
        if let Ok(p) = AptCldata.parse(file(&text), &NcOptions::default())
            && let Some(&k) = feed_motions(&p).first()
            && let Ok(out) = AptCldata.rewrite(&p, &edits(vec![(k, FeedEdit::Set(0.0123))]), &NcOptions::default())
        {
            let q = parse(&out[0].text);
            prop_assert!((tcp(&q.motions[k]) - 0.0123).abs() < 1e-6);
        }
    }

    #[test]
    fn random_edit_sets_round_trip(picks in proptest::collection::vec((any::<usize>(), any::<bool>(), 0.004..0.05f64, 0.05..0.95f64), 1..6)) {
        let p = parse(SAMPLE);
        let candidates = feed_motions(&p);
        let mut feeds = std::collections::BTreeMap::new();
        for (pick, split, v, f) in picks {
            let k = candidates[pick % candidates.len()];
            let e = if split {
                FeedEdit::Split(vec![FeedSegment { end_fraction: f, feed: v }, FeedSegment { end_fraction: 1.0, feed: v * 0.7 }])
            } else {
                FeedEdit::Set(v)
            };
            feeds.insert(k, e);
        }
        let (_, q) = rewrite_parse(&p, &edits(feeds.clone().into_iter().collect()));
        let mut j = 0;
        for (i, a) in p.motions.iter().enumerate() {
            match feeds.get(&i) {
                None => {
                    prop_assert!(same(a, &q.motions[j]), "motion {}", i);
                    j += 1;
                }
                Some(FeedEdit::Set(v)) => {
                    prop_assert_eq!(&a.target, &q.motions[j].target);
                    prop_assert!((tcp(&q.motions[j]) - v).abs() <= 1e-4 * v);
                    j += 1;
                }
                Some(FeedEdit::Corrected(_)) => unreachable!("the strategy makes no target corrections"),
                Some(FeedEdit::Split(s)) => {
                    let start = pos(&p.motions[i - 1]);
                    if a.interpolation == Interpolation::Linear {
                        let want = start + (pos(a) - start) * s[0].end_fraction;
                        prop_assert!((pos(&q.motions[j]) - want).norm() < 1e-6);
                    }
                    prop_assert!((tcp(&q.motions[j]) - s[0].feed).abs() <= 1e-4 * s[0].feed);
                    prop_assert_eq!(&a.target, &q.motions[j + 1].target);
                    prop_assert!((tcp(&q.motions[j + 1]) - s[1].feed).abs() <= 1e-4 * s[1].feed);
                    j += 2;
                }
            }
        }
        prop_assert_eq!(j, q.motions.len());
    }
}
