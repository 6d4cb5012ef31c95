#![allow(clippy::unwrap_used)]
use super::*;
use proptest::prelude::*;
use std::f64::consts::PI;

const TOL: f64 = 0.01e-3;

fn parse_with(text: &str, opts: &GcodeOptions) -> GcodeProgram {
    parse_gcode(text, "t.nc", opts).unwrap_or_else(|e| panic!("unexpected errors:\n{e}"))
}

fn parse(text: &str) -> GcodeProgram {
    parse_with(text, &GcodeOptions::default())
}

fn errors(text: &str) -> Diagnostics {
    match parse_gcode(text, "file.nc", &GcodeOptions::default()) {
        Ok(p) => panic!("expected errors, got {} vertices", p.vertices.len()),
        Err(d) => d,
    }
}

fn close(a: Vector3<f64>, b: [f64; 3], eps: f64) -> bool {
    (a - Vector3::from(b)).norm() <= eps
}

/// Vertices of motion `m`.
fn motion(p: &GcodeProgram, m: usize) -> Vec<PathVertex> {
    p.vertices.iter().filter(|v| v.motion == m).copied().collect()
}

#[test]
fn straight_lines_absolute_and_incremental() {
    let p = parse("G21 G90 G0 X10 Y5\nG1 Z-2 F600\nG91 G1 X5 Y-5\nX1\nG90 X0");
    let expect = [
        ([0.0, 0.0, 0.0], 0, 1, MotionKind::Rapid),
        ([0.010, 0.005, 0.0], 1, 1, MotionKind::Rapid),
        ([0.010, 0.005, -0.002], 2, 2, MotionKind::Feed),
        ([0.015, 0.0, -0.002], 3, 3, MotionKind::Feed),
        ([0.016, 0.0, -0.002], 4, 4, MotionKind::Feed),
        ([0.0, 0.0, -0.002], 5, 5, MotionKind::Feed),
    ];
    assert_eq!(p.vertices.len(), expect.len());
    assert_eq!(p.motions, 5);
    for (v, (pos, m, line, kind)) in p.vertices.iter().zip(expect) {
        assert!(close(v.position, pos, 1e-15), "{:?} vs {pos:?}", v.position);
        assert_eq!((v.motion, v.line, v.kind), (m, line, kind));
        assert_eq!(v.tool_axis.into_inner(), Vector3::new(0.0, 0.0, 1.0));
        assert_eq!(v.feed, if kind == MotionKind::Rapid { 0.0 } else { 0.01 });
    }
    assert!(p.warnings.is_empty());
}

#[test]
fn inch_and_mm_units() {
    let p = parse("G20 G1 X1 Y-2 F10\nG21 X25.4\nG70 Y1\nG71 G91 Z1");
    assert!(close(p.vertices[1].position, [0.0254, -0.0508, 0.0], 1e-16));
    assert!(close(p.vertices[2].position, [0.0254, -0.0508, 0.0], 1e-16));
    assert!(close(p.vertices[3].position, [0.0254, 0.0254, 0.0], 1e-16));
    assert!(close(p.vertices[4].position, [0.0254, 0.0254, 0.001], 1e-16));
    // F keeps its physical value when the units change: 10 inch/min.
    let f = 10.0 * 0.0254 / 60.0;
    assert!(p.vertices[1..].iter().all(|v| (v.feed - f).abs() <= 1e-18));
    let inch = GcodeOptions { default_units_inch: true, ..GcodeOptions::default() };
    let q = parse_with("G1 X2 F1", &inch);
    assert!(close(q.vertices[1].position, [0.0508, 0.0, 0.0], 1e-16));
}

#[test]
fn feeds_in_metres_per_second() {
    let p = parse("G1 X1 F600\nX2 F1500\nG0 X3\nG1 X4\nG20 X1 F60");
    let feeds: Vec<f64> = p.vertices.iter().map(|v| v.feed).collect();
    let expect = [0.0, 0.01, 0.025, 0.0, 0.025, 0.0254];
    for (f, e) in feeds.iter().zip(expect) {
        assert!((f - e).abs() <= 1e-15 * e, "{f} vs {e}");
    }
}

