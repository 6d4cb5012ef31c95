#![allow(clippy::unwrap_used)]
use super::write::{gap_numbers, n_text, refers_to_block_numbers};
use super::*;
use crate::nc::{Feed, FeedEdit, FeedSegment, FrameId, Interpolation, InverseTimeUnit, Motion, PlacementEdit, SourceSpan};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

const BRACKET: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/gcode/bracket-finish.nc"));
const IMPELLER: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/gcode/impeller-5axis.nc"));
const BLADE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/gcode/blade-g93.nc"));
const POCKET: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/gcode/pocket-main.nc"));
const POCKET_SUB: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/gcode/O4001.nc"));

fn file(name: &str, text: &str) -> SourceFile {
    SourceFile { name: name.into(), path: None, text: text.into() }
}

fn samples() -> Vec<Vec<SourceFile>> {
    vec![
        vec![file("bracket-finish.nc", BRACKET)],
        vec![file("impeller-5axis.nc", IMPELLER)],
        vec![file("blade-g93.nc", BLADE)],
        vec![file("pocket-main.nc", POCKET), file("O4001.nc", POCKET_SUB)],
    ]
}

fn parse_with(files: Vec<SourceFile>, o: &NcOptions) -> NcProgram {
    Gcode.parse(files, o).unwrap_or_else(|e| panic!("unexpected errors:\n{e}"))
}

fn parse(files: Vec<SourceFile>) -> NcProgram {
    parse_with(files, &NcOptions::default())
}

fn parse1(text: &str) -> NcProgram {
    parse(vec![file("t.nc", text)])
}

fn errors(text: &str) -> Diagnostics {
    match Gcode.parse(vec![file("e.nc", text)], &NcOptions::default()) {
        Ok(p) => panic!("expected errors, got {} motions", p.motions.len()),
        Err(d) => d,
    }
}

fn pos(m: &Motion) -> Vector3<f64> {
    match &m.target {
        Target::ToolAxis { position, .. } => *position,
        _ => panic!("not a tool-axis target"),
    }
}

fn axis(m: &Motion) -> Vector3<f64> {
    match &m.target {
        Target::ToolAxis { axis, .. } => axis.into_inner(),
        _ => panic!("not a tool-axis target"),
    }
}

fn tcp(m: &Motion) -> f64 {
    match m.feed {
        Feed::Tcp(v) => v,
        f => panic!("not a TCP feed: {f:?}"),
    }
}

fn text<'a>(p: &'a NcProgram, s: &SourceSpan) -> &'a str {
    &p.files[s.file].text[s.start..s.end]
}

fn mm(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z) * 1e-3
}

fn edit(p: &NcProgram, feeds: Vec<(usize, FeedEdit)>) -> ProgramEdits {
    let _ = p;
    ProgramEdits { feeds: feeds.into_iter().collect(), ..ProgramEdits::default() }
}

/// Same motion apart from where it is written.
fn same(a: &Motion, b: &Motion) -> bool {
    (&a.interpolation, &a.target, &a.feed, &a.frame, &a.tool) == (&b.interpolation, &b.target, &b.feed, &b.frame, &b.tool)
}

fn rewrite_parse(p: &NcProgram, e: &ProgramEdits) -> (Vec<SourceFile>, NcProgram) {
    let out = Gcode.rewrite(p, e, &NcOptions::default()).unwrap_or_else(|d| panic!("rewrite failed:\n{d}"));
    let q = parse(out.clone());
    (out, q)
}

/// The lines of `new` that are not lines of `old` in order (greedy), and whether every line
/// of `old` outside `changed` (0-based) is kept in order.
fn added_lines<'a>(old: &str, new: &'a str, changed: &[usize]) -> Vec<&'a str> {
    let new_lines: Vec<&str> = new.split_inclusive('\n').collect();
    let mut added = Vec::new();
    let mut j = 0;
    for (i, l) in old.split_inclusive('\n').enumerate() {
        if changed.contains(&i) {
            continue;
        }
        while j < new_lines.len() && new_lines[j] != l {
            added.push(new_lines[j]);
            j += 1;
        }
        assert!(j < new_lines.len(), "line {} ({l:?}) of the original is missing in:\n{new}", i + 1);
        j += 1;
    }
    added.extend(&new_lines[j..]);
    added
}

#[test]
fn samples_round_trip_byte_identical() {
    for files in samples() {
        let p = parse(files.clone());
        assert!(!p.motions.is_empty());
        assert_eq!(Gcode.rewrite(&p, &ProgramEdits::default(), &NcOptions::default()).unwrap(), files);
        assert!(text_edits(&p, &ProgramEdits::default(), &NcOptions::default()).unwrap().0.is_empty());
        // A page limit above the length changes nothing either.
        let e = ProgramEdits { max_lines_per_file: Some(100_000), ..ProgramEdits::default() };
        assert_eq!(Gcode.rewrite(&p, &e, &NcOptions::default()).unwrap(), files);
        fuzz_parse(files[0].text.as_bytes());
    }
}

