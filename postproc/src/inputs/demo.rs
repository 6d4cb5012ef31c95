//! The embedded demo: the GP225 cell, the R390 tool in Al 7075-T6 and a generated finishing
//! toolpath of a circle-diamond-square test part (NAS 979 family).
//!
//! No dimensioned drawing of the standard part is at hand (docs/data.md section 6): the part is
//! parametric and its defaults (square 50 mm, diamond 45 mm, circle 40 mm, datum bore 25 mm,
//! 10 mm per level) are NOT to the standard; every output says so.

use std::fmt::Write as _;

/// Dimensions of the generated test part [mm].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestPart {
    /// Square boss side.
    pub square: f64,
    /// Diamond (square rotated 45 deg) side.
    pub diamond: f64,
    /// Circular boss diameter.
    pub circle: f64,
    /// Datum bore diameter.
    pub bore: f64,
    /// Height of each level (square, diamond, circle; bore depth).
    pub level: f64,
}

impl Default for TestPart {
    fn default() -> Self {
        TestPart { square: 50.0, diamond: 45.0, circle: 40.0, bore: 25.0, level: 10.0 }
    }
}

/// Label written into every demo output.
pub const NOT_TO_STANDARD: &str =
    "Demo part: parametric circle-diamond-square (NAS 979 family); dimensions are NOT to the standard.";

/// Cutting data of the demo (docs/data.md validation experiments: f_z 0.09 mm at 11000 rpm, 2 teeth).
pub const DEMO_RPM: f64 = 11000.0;
/// Feed [mm/min] = f_z * N * n = 0.09 * 2 * 11000.
pub const DEMO_FEED_MM_MIN: f64 = 1980.0;

/// The embedded demo job (program path filled in by the caller).
pub fn demo_job_toml(program: &str) -> String {
    format!(
        r#"title = "robomach demo: GP225, R390 D16 in Al 7075-T6, circle-diamond-square finishing (not to standard)"
material = "al7075-t6"
tolerance_mm = 0.1

[robot]
preset = "gp225"

[tool]
preset = "r390-016"
length_mm = 300

[table]
position_mm = [1900, 0, 650]

[placement]
x_mm = 0
y_mm = 0
rotation_deg = 0

[path]
home_deg = [0, 30, 0, 0, -60, 0]
sample_spacing_mm = 1.0

[[operation]]
name = "finishing contours"
program = "{program}"
axial_depth_mm = 10
radial_depth_mm = 1
mode = "climb"
spindle_rpm = {DEMO_RPM}

[output]
directory = "."
"#
    )
}

/// Clockwise offset path around a convex polygon given clockwise: edges shifted outward by the
/// tool radius `r`, joined by G2 arcs of radius `r` about the vertices (climb milling of an
/// outside contour with a clockwise spindle). Emits G-code blocks starting with a plunge at `z`.
fn outside_contour(out: &mut String, vertices: &[(f64, f64)], r: f64, z: f64, safe: f64) {
    let n = vertices.len();
    // Outward unit normal of edge i.
    let normal = |i: usize| {
        let (x0, y0) = vertices[i];
        let (x1, y1) = vertices[(i + 1) % n];
        let (dx, dy) = (x1 - x0, y1 - y0);
        let l = dx.hypot(dy);
        // For a clockwise polygon the outside is on the left of the edge direction.
        (-dy / l, dx / l)
    };
    let start = {
        let (nx, ny) = normal(0);
        (vertices[0].0 + r * nx, vertices[0].1 + r * ny)
    };
    let _ = writeln!(out, "G0 Z{safe:.3}");
    let _ = writeln!(out, "G0 X{:.4} Y{:.4}", start.0, start.1);
    let _ = writeln!(out, "G1 Z{z:.3}");
    for i in 0..n {
        let (nx, ny) = normal(i);
        let (x1, y1) = vertices[(i + 1) % n];
        let _ = writeln!(out, "G1 X{:.4} Y{:.4}", x1 + r * nx, y1 + r * ny);
        let (mx, my) = normal((i + 1) % n);
        let (ex, ey) = (x1 + r * mx, y1 + r * my);
        let _ = writeln!(out, "G2 X{:.4} Y{:.4} I{:.4} J{:.4}", ex, ey, -r * nx, -r * ny);
    }
    let _ = writeln!(out, "G0 Z{safe:.3}");
}

/// Full-circle pass: `cw` for an outside boss (G2), counter-clockwise for a bore (G3).
fn circle_pass(out: &mut String, radius: f64, z: f64, safe: f64, cw: bool) {
    let _ = writeln!(out, "G0 Z{safe:.3}");
    let _ = writeln!(out, "G0 X0 Y{radius:.4}");
    let _ = writeln!(out, "G1 Z{z:.3}");
    let _ = writeln!(out, "{} X0 Y{radius:.4} I0 J{:.4}", if cw { "G2" } else { "G3" }, -radius);
    let _ = writeln!(out, "G0 Z{safe:.3}");
}

/// ISO G-code of the finishing passes (part frame, mm, z up, part base at z = 0): square at
/// z = 0, diamond at one level, circle at two levels, bore to two levels; tool radius `tool_radius`.
pub fn demo_gcode(part: &TestPart, tool_radius: f64) -> String {
    let mut g = String::new();
    let top = 3.0 * part.level;
    let safe = top + 10.0;
    let _ = writeln!(g, "%");
    let _ = writeln!(g, "(robomach demo - {NOT_TO_STANDARD})");
    let _ = writeln!(
        g,
        "(square {} diamond {} circle {} bore {} mm, tool radius {} mm)",
        part.square, part.diamond, part.circle, part.bore, tool_radius
    );
    let _ = writeln!(g, "G21 G90 G94 G17");
    let _ = writeln!(g, "S{DEMO_RPM:.0} M3");
    let _ = writeln!(g, "F{DEMO_FEED_MM_MIN:.0}");
    let h = part.square / 2.0;
    // clockwise: top-left, top-right, bottom-right, bottom-left
    outside_contour(&mut g, &[(-h, h), (h, h), (h, -h), (-h, -h)], tool_radius, 0.0, safe);
    let d = part.diamond / std::f64::consts::SQRT_2;
    outside_contour(&mut g, &[(0.0, d), (d, 0.0), (0.0, -d), (-d, 0.0)], tool_radius, part.level, safe);
    circle_pass(&mut g, part.circle / 2.0 + tool_radius, 2.0 * part.level, safe, true);
    if part.bore / 2.0 > tool_radius {
        circle_pass(&mut g, part.bore / 2.0 - tool_radius, 2.0 * part.level, safe, false);
    }
    let _ = writeln!(g, "M5");
    let _ = writeln!(g, "M30");
    let _ = writeln!(g, "%");
    g
}