#[test]
fn start_position_and_first_line() {
    let opts = GcodeOptions { start_position: Vector3::new(0.1, 0.2, 0.3), ..GcodeOptions::default() };
    let p = parse_with("(header)\n\nG0 X0", &opts);
    assert_eq!(p.vertices[0].position, Vector3::new(0.1, 0.2, 0.3));
    assert_eq!((p.vertices[0].motion, p.vertices[0].line), (0, 3));
    assert!(close(p.vertices[1].position, [0.0, 0.2, 0.3], 0.0));
    let empty = parse("%\n(nothing)\n%\n");
    assert_eq!(empty.vertices.len(), 1);
    assert_eq!((empty.motions, empty.vertices[0].line), (0, 0));
}

/// Largest chord angle for a sagitta of `tol` (the textbook form).
fn chords_for(sweep: f64, r: f64, tol: f64) -> usize {
    (sweep.abs() / (2.0 * (1.0 - tol / r).acos())).ceil() as usize
}

/// Max sagitta of the chords between consecutive points about `c` with radius `r` (XY).
fn max_sagitta(points: &[Vector3<f64>], c: (f64, f64), r: f64) -> f64 {
    points
        .windows(2)
        .map(|w| {
            let m = (w[0] + w[1]) / 2.0;
            r - (m.x - c.0).hypot(m.y - c.1)
        })
        .fold(0.0, f64::max)
}

#[test]
fn quarter_arc_g2() {
    let p = parse("G0 X10 Y0\nG2 X0 Y-10 I-10 J0 F100");
    let arc = motion(&p, 2);
    let r = 0.01;
    assert_eq!(arc.len(), chords_for(PI / 2.0, r, TOL));
    assert_eq!(arc.len(), 18);
    assert_eq!(arc.last().unwrap().position, Vector3::new(0.0, -0.01, 0.0));
    let mut pts = vec![p.vertices[1].position];
    pts.extend(arc.iter().map(|v| v.position));
    let mut last_angle = 0.0;
    for q in &pts {
        assert!((q.xy().norm() - r).abs() <= 1e-12);
        assert_eq!(q.z, 0.0);
        let angle = q.y.atan2(q.x);
        assert!(angle <= last_angle + 1e-15 && angle >= -PI / 2.0 - 1e-12);
        last_angle = angle;
    }
    let s = max_sagitta(&pts, (0.0, 0.0), r);
    assert!(s <= TOL && s > 0.8 * TOL, "sagitta {s}");
    for v in &arc {
        assert_eq!((v.motion, v.line, v.kind), (2, 2, MotionKind::Feed));
        assert!((v.feed - 100e-3 / 60.0).abs() < 1e-18);
    }
}

fn arc_points(text: &str) -> Vec<Vector3<f64>> {
    parse(text).vertices.iter().map(|v| v.position).collect()
}

#[test]
fn r_form_equals_ijk() {
    let pairs = [
        ("G0 X10\nG2 X0 Y-10 R10 F100", "G0 X10\nG2 X0 Y-10 I-10 J0 F100"),
        // R < 0: the 270 deg arc, centre (10, -10).
        ("G0 X10\nG2 X0 Y-10 R-10 F100", "G0 X10\nG2 X0 Y-10 I0 J-10 F100"),
        ("G0 X10\nG3 X0 Y10 R10 F100", "G0 X10\nG3 X0 Y10 I-10 F100"),
        ("G0 X10\nG3 X0 Y10 R-10 F100", "G0 X10\nG3 X0 Y10 J10 F100"),
        ("G0 X10\nG3 X-10 R10 F100", "G0 X10\nG3 X-10 I-10 F100"),
    ];
    for (r_form, ijk) in pairs {
        let (a, b) = (arc_points(r_form), arc_points(ijk));
        assert_eq!(a.len(), b.len(), "{r_form}");
        for (p, q) in a.iter().zip(&b) {
            assert!((p - q).norm() <= 1e-12, "{r_form}: {p} vs {q}");
        }
    }
    assert_eq!(arc_points("G0 X10\nG2 X0 Y-10 R-10 F100").len() - 2, chords_for(1.5 * PI, 0.01, TOL));
}