#[test]
fn bracket_values() {
    let p = parse(samples().remove(0));
    assert_eq!(p.motions.len(), 17);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    let m0 = &p.motions[0];
    assert_eq!(m0.interpolation, Interpolation::Rapid);
    assert_eq!(m0.feed, Feed::Maximum);
    assert_eq!((pos(m0) - mm(-100.0, 0.0, 50.0)).norm(), 0.0);
    assert_eq!(m0.frame, FrameId::Number(1));
    assert_eq!(m0.tool, Some(FrameId::Number(1)));
    assert!(m0.feed_span.is_none());
    let m3 = &p.motions[3];
    assert_eq!(text(&p, &m3.statement), "N80 G1 X-108. Y40. F1980.");
    assert_eq!(m3.statement.line, 13);
    assert_eq!(text(&p, m3.feed_span.as_ref().unwrap()), "1980.");
    assert_eq!(text(&p, m3.target_span.as_ref().unwrap()), "X-108. Y40.");
    assert!((pos(m3) - mm(-108.0, 40.0, -10.0)).norm() < 1e-15);
    assert!((tcp(m3) - 0.033).abs() < 1e-15);
    // N90 G2 X-80. Y68. I28. J0.: centre (-80, 40), clockwise from 180 to 90 degrees.
    let m4 = &p.motions[4];
    assert_eq!(text(&p, m4.feed_span.as_ref().unwrap()), "1980.");
    assert_eq!(m4.feed_span.unwrap().line, 13);
    let Interpolation::Circular { via } = &m4.interpolation else { panic!("{:?}", m4.interpolation) };
    let Target::ToolAxis { position: v, .. } = via.as_ref() else { panic!() };
    let h = 28.0 * std::f64::consts::FRAC_1_SQRT_2;
    assert!((v - mm(-80.0 - h, 40.0 + h, -10.0)).norm() < 1e-12, "{v}");
    assert!((tcp(&p.motions[2]) - 0.01).abs() < 1e-15);
    assert!(p.motions.iter().all(|m| (axis(m) - Vector3::z()).norm() == 0.0));
}

#[test]
fn five_axis_tool_vectors_and_helix() {
    let p = parse(samples().remove(1));
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    // N50 G0 G43.5 H3 X-40. Y0. Z60. I0. J0. K1.
    assert_eq!(p.motions[0].statement.line, 10);
    assert_eq!((axis(&p.motions[0]) - Vector3::z()).norm(), 0.0);
    // N80 G3 X-30. Y0. Z-1. I5. J0.: a half helix about (-35, 0), Z from 2 to -1.
    let helix = &p.motions[3];
    let Interpolation::Helical { centre, axis: a, sweep } = &helix.interpolation else { panic!("{:?}", helix.interpolation) };
    assert!((centre - mm(-35.0, 0.0, 2.0)).norm() < 1e-15);
    assert_eq!(a.into_inner(), Vector3::z());
    assert!((sweep - std::f64::consts::PI).abs() < 1e-12);
    assert!((tcp(helix) - 0.015).abs() < 1e-15);
    // Every tool vector is the normalized I J K of its block.
    let mut checked = 0;
    for m in &p.motions {
        let line = text(&p, &m.statement);
        let (mut words, mut issues) = (Vec::new(), Vec::new());
        lex::lex_line(line, &mut words, &mut issues);
        let get = |l: u8| words.iter().find(|w| w.letter == l).map(|w| w.value);
        if let (Some(i), Some(j), Some(k)) = (get(b'I'), get(b'J'), get(b'K'))
            && m.interpolation == Interpolation::Linear
        {
            let v = Vector3::new(i, j, k);
            assert!((axis(m) - v.normalize()).norm() < 1e-14, "{line}");
            assert!((axis(m).norm() - 1.0).abs() < 1e-15);
            checked += 1;
        }
    }
    assert!(checked >= 60, "{checked}");
    // The flank pass starts at F2400 = 0.04 m/s and keeps it.
    let flank = p.motions.iter().find(|m| text(&p, &m.statement).starts_with("N100 ")).unwrap();
    assert!((tcp(flank) - 0.04).abs() < 1e-15);
    // Zigzag links are half circles of 0.75 mm: planar, so Circular with the via on the circle.
    let links: Vec<_> = p.motions.iter().filter(|m| matches!(m.interpolation, Interpolation::Circular { .. })).collect();
    assert_eq!(links.len(), 39);
}

#[test]
fn inverse_time_inch_and_feed_per_revolution() {
    let p = parse(samples().remove(2));
    let inch = 25.4e-3;
    // N10 G10 L2 P2 X12.5 Y-3.25 Z-18. then G55
    assert_eq!(p.frames.len(), 1);
    assert_eq!(p.frames[0].id, FrameId::Number(2));
    assert!((p.frames[0].pose.translation.vector - Vector3::new(12.5, -3.25, -18.0) * inch).norm() < 1e-15);
    assert_eq!(text(&p, &p.frames[0].span), "N10 G10 L2 P2 X12.5 Y-3.25 Z-18.");
    assert!(p.motions.iter().all(|m| m.frame == FrameId::Number(2)));
    // N35 G1 Z.1 F20.: 20 inch/min
    let m1 = &p.motions[1];
    assert!((pos(m1).z - 0.1 * inch).abs() < 1e-16);
    assert!((tcp(m1) - 20.0 * inch / 60.0).abs() < 1e-16);
    // N40 G93 G1 ... F167.1: the block takes 60 / 167.1 s.
    let m2 = &p.motions[2];
    assert_eq!(m2.feed, Feed::InverseTime(167.1 / 60.0));
    assert_eq!(text(&p, m2.feed_span.as_ref().unwrap()), "167.1");
    let per_second = NcOptions { g93: InverseTimeUnit::PerSecond, ..NcOptions::default() };
    assert_eq!(parse_with(samples().remove(2), &per_second).motions[2].feed, Feed::InverseTime(167.1));
    // N105 G95 G1 Z-.15 F.004 with S9500: 0.004 inch/rev * 9500 rpm
    let m = p.motions.iter().find(|m| text(&p, &m.statement).starts_with("N105")).unwrap();
    assert!((tcp(m) - 0.004 * inch * 9500.0 / 60.0).abs() < 1e-15);
    let next = p.motions.iter().find(|m| text(&p, &m.statement).starts_with("N110")).unwrap();
    assert_eq!(next.feed, m.feed);
    // Tool vectors are normalized from 5-decimal I J K.
    assert!(p.motions.iter().all(|m| (axis(m).norm() - 1.0).abs() < 1e-15));
}

#[test]
fn subprogram_calls_are_inlined() {
    let p = parse(samples().remove(3));
    // 2 in the main, 5 per layer twice, 1 after.
    assert_eq!(p.motions.len(), 13);
    let layer = |k: usize| &p.motions[2 + 5 * k..7 + 5 * k];
    for k in 0..2 {
        let z = -((k + 1) as f64);
        let pts: Vec<_> = layer(k).iter().map(pos).collect();
        let expect = [mm(0.0, 0.0, z), mm(20.0, 0.0, z), mm(20.0, 15.0, z), mm(0.0, 15.0, z), mm(0.0, 0.0, z)];
        for (a, b) in pts.iter().zip(expect) {
            assert!((a - b).norm() < 1e-15, "{a} vs {b}");
        }
        assert!(layer(k).iter().all(|m| m.statement.file == 1));
        assert!((tcp(&layer(k)[1]) - 0.02).abs() < 1e-15);
    }
    assert_eq!(p.motions[12].statement.file, 0);
    assert!((pos(&p.motions[12]) - mm(0.0, 0.0, 5.0)).norm() < 1e-15);
    // An edit inside the subprogram called twice is refused.
    let e = edit(&p, vec![(3, FeedEdit::Set(0.01))]);
    let d = Gcode.rewrite(&p, &e, &NcOptions::default()).unwrap_err();
    assert!(d.to_string().contains("O4001.nc is called 2 times"), "{d}");
    // A missing subprogram file is an error at the call.
    let d = Gcode.parse(vec![file("pocket-main.nc", POCKET)], &NcOptions::default()).unwrap_err();
    assert_eq!((d.0[0].line, d.0[0].column), (8, 1));
    assert!(d.0[0].message.contains("O4001 is not among the program's files"));
}

#[test]
fn set_feed_on_a_modal_f_adds_and_restores() {
    let p = parse(samples().remove(0));
    // Motion 5 = N100 G1 X80. uses the F1980. of N80 (first used by motion 3).
    let e = edit(&p, vec![(5, FeedEdit::Set(0.02))]);
    let (out, q) = rewrite_parse(&p, &e);
    let new = &out[0].text;
    assert!(new.contains("N100 G1 X80. F1200.\r\n"), "{new}");
    assert!(new.contains("N110 G2 X108. Y40. I0 J-28. F1980.\r\n"), "{new}");
    let added = added_lines(BRACKET, new, &[14, 15]);
    assert_eq!(added, ["N100 G1 X80. F1200.\r\n", "N110 G2 X108. Y40. I0 J-28. F1980.\r\n"]);
    assert_eq!(q.motions.len(), p.motions.len());
    for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
        assert_eq!(a.target, b.target, "{i}");
        assert_eq!(a.interpolation, b.interpolation, "{i}");
        if i == 5 {
            assert!((tcp(b) - 0.02).abs() < 1e-15);
        } else {
            assert_eq!(a.feed, b.feed, "{i}");
        }
    }
}

#[test]
fn set_feed_replaces_the_f_word_used_first_and_consecutive_edits_share_it() {
    let p = parse(samples().remove(0));
    let e = edit(&p, vec![(3, FeedEdit::Set(0.02)), (4, FeedEdit::Set(0.02))]);
    let (out, q) = rewrite_parse(&p, &e);
    let added = added_lines(BRACKET, &out[0].text, &[12, 14]);
    assert_eq!(added, ["N80 G1 X-108. Y40. F1200.\r\n", "N100 G1 X80. F1980.\r\n"]);
    for (i, (a, b)) in p.motions.iter().zip(&q.motions).enumerate() {
        assert_eq!(a.target, b.target);
        if i == 3 || i == 4 {
            assert!((tcp(b) - 0.02).abs() < 1e-15);
        } else {
            assert_eq!(a.feed, b.feed, "{i}");
        }
    }
    // Rapids cannot take a feed.
    let d = Gcode.rewrite(&p, &edit(&p, vec![(0, FeedEdit::Set(0.02))]), &NcOptions::default()).unwrap_err();
    assert!(d.0[0].message.contains("rapid"), "{d}");
    assert_eq!(d.0[0].line, 9);
    // Out-of-range motion numbers are reported.
    let d = Gcode.rewrite(&p, &edit(&p, vec![(99, FeedEdit::Set(0.02))]), &NcOptions::default()).unwrap_err();
    assert!(d.to_string().contains("motion 99"), "{d}");
}

fn check_split(p: &NcProgram, q: &NcProgram, k: usize, segments: &[FeedSegment]) {
    let extra = segments.len() - 1;
    assert_eq!(q.motions.len(), p.motions.len() + extra);
    for i in 0..p.motions.len() {
        let j = if i < k {
            i
        } else if i == k {
            k + extra
        } else {
            i + extra
        };
        assert_eq!(p.motions[i].target, q.motions[j].target, "motion {i}");
        if i != k {
            assert_eq!(p.motions[i].feed, q.motions[j].feed, "motion {i}");
        }
    }
    for (s, m) in segments.iter().zip(&q.motions[k..=k + extra]) {
        assert!((tcp(m) - s.feed).abs() <= 1e-4 * s.feed, "{:?} vs {}", m.feed, s.feed);
    }
}