/// Signed shoelace area of a closed XY polygon.
fn area(points: &[Vector3<f64>]) -> f64 {
    points.windows(2).map(|w| w[0].x * w[1].y - w[1].x * w[0].y).sum::<f64>() / 2.0
}

#[test]
fn full_circles() {
    let r = 0.01;
    let n = chords_for(2.0 * PI, r, TOL);
    let inscribed = 0.5 * n as f64 * r * r * (2.0 * PI / n as f64).sin();
    for (text, sign) in [("G0 X10\nG3 X10 Y0 I-10 F100", 1.0), ("G0 X10\nG2 I-10 F100", -1.0)] {
        let p = parse(text);
        let pts: Vec<_> = p.vertices[1..].iter().map(|v| v.position).collect();
        assert_eq!(pts.len(), n + 1, "{text}");
        assert_eq!(*pts.last().unwrap(), Vector3::new(0.01, 0.0, 0.0));
        assert!(pts.iter().all(|q| (q.xy().norm() - r).abs() <= 1e-12));
        assert!((area(&pts) - sign * inscribed).abs() <= 1e-15, "{text}");
    }
}

#[test]
fn helical_arc_is_linear_in_angle() {
    let p = parse("G0 X10\nG17 G3 X-10 Y0 Z-5 I-10 J0 F100");
    let arc = motion(&p, 2);
    assert_eq!(arc.len(), chords_for(PI, 0.01, TOL));
    for v in &arc {
        let q = v.position;
        let angle = q.y.atan2(q.x).rem_euclid(2.0 * PI);
        let angle = if angle < 1e-9 { PI } else { angle }; // the end point at 180 deg
        assert!((q.z - (-0.005 * angle / PI)).abs() <= 1e-12, "{q}");
        assert!((q.xy().norm() - 0.01).abs() <= 1e-12);
    }
    assert_eq!(arc.last().unwrap().position, Vector3::new(-0.01, 0.0, -0.005));
}

#[test]
fn zx_and_yz_planes() {
    // G18, seen from +Y: Z to the right, X up; G2 from X to Z is the short quarter.
    let p = parse("G0 X10 Z0\nG18 G2 X0 Z10 I-10 K0 F100");
    let arc = motion(&p, 2);
    assert_eq!(arc.len(), chords_for(PI / 2.0, 0.01, TOL));
    for v in &arc[..arc.len() - 1] {
        let q = v.position;
        assert!(q.x > 0.0 && q.z > 0.0 && q.y == 0.0, "{q}");
        assert!((q.x.hypot(q.z) - 0.01).abs() <= 1e-12);
    }
    // G19, seen from +X: Y to the right, Z up; G3 from Y to Z is the short quarter, G2 the long.
    let short = motion(&parse("G0 Y10 Z0\nG19 G3 Y0 Z10 J-10 K0 F100"), 2);
    assert_eq!(short.len(), chords_for(PI / 2.0, 0.01, TOL));
    assert!(short.iter().all(|v| v.position.y >= 0.0 && v.position.z > 0.0 && v.position.x == 0.0));
    let long = motion(&parse("G0 Y10 Z0\nG19 G2 Y0 Z10 K0 J-10 F100"), 2);
    assert_eq!(long.len(), chords_for(1.5 * PI, 0.01, TOL));
    assert!(long.iter().any(|v| v.position.y < -0.009) && long.iter().any(|v| v.position.z < -0.009));
    // G18 helix: Y moves along the normal.
    // G18 full helical turn, Y along the normal: seen from +Y, G3 goes from X (up) to -Z (left).
    let h = motion(&parse("G0 X10\nG18 G3 X10 Y4 K0 I-10 F100"), 2);
    assert_eq!(h.len(), chords_for(2.0 * PI, 0.01, TOL));
    assert!(h[0].position.z < 0.0 && h[0].position.x > 0.0);
    for v in &h[..h.len() - 1] {
        let q = v.position;
        let swept = (q.x.atan2(q.z) - PI / 2.0).rem_euclid(2.0 * PI);
        assert!((q.y - 0.004 * swept / (2.0 * PI)).abs() <= 1e-12, "{q}");
        assert!((q.x.hypot(q.z) - 0.01).abs() <= 1e-12);
    }
    assert_eq!(h.last().unwrap().position, Vector3::new(0.01, 0.004, 0.0));
}