#[test]
fn split_a_straight_move_keeps_the_path() {
    let p = parse(samples().remove(0));
    let segments = vec![
        FeedSegment { end_fraction: 0.25, feed: 0.02 },
        FeedSegment { end_fraction: 0.5, feed: 0.025 },
        FeedSegment { end_fraction: 1.0, feed: 0.033 },
    ];
    let (out, q) = rewrite_parse(&p, &edit(&p, vec![(5, FeedEdit::Split(segments.clone()))]));
    let added = added_lines(BRACKET, &out[0].text, &[14]);
    assert_eq!(added, ["N93 G1 X-40. F1200.\r\n", "N96 G1 X0. F1500.\r\n", "N100 G1 X80. F1980.\r\n"]);
    check_split(&p, &q, 5, &segments);
    let (s, e) = (pos(&p.motions[4]), pos(&p.motions[5]));
    for (f, m) in [(0.25, &q.motions[5]), (0.5, &q.motions[6])] {
        assert!((pos(m) - (s + (e - s) * f)).norm() < 1e-12);
    }
}

#[test]
fn split_an_arc_on_its_circle() {
    let p = parse(samples().remove(0));
    let segments = vec![FeedSegment { end_fraction: 0.5, feed: 0.02 }, FeedSegment { end_fraction: 1.0, feed: 0.033 }];
    let (out, q) = rewrite_parse(&p, &edit(&p, vec![(4, FeedEdit::Split(segments.clone()))]));
    let added = added_lines(BRACKET, &out[0].text, &[13]);
    assert_eq!(added, ["N85 G2 X-99.799 Y59.799 I28. J0. F1200.\r\n", "N90 G2 X-80. Y68. I19.799 J-19.799 F1980.\r\n"]);
    check_split(&p, &q, 4, &segments);
    for m in &q.motions[4..6] {
        let Interpolation::Circular { via } = &m.interpolation else { panic!() };
        let Target::ToolAxis { position, .. } = via.as_ref() else { panic!() };
        assert!(((position - mm(-80.0, 40.0, -10.0)).norm() - 0.028).abs() < 1e-6);
    }
    assert!(((pos(&q.motions[4]) - mm(-80.0, 40.0, -10.0)).norm() - 0.028).abs() < 1e-6);
}

#[test]
fn split_incremental_tool_vector_and_inverse_time_moves() {
    // G91 with an R arc longer than a half circle: increments and the R sign follow.
    let src = "N10 G21 G91 G94 G17\nN20 G1 X10. Y0 F600.\nN30 G2 X-10. Y0 R-7.5\nN40 G1 X3.333 F900.\nN50 M30\n";
    let p = parse1(src);
    let seg3 = vec![
        FeedSegment { end_fraction: 1.0 / 3.0, feed: 0.01 },
        FeedSegment { end_fraction: 2.0 / 3.0, feed: 0.012 },
        FeedSegment { end_fraction: 1.0, feed: 0.015 },
    ];
    let seg2 = vec![FeedSegment { end_fraction: 0.6, feed: 0.02 }, FeedSegment { end_fraction: 1.0, feed: 0.01 }];
    let e = edit(&p, vec![(0, FeedEdit::Split(seg3.clone())), (2, FeedEdit::Split(seg2.clone()))]);
    let (out, q) = rewrite_parse(&p, &e);
    let added = added_lines(src, &out[0].text, &[1, 2, 3]);
    assert_eq!(
        added,
        [
            "N13 G1 X3.333 F600.\n",
            "N16 G1 X3.334 F720.\n",
            "N20 G1 X3.333 Y0 F900.\n",
            "N30 G2 X-10. Y0 R-7.5 F600.\n",
            "N35 G1 X2. F1200.\n",
            "N40 G1 X1.333 F600.\n",
        ],
        "{}",
        out[0].text
    );
    assert_eq!(q.motions.len(), 6);
    assert!((pos(&q.motions[2]) - mm(10.0, 0.0, 0.0)).norm() < 1e-15);
    assert!((pos(&q.motions[5]) - pos(&p.motions[2])).norm() < 1e-15);
    assert!((pos(&q.motions[4]) - mm(2.0, 0.0, 0.0)).norm() < 1e-15);
    // The R arc (not split here) ends where it did (incremental sums: to rounding).
    assert!((pos(&q.motions[3]) - pos(&p.motions[1])).norm() < 1e-15);
    let arc = vec![FeedSegment { end_fraction: 0.5, feed: 0.02 }, FeedSegment { end_fraction: 1.0, feed: 0.01 }];
    let (out, q) = rewrite_parse(&p, &edit(&p, vec![(1, FeedEdit::Split(arc.clone()))]));
    // Each half of the long arc (4.82 rad) is shorter than a half circle: R > 0.
    assert!(out[0].text.contains("\nN25 G2 X-5. Y-13.09 R7.5 F1200.\nN30 G2 X-5. Y13.09 R7.5 F600.\n"), "{}", out[0].text);
    check_split(&p, &q, 1, &arc);

    // 5-axis: the tool vector is interpolated by slerp and written with 6 decimals.
    let p = parse(samples().remove(1));
    let k = p.motions.iter().position(|m| text(&p, &m.statement).starts_with("N300 ")).unwrap();
    let half = vec![FeedSegment { end_fraction: 0.5, feed: 0.03 }, FeedSegment { end_fraction: 1.0, feed: 0.04 }];
    let (_, q) = rewrite_parse(&p, &edit(&p, vec![(k, FeedEdit::Split(half.clone()))]));
    check_split(&p, &q, k, &half);
    let (a0, a1) = (axis(&p.motions[k - 1]), axis(&p.motions[k]));
    let mid = slerp_axis(&a0, &a1, 0.5);
    assert!((axis(&q.motions[k]) - mid).norm() < 2e-6);
    assert!((axis(&q.motions[k]).norm() - 1.0).abs() < 1e-15);
    let (s, e) = (pos(&p.motions[k - 1]), pos(&p.motions[k]));
    assert!((pos(&q.motions[k]) - (s + e) / 2.0).norm() < 1e-6);

    // G93: each piece gets its own inverse time.
    let p = parse(samples().remove(2));
    let k = 3;
    let (out, q) = rewrite_parse(&p, &edit(&p, vec![(k, FeedEdit::Split(half.clone()))]));
    assert_eq!(q.motions.len(), p.motions.len() + 1);
    let len = (pos(&p.motions[k]) - pos(&p.motions[k - 1])).norm();
    for (m, v) in q.motions[k..k + 2].iter().zip([0.03, 0.04]) {
        let Feed::InverseTime(f) = m.feed else { panic!("{:?}", m.feed) };
        assert!((f * len / 2.0 - v).abs() < 1e-4 * v, "{f}");
    }
    assert!(out[0].text.contains("N45 X0.3333 Y0.1250 Z0.0667 I0.10453 J0. K0.99452 F"));
    // Set in G93 replaces the block's own F.
    let (_, q) = rewrite_parse(&p, &edit(&p, vec![(k, FeedEdit::Set(0.01))]));
    let Feed::InverseTime(f) = q.motions[k].feed else { panic!() };
    assert!((f * len - 0.01).abs() < 1e-5);
    assert_eq!(q.motions[k + 1].feed, p.motions[k + 1].feed);
}

#[test]
fn split_errors() {
    let p = parse(samples().remove(0));
    let bad = |k: usize, s: Vec<FeedSegment>| {
        Gcode.rewrite(&p, &edit(&p, vec![(k, FeedEdit::Split(s))]), &NcOptions::default()).unwrap_err().to_string()
    };
    assert!(bad(5, vec![FeedSegment { end_fraction: 0.5, feed: 0.01 }]).contains("expected 1"));
    assert!(
        bad(5, vec![FeedSegment { end_fraction: 0.7, feed: 0.01 }, FeedSegment { end_fraction: 0.5, feed: 0.01 }])
            .contains("increase")
    );
    assert!(bad(5, vec![FeedSegment { end_fraction: 1.0, feed: -1.0 }]).contains("positive"));
    assert!(bad(0, vec![FeedSegment { end_fraction: 1.0, feed: 0.01 }]).contains("rapid"));
    let full = parse1("G0 X10\nG2 I-10 F100\n");
    let d = Gcode.rewrite(
        &full,
        &edit(
            &full,
            vec![(
                1,
                FeedEdit::Split(vec![
                    FeedSegment { end_fraction: 0.5, feed: 0.01 },
                    FeedSegment { end_fraction: 1.0, feed: 0.01 },
                ]),
            )],
        ),
        &NcOptions::default(),
    );
    assert!(d.unwrap_err().to_string().contains("full circle"));
    let comp = parse1("G0 X10\nG41 D1 G1 X20 F100\n");
    let d = Gcode.rewrite(
        &comp,
        &edit(
            &comp,
            vec![(
                1,
                FeedEdit::Split(vec![
                    FeedSegment { end_fraction: 0.5, feed: 0.01 },
                    FeedSegment { end_fraction: 1.0, feed: 0.01 },
                ]),
            )],
        ),
        &NcOptions::default(),
    );
    assert!(d.unwrap_err().to_string().contains("compensation"));
}

#[test]
fn placement_by_work_offsets() {
    // No rotation: a G10 L2 block for G54 is added before the first motion.
    let p = parse(samples().remove(0));
    let old = Isometry3::translation(1.45, 0.2, 0.7);
    let new = Isometry3::translation(1.5, 0.2, 0.75);
    let e = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..ProgramEdits::default() };
    let (out, q) = rewrite_parse(&p, &e);
    assert_eq!(added_lines(BRACKET, &out[0].text, &[]), ["N45 G10 L2 P1 X1500. Y200. Z750.\r\n"]);
    assert!(p.motions.iter().zip(&q.motions).all(|(a, b)| same(a, b)));
    assert_eq!(q.frames.len(), 1);
    assert!((q.frames[0].pose.translation.vector - new.translation.vector).norm() < 1e-15);
    // The program's own G10 L2 values move by the same translation.
    let p = parse(samples().remove(2));
    let (out, q) = rewrite_parse(&p, &e);
    let added = added_lines(BLADE, &out[0].text, &[4]);
    assert_eq!(added, ["N10 G10 L2 P2 X14.4685 Y-3.25 Z-16.0315\n"]);
    assert_eq!(p.motions.len(), q.motions.len());
    assert!(p.motions.iter().zip(&q.motions).all(|(a, b)| same(a, b)));
    let moved = p.frames[0].pose.translation.vector + Vector3::new(0.05, 0.0, 0.05);
    assert!((q.frames[0].pose.translation.vector - moved).norm() < 1e-6);
}