#[test]
fn absolute_arc_centre() {
    let ijk = arc_points("G0 X20 Y10\nG2 X10 Y0 I-10 J0 F100");
    let opts = GcodeOptions { arc_centre_absolute: true, ..GcodeOptions::default() };
    let abs: Vec<_> = parse_with("G0 X20 Y10\nG2 X10 Y0 I10 J10 F100", &opts).vertices.iter().map(|v| v.position).collect();
    let g901 = arc_points("G90.1\nG0 X20 Y10\nG2 X10 Y0 I10 J10 F100");
    assert_eq!(ijk, abs);
    assert_eq!(ijk, g901);
    // G91.1 switches back.
    assert_eq!(
        ijk,
        parse_with("G91.1 G0 X20 Y10\nG2 X10 Y0 I-10 J0 F100", &opts).vertices.iter().map(|v| v.position).collect::<Vec<_>>()
    );
}

#[test]
fn accepted_syntax() {
    let text = "%\nO1000 (PROGRAM)\nN10 g 01 x 10.5 y-.5 F 600 ; comment\n/N20 G00X+3Z5.\n/2 G0 Y 0.\nM3 S1000 T1\n(only comment)\nG64 G40 G49 G80 G17 G94 G97\nG4 P1.5\nG4 X2\ng1 X .5 (mid) Y - 2\nM5 M30\n%\n";
    let p = parse(text);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    let pts: Vec<_> = p.vertices.iter().map(|v| v.position).collect();
    assert_eq!(pts.len(), 5);
    assert!(close(pts[1], [0.0105, -0.0005, 0.0], 1e-16));
    assert!(close(pts[2], [0.003, -0.0005, 0.005], 1e-16));
    assert!(close(pts[3], [0.003, 0.0, 0.005], 1e-16));
    assert!(close(pts[4], [0.0005, -0.002, 0.005], 1e-16));
    assert_eq!(p.vertices.iter().map(|v| v.line).collect::<Vec<_>>(), [3, 3, 4, 5, 11]);
    let crlf = parse(&text.replace('\n', "\r\n"));
    assert_eq!(crlf, p);
}

#[test]
fn warnings_for_ignored_codes() {
    let p = parse("G54 G1 X1 F100\nG41 D1 X2\nG61.2 X3\nG61.2 X4\nG123 X5\nM30\nG1 X6\n");
    let msgs: Vec<_> = p.warnings.iter().map(|w| (w.line, w.column, w.message.as_str())).collect();
    assert_eq!(msgs.len(), 5, "{msgs:?}");
    assert_eq!((msgs[0].0, msgs[0].1), (1, 1));
    assert!(msgs[0].2.contains("G54"));
    assert!(msgs[1].2.contains("G41") && msgs[1].2.contains("not applied"));
    assert_eq!((msgs[2].0, msgs[2].1), (3, 1));
    assert!(msgs[2].2.contains("G61.2"));
    assert!(msgs[3].2.contains("G123"));
    assert_eq!(msgs[4].0, 7);
    assert!(msgs[4].2.contains("after the program end on line 6"));
    assert_eq!(p.motions, 5);
    assert!(p.warnings.iter().all(|w| w.severity == Severity::Warning));
}