#[test]
fn placement_with_rotation_transforms_the_targets() {
    let p = parse(samples().remove(0));
    let old = Isometry3::translation(1.45, 0.2, 0.7);
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3);
    let new = Isometry3::from_parts(Translation3::new(1.5, 0.25, 0.7), rot);
    let e = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..ProgramEdits::default() };
    let (_, q) = rewrite_parse(&p, &e);
    let t = old.inverse() * new;
    assert_eq!(q.motions.len(), p.motions.len());
    for (a, b) in p.motions.iter().zip(&q.motions) {
        let want = t.transform_point(&Point3::from(pos(a))).coords;
        assert!((pos(b) - want).norm() < 1e-6, "{} vs {want}", pos(b));
        assert_eq!(std::mem::discriminant(&a.interpolation), std::mem::discriminant(&b.interpolation));
        assert_eq!(a.feed, b.feed);
        if let (Interpolation::Circular { via: va }, Interpolation::Circular { via: vb }) = (&a.interpolation, &b.interpolation) {
            let (Target::ToolAxis { position: pa, .. }, Target::ToolAxis { position: pb, .. }) = (va.as_ref(), vb.as_ref())
            else {
                panic!()
            };
            assert!((pb - t.transform_point(&Point3::from(*pa)).coords).norm() < 2e-6);
        }
    }
    // A tilt cannot be followed by a 3-axis program, nor by a G17 arc.
    let tilt = Isometry3::from_parts(Translation3::new(1.5, 0.25, 0.7), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2));
    let e = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: tilt }), ..ProgramEdits::default() };
    let d = Gcode.rewrite(&p, &e, &NcOptions::default()).unwrap_err();
    assert!(d.0[0].message.contains("tilts the tool axis"), "{d}");
    let five = parse(samples().remove(1));
    let d = Gcode.rewrite(&five, &e, &NcOptions::default()).unwrap_err();
    assert!(d.0.iter().all(|x| x.message.contains("tilts the plane")), "{d}");
    // The 5-axis program follows a rotation about Z, tool vectors included.
    let e = ProgramEdits { placement: Some(PlacementEdit { old_frame: old, new_frame: new }), ..ProgramEdits::default() };
    let (_, q) = rewrite_parse(&five, &e);
    for (a, b) in five.motions.iter().zip(&q.motions) {
        assert!((pos(b) - t.transform_point(&Point3::from(pos(a))).coords).norm() < 1e-6);
        assert!((axis(b) - rot * axis(a)).norm() < 2e-6, "{} vs {}", axis(b), rot * axis(a));
    }
}

#[test]
fn paging_into_subprograms() {
    let p = parse(samples().remove(1));
    let e = ProgramEdits { max_lines_per_file: Some(60), ..ProgramEdits::default() };
    let out = Gcode.rewrite(&p, &e, &NcOptions::default()).unwrap();
    assert_eq!(out.len(), 5);
    assert!(out.iter().all(|f| f.text.split_inclusive('\n').count() <= 60));
    assert_eq!(
        out.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
        ["impeller-5axis.nc", "O2002.nc", "O2003.nc", "O2004.nc", "O2005.nc"]
    );
    assert!(out[0].text.contains("N40 S14000 M3\r\nM98 P2002\r\nM98 P2003\r\nM98 P2004\r\nM98 P2005\r\nN"));
    for f in &out[1..] {
        assert!(f.text.starts_with("%\r\nO20"), "{}", f.text);
        assert!(f.text.ends_with("M99\r\n%\r\n"));
    }
    let q = parse(out.clone());
    assert_eq!(q.motions.len(), p.motions.len());
    for (a, b) in p.motions.iter().zip(&q.motions) {
        assert_eq!((&a.target, &a.feed, &a.interpolation), (&b.target, &b.feed, &b.interpolation));
    }
    // Paging combines with feed edits, and a paged program is not paged again.
    let e2 = ProgramEdits {
        max_lines_per_file: Some(60),
        feeds: [(10, FeedEdit::Set(0.03))].into_iter().collect(),
        ..ProgramEdits::default()
    };
    let q2 = parse(Gcode.rewrite(&p, &e2, &NcOptions::default()).unwrap());
    assert!((tcp(&q2.motions[10]) - 0.03).abs() < 1e-15);
    assert_eq!(Gcode.rewrite(&q, &e, &NcOptions::default()).unwrap(), out);
    let smaller = ProgramEdits { max_lines_per_file: Some(30), ..ProgramEdits::default() };
    let d = Gcode.rewrite(&q, &smaller, &NcOptions::default()).unwrap_err();
    assert!(d.to_string().contains("already"), "{d}");
    let d = Gcode.rewrite(&p, &ProgramEdits { max_lines_per_file: Some(4), ..ProgramEdits::default() }, &NcOptions::default());
    assert!(d.unwrap_err().to_string().contains("leaves no room"));
    let d = Gcode.rewrite(&p, &ProgramEdits { max_lines_per_file: Some(12), ..ProgramEdits::default() }, &NcOptions::default());
    assert!(d.unwrap_err().to_string().contains("main program would have"));
}

#[test]
fn nc_mode_diagnostics_with_positions() {
    let text = "G21 G90 G94\n\
                G1 X10 F100\n\
                G95 G1 X20\n\
                G95 G1 X30 F0.1\n\
                G93 G1 X40\n\
                G94 G1 A10 F100\n\
                G1 X1 I0 J0 K1\n\
                G10 L2 P9 X0 Y0 Z0\n\
                G68 X0 Y0 R30\n\
                M98 P1234\n\
                G54.1 P1\n\
                G43.5 H1 G1 X1 I0 J0 K0\n";
    let d = errors(text);
    let got: Vec<(usize, usize)> = d.0.iter().map(|e| (e.line, e.column)).collect();
    assert_eq!(got, [(3, 5), (4, 5), (5, 5), (6, 8), (7, 7), (8, 8), (9, 1), (10, 1), (11, 1), (12, 16)], "{d}");
    let has = |i: usize, s: &str| assert!(d.0[i].message.contains(s), "{}", d.0[i]);
    has(0, "given in G94 mode");
    has(1, "needs the spindle speed");
    has(2, "G93 inverse-time move without F");
    has(3, "machine's kinematics");
    has(4, "outside tool centre point control");
    has(5, "P1..P6");
    has(6, "coordinate system rotation");
    has(7, "O1234 is not among");
    has(8, "extended work offset");
    has(9, "zero length");
    let siemens = errors("G1 X1 A3=0.5 B3 = 0 C3=1 F100\n");
    assert_eq!(siemens.0.len(), 3, "{siemens}");
    assert_eq!((siemens.0[0].column, siemens.0[1].column, siemens.0[2].column), (7, 14, 21));
    assert!(siemens.0[0].message.contains("extended address 'A3='"), "{siemens}");
    assert!(d.to_string().contains("e.nc:6:8: error: rotary axis word 'A'"));
    // G96 with G95 and a recursive call.
    let d = errors("G96 S200 G95 G1 X1 F.1\n");
    assert!(d.0[0].message.contains("G96"));
    let rec = Gcode.parse(vec![file("m.nc", "M98 P5\n"), file("s.nc", "O5\nM98 P5\nM99\n")], &NcOptions::default());
    assert!(rec.unwrap_err().to_string().contains("nested deeper"));
}

/// CPU time of the calling thread [s] (Linux `/proc/thread-self/stat`; 0 elsewhere), for the
/// throughput tests on shared machines where wall time says little.
pub(crate) fn thread_cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/thread-self/stat") else { return 0.0 };
    // Fields after the command name in parentheses: state is field 3, utime 14, stime 15.
    let Some(rest) = stat.rsplit(')').next() else { return 0.0 };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// `cargo test -p robomach-postproc --release -- --ignored gcode_program_throughput --nocapture`
#[test]
#[ignore = "timing, run by hand"]
fn gcode_program_throughput() {
    let mut text = String::from("%\nO1000 (TEST)\nN1 G21 G90 G17 G94\nN2 G0 G43.5 H1 X0 Y0 Z5 I0 J0 K1\n");
    let mut k = 2u64;
    while text.len() < 40_000_000 {
        k += 1;
        let x = (k % 1000) as f64 * 0.137;
        text.push_str(&format!("N{k} G1 X{x:.3} Y{:.3} Z-1.250 I0.1 J0.0 K0.995 F1200.\n", 100.0 - x));
        if k % 10 == 0 {
            text.push_str(&format!("N{} G3 X{:.3} Y{:.3} I1. J0. (arc)\n", k + 1, x + 2.0, 100.0 - x));
            k += 1;
        }
    }
    let files = vec![file("big.nc", &text)];
    let (t, c) = (std::time::Instant::now(), thread_cpu_seconds());
    let p = Gcode.parse(files, &NcOptions::default()).unwrap();
    let (parsed, parsed_cpu) = (t.elapsed().as_secs_f64(), thread_cpu_seconds() - c);
    let e = edit(&p, vec![(10, FeedEdit::Set(0.01)), (p.motions.len() / 2, FeedEdit::Set(0.02))]);
    let out = Gcode.rewrite(&p, &e, &NcOptions::default()).unwrap();
    let (dt, cpu) = (t.elapsed().as_secs_f64(), thread_cpu_seconds() - c);
    let mb = text.len() as f64 / 1e6;
    println!(
        "{mb:.1} MB, {} motions: parse {:.0} MB/s ({:.0} MB/s CPU), parse + rewrite {:.0} MB/s ({:.0} MB/s CPU)",
        p.motions.len(),
        mb / parsed,
        mb / parsed_cpu,
        mb / dt,
        mb / cpu
    );
    assert_eq!(out.len(), 1);
}