#[test]
fn many_errors_with_lines_and_columns() {
    let text = "G1 X10 F100\n\
                G1 X10 Y?\n\
                G01 Y?\n\
                G0 E5\n\
                G1 X1.2.3\n\
                G1 X10 20\n\
                G2 X5 Y5 F100\n\
                G93 G1 X1\n\
                G1 A10\n\
                G43.4 H1\n\
                G1 G0 X1\n\
                G1 X1 X2\n\
                G81 X1 Y1 Z-1 R1\n\
                G1 X#1\n";
    let d = errors(text);
    let got: Vec<(usize, usize)> = d.0.iter().map(|e| (e.line, e.column)).collect();
    assert_eq!(
        got,
        [(2, 8), (3, 5), (4, 4), (5, 4), (6, 8), (7, 1), (8, 1), (9, 4), (10, 1), (11, 4), (12, 7), (13, 1), (14, 5)],
        "{d}"
    );
    let has = |i: usize, s: &str| assert!(d.0[i].message.contains(s), "{}", d.0[i]);
    has(0, "expected a number after 'Y'");
    has(2, "unknown address letter 'E'");
    has(3, "malformed number '1.2.3'");
    has(4, "two numbers after 'X'");
    has(5, "arc without centre: expected I and J");
    has(6, "G93 inverse-time feed is not supported by this reader yet: expected G94");
    has(7, "rotary axis word 'A'");
    has(8, "G43.4");
    has(9, "same modal group");
    has(10, "'X' given twice");
    has(11, "canned cycle G81");
    has(12, "parameters");
    assert!(d.0.iter().all(|e| e.severity == Severity::Error && e.file == "file.nc"));
    let shown = d.to_string();
    assert!(shown.contains("file.nc:3:5: error: expected a number after 'Y'\n  |\n3 | G01 Y?\n  |     ^"), "{shown}");
    assert!(shown.ends_with("13 errors"));
    // CRLF does not move columns.
    let crlf = errors(&text.replace('\n', "\r\n"));
    assert_eq!(crlf, d);
}

#[test]
fn feed_and_arc_errors() {
    let d = errors("G0 X1\nG1 X10\n  G2 X0 Y-11 I-10 J0 F100\nG3 X50 R10\nG1 F-5 X1\nF0 G1 X3");
    assert_eq!(d.0.len(), 5, "{d}");
    assert_eq!((d.0[0].line, d.0[0].column), (2, 1));
    assert!(d.0[0].message.contains("feed move without a feed rate: expected an F word on this or an earlier line"));
    assert_eq!((d.0[1].line, d.0[1].column), (3, 3));
    assert!(d.0[1].message.contains("10.0000 mm") && d.0[1].message.contains("11.0000 mm"), "{}", d.0[1]);
    assert!(d.0[2].message.contains("smaller than half"), "{}", d.0[2]);
    assert!(d.0[3].message.contains("negative feed rate"));
    assert!(d.0[4].message.contains("feed rate is zero"));
}

#[test]
fn limits_and_options() {
    let tiny = GcodeOptions { chord_tolerance: 1e-15, ..GcodeOptions::default() };
    let e = parse_gcode("G0 X10\nG2 I-10 F100", "f.nc", &tiny).unwrap_err();
    assert!(e.0[0].message.contains("chords"), "{e}");
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let o = GcodeOptions { chord_tolerance: bad, ..GcodeOptions::default() };
        let e = parse_gcode("G0 X1", "f.nc", &o).unwrap_err();
        assert!(e.to_string().starts_with("f.nc: error: invalid option chord_tolerance"), "{e}");
    }
    let huge = format!("G0 X1{}", "0".repeat(400));
    assert!(errors(&huge).0[0].message.contains("out of range"));
    let far = format!("G91 G0 X{}\n", "9".repeat(308)).repeat(2000);
    let d = errors(&far);
    assert!(d.0.iter().any(|e| e.message.contains("position out of range")), "{d}");
    let garbage = "?".repeat(10_000);
    let d = errors(&format!("{garbage}\n").repeat(MAX_ERRORS * 2));
    assert!(d.0.len() <= MAX_ERRORS + 1);
    assert!(d.0.last().unwrap().message.contains("too many errors"));
}