fn feed_motions(p: &NcProgram) -> Vec<usize> {
    p.motions
        .iter()
        .enumerate()
        .filter(|(i, m)| {
            !matches!(m.interpolation, Interpolation::Rapid | Interpolation::Helical { .. })
                && matches!(m.feed, Feed::Tcp(_))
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
    fn mutated_samples_never_panic(which in 0usize..3, edits in proptest::collection::vec((any::<usize>(), proptest::sample::select(b"GXYZIJKF0123456789.- \n()%;/MNSPL".to_vec())), 1..8)) {
        let mut bytes = samples()[which][0].text.clone().into_bytes();
        for (at, b) in edits {
            let i = at % bytes.len();
            bytes[i] = b;
        }
        fuzz_parse(&bytes);
        let text = String::from_utf8_lossy(&bytes).into_owned();
        if let Ok(p) = Gcode.parse(vec![file("m.nc", &text)], &NcOptions::default())
            && let Some(&k) = feed_motions(&p).first()
            && let Ok(out) = Gcode.rewrite(&p, &edit(&p, vec![(k, FeedEdit::Set(0.0123))]), &NcOptions::default())
        {
            let q = parse(out);
            prop_assert!((tcp(&q.motions[k]) - 0.0123).abs() < 1e-6);
        }
    }

    #[test]
    fn random_edit_sets_round_trip(which in 0usize..2, picks in proptest::collection::vec((any::<usize>(), any::<bool>(), 0.004..0.05f64, 0.05..0.95f64), 1..6)) {
        let p = parse(samples()[which].clone());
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
        let e = ProgramEdits { feeds: feeds.clone(), ..ProgramEdits::default() };
        let (_, q) = rewrite_parse(&p, &e);
        let mut j = 0;
        for (i, a) in p.motions.iter().enumerate() {
            match feeds.get(&i) {
                None => {
                    prop_assert_eq!(&a.target, &q.motions[j].target);
                    prop_assert_eq!(a.feed, q.motions[j].feed, "motion {}", i);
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
                    let piece = &q.motions[j];
                    if a.interpolation == Interpolation::Linear {
                        let want = start + (pos(a) - start) * s[0].end_fraction;
                        prop_assert!((pos(piece) - want).norm() < 1e-6);
                    }
                    prop_assert!((tcp(piece) - s[0].feed).abs() <= 1e-4 * s[0].feed);
                    prop_assert_eq!(&a.target, &q.motions[j + 1].target);
                    prop_assert!((tcp(&q.motions[j + 1]) - s[1].feed).abs() <= 1e-4 * s[1].feed);
                    j += 2;
                }
            }
        }
        prop_assert_eq!(j, q.motions.len());
    }
}

#[test]
fn number_styles() {
    let s = NumberStyle::detect(["-108.", "40.", "0", "28."]).unwrap();
    assert_eq!((s.decimals, s.trim, s.dot), (0, true, true));
    assert_eq!(s.format(-40.0, 3), "-40.");
    assert_eq!(s.format(12.3456, 3), "12.346");
    assert_eq!(s.format(-0.0001, 3), "0.");
    let s = NumberStyle::detect(["10.000", "-5.500"]).unwrap();
    assert_eq!(s.format(1.25, 3), "1.250");
    assert_eq!(s.format_feed(1234.56789), "1234.568");
    let s = NumberStyle::detect([".004", "20.", "-.15"]).unwrap();
    assert_eq!(s.format(0.25, 0), ".25");
    assert_eq!(s.format(-0.5, 0), "-.5");
    let s = NumberStyle::detect(["600", "1500"]).unwrap();
    assert_eq!(s.format_feed(1234.5678), "1234.6");
    assert_eq!(s.format_feed(1200.0), "1200");
    assert!(NumberStyle::detect([]).is_none());
    assert_eq!(gap_numbers(Some(90.0), Some(100.0), 2), Some(vec![93, 96]));
    assert_eq!(gap_numbers(Some(99.0), Some(100.0), 1), None);
    assert_eq!(gap_numbers(None, Some(10.0), 1), Some(vec![5]));
    assert_eq!(n_text(7, Some("0010")), "N0007");
    let _ = Rotation3::<f64>::identity();
}

/// Blocks numbered N1, N2, ...: a split finds no free number before its block, so the file is
/// renumbered in its own step (the most frequent, the larger on a tie) and every block keeps a
/// number, in order; a program that jumps to block numbers keeps its numbers.
#[test]
fn a_split_without_room_between_block_numbers_renumbers_the_blocks() {
    let text = "%\nO7\nN1 G21 G90 G94\nN2 G0 X0 Y0 Z5.\nN3 G1 Z-1. F600.\nN4 G1 X40.\nN5 G1 Y20.\nN6 M30\n%\n";
    let p = parse1(text);
    let k = p.motions.iter().position(|m| pos(m).x > 0.039).unwrap();
    let segments = vec![FeedSegment { end_fraction: 0.5, feed: 0.008 }, FeedSegment { end_fraction: 1.0, feed: 0.012 }];
    let (out, q) = rewrite_parse(&p, &edit(&p, vec![(k, FeedEdit::Split(segments.clone()))]));
    let t = &out[0].text;
    let numbered: Vec<&str> = t.lines().filter(|l| l.starts_with('N')).collect();
    let numbers: Vec<u64> = numbered.iter().map(|l| l[1..].split(' ').next().unwrap().parse().unwrap()).collect();
    assert_eq!(numbers, (1..=7).collect::<Vec<u64>>(), "{t}");
    assert!(t.lines().filter(|l| !l.starts_with(['%', 'O'])).all(|l| l.starts_with('N')), "every block numbered: {t}");
    check_split(&p, &q, k, &segments);
    // step 10 kept
    let ten = "N10 G0 X0 Y0 Z5.\nN20 G1 Z-1. F600.\nN21 G1 X40.\nN30 M30\n";
    let p = parse1(ten);
    let k = p.motions.iter().position(|m| pos(m).x > 0.039).unwrap();
    let three = vec![
        FeedSegment { end_fraction: 0.3, feed: 0.008 },
        FeedSegment { end_fraction: 0.6, feed: 0.009 },
        FeedSegment { end_fraction: 1.0, feed: 0.012 },
    ];
    let (out, _) = rewrite_parse(&p, &edit(&p, vec![(k, FeedEdit::Split(three))]));
    let numbers: Vec<&str> = out[0].text.lines().map(|l| l.split(' ').next().unwrap()).collect();
    assert_eq!(numbers, ["N10", "N20", "N30", "N40", "N50", "N60"], "{}", out[0].text);
    // a program that jumps to block numbers keeps them (the new blocks go unnumbered)
    assert!(refers_to_block_numbers("N1 G1 X1 F100\nN2 IF [#1 GT 0] GOTO 1\n"));
    assert!(refers_to_block_numbers("N1 G1 X1 F100\nN2 m99 p1\n"));
    assert!(!refers_to_block_numbers("N1 G1 X1 F100\nN2 M99\nN3 M30\n"));
}