#[test]
fn read_error_names_the_file() {
    let missing = Path::new("/nonexistent/dir/part.nc");
    let e = read_gcode_file(missing, &GcodeOptions::default()).unwrap_err();
    assert!(matches!(e, ReadError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/dir/part.nc"), "{e}");
    let dir = std::env::temp_dir().join(format!("robomach-gcode-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.nc");
    std::fs::write(&file, b"(\xe9t\xe9)\nG1 X?\n").unwrap();
    let e = read_gcode_file(&file, &GcodeOptions::default()).unwrap_err();
    assert!(e.to_string().contains(&format!("{}:2:4: error", file.display())), "{e}");
    std::fs::write(&file, b"(\xe9t\xe9)\nG0 X1\n").unwrap();
    assert_eq!(read_gcode_file(&file, &GcodeOptions::default()).unwrap().motions, 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `cargo test -p robomach-postproc --release -- --ignored throughput --nocapture`
#[test]
#[ignore = "timing, run by hand"]
fn throughput() {
    let mut text = String::from("%\nO1000 (TEST)\nG21 G90 G17 G94\nG0 X0 Y0 Z5\n");
    let mut k = 0u64;
    while text.len() < 50_000_000 {
        k += 1;
        let x = (k % 1000) as f64 * 0.137;
        text.push_str(&format!("N{k} G1 X{x:.3} Y{:.3} Z-1.250 F1200.\n", 100.0 - x));
        if k % 10 == 0 {
            text.push_str(&format!("G3 X{:.3} Y{:.3} I1. J0. (arc)\n", x + 2.0, 100.0 - x));
        }
    }
    let opts = GcodeOptions { chord_tolerance: 0.01e-3, ..GcodeOptions::default() };
    let t = std::time::Instant::now();
    let p = parse_gcode(&text, "big.nc", &opts).unwrap();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "{:.1} MB in {dt:.3} s: {:.0} MB/s, {} vertices",
        text.len() as f64 / 1e6,
        text.len() as f64 / 1e6 / dt,
        p.vertices.len()
    );
}

fn check_no_panic(text: &str) {
    let opts = GcodeOptions { chord_tolerance: 1e-4, ..GcodeOptions::default() };
    if let Ok(p) = parse_gcode(text, "p.nc", &opts) {
        assert!(p.vertices.iter().all(|v| v.position.iter().all(|c| c.is_finite()) && v.feed.is_finite()));
        assert_eq!(p.vertices.last().map(|v| v.motion), Some(p.motions));
        assert!(p.vertices.windows(2).all(|w| w[0].motion <= w[1].motion));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        check_no_panic(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn random_gcode_like_text_never_panics(text in "([GgXYZIJKRFMN]|[0-3]|[ .+\\-]|9{3,12}|\n|\r\n|\\(|\\)|;|%|/){0,120}") {
        check_no_panic(&text);
    }

    #[test]
    fn random_arcs_end_on_their_end_point(
        x in -50.0..50.0f64, y in -50.0..50.0f64, i in -30.0..30.0f64, j in -30.0..30.0f64, cw in any::<bool>()
    ) {
        // Any end point on the circle through the start: the last vertex is the end point.
        let r = i.hypot(j);
        prop_assume!(r > 0.5);
        let (cx, cy) = (x + i, y + j);
        let a = (x * 0.37 + y).sin() * 3.0;
        let (ex, ey) = (cx + r * a.cos(), cy + r * a.sin());
        let text = format!("G0 X{x} Y{y}\nG{} X{ex} Y{ey} I{i} J{j} F100", if cw { 2 } else { 3 });
        let p = parse(&text);
        let last = p.vertices.last().unwrap().position;
        prop_assert!((last - Vector3::new(ex, ey, 0.0) * 1e-3).norm() < 1e-15);
        let pts: Vec<_> = p.vertices[1..].iter().map(|v| v.position).collect();
        prop_assert!(max_sagitta(&pts, (cx * 1e-3, cy * 1e-3), r * 1e-3) <= TOL + 1e-9);
    }
}
