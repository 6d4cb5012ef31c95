//! Small, deterministic SVG plotting for the reports: linear scales with "nice" 1-2-5 ticks,
//! a perceptual colour map (viridis-like, from our own table of stops) with a colour bar, axes
//! with tick and unit labels, line and scatter series, heatmap cells, polygons and text, and an
//! oblique projection for 3-D point clouds.
//!
//! Output is plain SVG 1.1 text: the same input gives the same bytes (fixed number formatting,
//! no hash-ordered containers); every text is XML-escaped. Coordinates are SVG user units (px).

use std::fmt::Write as _;

/// Escapes `&`, `<`, `>`, `"` and `'` for use in XML text and attribute values; drops control
/// characters that XML 1.0 does not allow.
pub fn escape_xml(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => out.push(c),
        }
    }
    out
}

/// A coordinate with two decimals, trailing zeros dropped, never "-0" (deterministic output).
pub fn fmt_coord(v: f64) -> String {
    if !v.is_finite() {
        return "0".into();
    }
    let r = (v * 100.0).round() / 100.0;
    let mut s = format!("{r:.2}");
    while s.ends_with('0') {
        s.pop();
    }
    if s.ends_with('.') {
        s.pop();
    }
    if s == "-0" { "0".into() } else { s }
}

/// A linear map from a data interval (domain) to a pixel interval (range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearScale {
    /// Data interval.
    pub domain: (f64, f64),
    /// Pixel interval (may be reversed, e.g. for a y axis pointing up).
    pub range: (f64, f64),
}

impl LinearScale {
    /// A scale; a degenerate domain is widened symmetrically so that `map` stays finite.
    pub fn new(domain: (f64, f64), range: (f64, f64)) -> Self {
        let (mut a, mut b) = domain;
        if !(a.is_finite() && b.is_finite()) {
            (a, b) = (0.0, 1.0);
        }
        if (b - a).abs() < 1e-300 {
            let h = if a.abs() > 0.0 { a.abs() * 0.05 } else { 0.5 };
            (a, b) = (a - h, b + h);
        }
        LinearScale { domain: (a, b), range }
    }
    /// Pixel position of a data value.
    pub fn map(&self, v: f64) -> f64 {
        let (a, b) = self.domain;
        let (r0, r1) = self.range;
        r0 + (v - a) / (b - a) * (r1 - r0)
    }
    /// Fraction of the domain, 0 at the start and 1 at the end (not clamped).
    pub fn fraction(&self, v: f64) -> f64 {
        (v - self.domain.0) / (self.domain.1 - self.domain.0)
    }
}

/// The "nice" step (1, 2 or 5 times a power of ten) giving about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let span = if span.is_finite() && span > 0.0 { span } else { 1.0 };
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let m = if f < 1.5 {
        1.0
    } else if f < 3.0 {
        2.0
    } else if f < 7.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Tick values: multiples of [`nice_step`] inside `[min, max]` (ends included within rounding).
pub fn nice_ticks(min: f64, max: f64, target: usize) -> Vec<f64> {
    let (lo, hi) = if min <= max { (min, max) } else { (max, min) };
    let step = nice_step(hi - lo, target);
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    let n = (last - first).max(-1.0) as i64;
    (0..=n).map(|k| (first + k as f64) * step).map(|v| if v.abs() < step * 1e-9 { 0.0 } else { v }).collect()
}

/// `[min, max]` widened outward to multiples of the nice step (for axes that end on a tick).
pub fn nice_range(min: f64, max: f64, target: usize) -> (f64, f64) {
    let (mut lo, mut hi) = if min <= max { (min, max) } else { (max, min) };
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-300 {
        let h = if lo.abs() > 0.0 { lo.abs() * 0.05 } else { 0.5 };
        lo -= h;
        hi += h;
    }
    let step = nice_step(hi - lo, target);
    ((lo / step + 1e-9).floor() * step, (hi / step - 1e-9).ceil() * step)
}

/// A tick label with as many decimals as the step needs.
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step > 0.0 && step.is_finite() { (-(step.log10().floor())).clamp(0.0, 9.0) as usize } else { 0 };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') { s.trim_start_matches('-').to_string() } else { s }
}

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// `#rrggbb`.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
}

/// Colour for values without data (unreachable points, NaN).
pub const NO_DATA: Rgb = Rgb(200, 200, 200);

/// A colour map: stops at equal spacing over [0, 1], linearly interpolated in sRGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColorMap {
    /// Name shown in legends.
    pub name: &'static str,
    /// Stops from 0 to 1.
    pub stops: &'static [Rgb],
}

/// Viridis-like perceptual map (dark purple - blue - green - yellow), ten stops.
pub const VIRIDIS: ColorMap = ColorMap {
    name: "viridis",
    stops: &[
        Rgb(0x44, 0x01, 0x54),
        Rgb(0x48, 0x28, 0x78),
        Rgb(0x3e, 0x49, 0x89),
        Rgb(0x31, 0x68, 0x8e),
        Rgb(0x26, 0x82, 0x8e),
        Rgb(0x1f, 0x9e, 0x89),
        Rgb(0x35, 0xb7, 0x79),
        Rgb(0x6e, 0xce, 0x58),
        Rgb(0xb5, 0xde, 0x2b),
        Rgb(0xfd, 0xe7, 0x25),
    ],
};

impl ColorMap {
    /// Colour at `t` in [0, 1] (clamped); [`NO_DATA`] for NaN.
    pub fn at(&self, t: f64) -> Rgb {
        if t.is_nan() {
            return NO_DATA;
        }
        let n = self.stops.len();
        if n == 1 {
            return self.stops[0];
        }
        let x = t.clamp(0.0, 1.0) * (n - 1) as f64;
        let i = (x.floor() as usize).min(n - 2);
        let f = x - i as f64;
        let (a, b) = (self.stops[i], self.stops[i + 1]);
        let mix = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * f).round().clamp(0.0, 255.0) as u8;
        Rgb(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
    }
}

/// Stroke/fill style of a shape (SVG presentation attributes).
#[derive(Debug, Clone, PartialEq)]
pub struct Style {
    /// Fill colour or `none`.
    pub fill: String,
    /// Stroke colour or `none`.
    pub stroke: String,
    /// Stroke width [px].
    pub width: f64,
    /// Dash pattern, e.g. "6 3" (empty = solid).
    pub dash: String,
    /// Opacity of the fill.
    pub fill_opacity: f64,
}

impl Style {
    /// Stroke only.
    pub fn stroke(colour: &str, width: f64) -> Self {
        Style { fill: "none".into(), stroke: colour.into(), width, dash: String::new(), fill_opacity: 1.0 }
    }
    /// Fill only.
    pub fn fill(colour: &str) -> Self {
        Style { fill: colour.into(), stroke: "none".into(), width: 0.0, dash: String::new(), fill_opacity: 1.0 }
    }
    /// With a dash pattern.
    pub fn dashed(mut self, dash: &str) -> Self {
        self.dash = dash.into();
        self
    }
    /// With a fill.
    pub fn filled(mut self, colour: &str, opacity: f64) -> Self {
        self.fill = colour.into();
        self.fill_opacity = opacity;
        self
    }
    fn attrs(&self) -> String {
        let mut s = format!(" fill=\"{}\" stroke=\"{}\"", escape_xml(&self.fill), escape_xml(&self.stroke));
        if self.stroke != "none" {
            let _ = write!(s, " stroke-width=\"{}\"", fmt_coord(self.width));
        }
        if !self.dash.is_empty() {
            let _ = write!(s, " stroke-dasharray=\"{}\"", escape_xml(&self.dash));
        }
        if self.fill != "none" && self.fill_opacity < 1.0 {
            let _ = write!(s, " fill-opacity=\"{}\"", fmt_coord(self.fill_opacity));
        }
        s
    }
}

/// Horizontal text anchor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    /// Text starts at x.
    Start,
    /// Text centred on x.
    Middle,
    /// Text ends at x.
    End,
}

/// Text style.
#[derive(Debug, Clone, PartialEq)]
pub struct TextStyle {
    /// Font size [px].
    pub size: f64,
    /// Anchor.
    pub anchor: Anchor,
    /// Bold.
    pub bold: bool,
    /// Colour.
    pub fill: String,
    /// Rotation about the anchor point [deg], e.g. -90 for a y-axis label.
    pub rotate: f64,
}

impl TextStyle {
    /// A text of `size` px with `anchor`, dark grey.
    pub fn new(size: f64, anchor: Anchor) -> Self {
        TextStyle { size, anchor, bold: false, fill: "#222".into(), rotate: 0.0 }
    }
    /// Bold.
    pub fn bold(mut self) -> Self {
        self.bold = true;
        self
    }
    /// Rotated.
    pub fn rotated(mut self, deg: f64) -> Self {
        self.rotate = deg;
        self
    }
    /// Coloured.
    pub fn coloured(mut self, c: &str) -> Self {
        self.fill = c.into();
        self
    }
}

/// An SVG document being built.
#[derive(Debug, Clone)]
pub struct Svg {
    /// Width [px].
    pub width: f64,
    /// Height [px].
    pub height: f64,
    body: String,
    clip_count: usize,
    id: String,
}

impl Svg {
    /// An empty drawing of `width` x `height` px; `id` is the element id (used for clip-path ids).
    pub fn new(id: &str, width: f64, height: f64) -> Self {
        Svg { width, height, body: String::new(), clip_count: 0, id: id.to_string() }
    }
    /// A rectangle.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, style: &Style) {
        let _ = writeln!(
            self.body,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"{}/>",
            fmt_coord(x),
            fmt_coord(y),
            fmt_coord(w.max(0.0)),
            fmt_coord(h.max(0.0)),
            style.attrs()
        );
    }
    /// A line segment.
    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, style: &Style) {
        let _ = writeln!(
            self.body,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\"{}/>",
            fmt_coord(x1),
            fmt_coord(y1),
            fmt_coord(x2),
            fmt_coord(y2),
            style.attrs()
        );
    }
    fn points_attr(points: &[(f64, f64)]) -> String {
        let mut s = String::with_capacity(points.len() * 12);
        for (i, (x, y)) in points.iter().enumerate() {
            if i > 0 {
                s.push(' ');
            }
            s.push_str(&fmt_coord(*x));
            s.push(',');
            s.push_str(&fmt_coord(*y));
        }
        s
    }
    /// An open polyline (nothing for fewer than two points).
    pub fn polyline(&mut self, points: &[(f64, f64)], style: &Style) {
        if points.len() >= 2 {
            let _ = writeln!(
                self.body,
                "<polyline points=\"{}\"{} stroke-linejoin=\"round\"/>",
                Self::points_attr(points),
                style.attrs()
            );
        }
    }
    /// A closed polygon (nothing for fewer than three points).
    pub fn polygon(&mut self, points: &[(f64, f64)], style: &Style) {
        if points.len() >= 3 {
            let _ = writeln!(self.body, "<polygon points=\"{}\"{}/>", Self::points_attr(points), style.attrs());
        }
    }
    /// A circle.
    pub fn circle(&mut self, cx: f64, cy: f64, r: f64, style: &Style) {
        let _ = writeln!(
            self.body,
            "<circle cx=\"{}\" cy=\"{}\" r=\"{}\"{}/>",
            fmt_coord(cx),
            fmt_coord(cy),
            fmt_coord(r),
            style.attrs()
        );
    }
    /// A text (escaped).
    pub fn text(&mut self, x: f64, y: f64, text: &str, style: &TextStyle) {
        let anchor = match style.anchor {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        };
        let mut attrs = format!(
            "x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"{anchor}\" fill=\"{}\"",
            fmt_coord(x),
            fmt_coord(y),
            fmt_coord(style.size),
            escape_xml(&style.fill)
        );
        if style.bold {
            attrs.push_str(" font-weight=\"bold\"");
        }
        if style.rotate != 0.0 {
            let _ = write!(attrs, " transform=\"rotate({} {} {})\"", fmt_coord(style.rotate), fmt_coord(x), fmt_coord(y));
        }
        let _ = writeln!(self.body, "<text {attrs}>{}</text>", escape_xml(text));
    }
    /// A tooltip-free raw group start clipped to a rectangle; close it with [`Svg::end_group`].
    pub fn begin_clip(&mut self, x: f64, y: f64, w: f64, h: f64) {
        self.clip_count += 1;
        let id = format!("{}-clip{}", escape_xml(&self.id), self.clip_count);
        let _ = writeln!(
            self.body,
            "<clipPath id=\"{id}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>\n<g clip-path=\"url(#{id})\">",
            fmt_coord(x),
            fmt_coord(y),
            fmt_coord(w),
            fmt_coord(h)
        );
    }
    /// A group with crisp edges (heatmap cells: no seams between neighbours); close it with
    /// [`Svg::end_group`].
    pub fn begin_crisp(&mut self) {
        self.body.push_str("<g shape-rendering=\"crispEdges\">\n");
    }
    /// Closes a group.
    pub fn end_group(&mut self) {
        self.body.push_str("</g>\n");
    }
    /// The `<svg>` element: `class` for CSS, `label` as its accessible title.
    pub fn finish(&self, class: &str, label: &str) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" id=\"{}\" class=\"{}\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" role=\"img\" aria-label=\"{}\" font-family=\"sans-serif\">\n<title>{}</title>\n{}</svg>\n",
            escape_xml(&self.id),
            escape_xml(class),
            fmt_coord(self.width),
            fmt_coord(self.height),
            fmt_coord(self.width),
            fmt_coord(self.height),
            escape_xml(label),
            escape_xml(label),
            self.body
        )
    }
}

/// What an [`Axes`] shows.
#[derive(Debug, Clone, PartialEq)]
pub struct AxesSpec {
    /// Title above the plot.
    pub title: String,
    /// x-axis label with unit, e.g. "x [mm]".
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Data range of x.
    pub x_range: (f64, f64),
    /// Data range of y.
    pub y_range: (f64, f64),
    /// Same px per unit on both axes (maps, top views): the ranges are widened to fit.
    pub equal_aspect: bool,
    /// Leave room on the right for a colour bar.
    pub colour_bar: bool,
    /// Use the ranges as given (heatmaps) instead of widening them to tick multiples.
    pub tight: bool,
}

/// A 2-D plot frame inside an [`Svg`]: margins, scales, ticks, grid, labels.
#[derive(Debug, Clone)]
pub struct Axes {
    /// The drawing.
    pub svg: Svg,
    /// Data x to px.
    pub x: LinearScale,
    /// Data y to px (up).
    pub y: LinearScale,
    /// Plot area left edge [px].
    pub left: f64,
    /// Plot area top edge [px].
    pub top: f64,
    /// Plot area width [px].
    pub width: f64,
    /// Plot area height [px].
    pub height: f64,
}

/// Margins of an [`Axes`] [px]: left, right (without / with colour bar), top, bottom.
const MARGIN_LEFT: f64 = 64.0;
const MARGIN_RIGHT: f64 = 16.0;
const MARGIN_RIGHT_BAR: f64 = 118.0;
const MARGIN_TOP: f64 = 30.0;
const MARGIN_BOTTOM: f64 = 46.0;

impl Axes {
    /// A plot of `width` x `height` px with frame, grid, ticks and labels drawn.
    pub fn new(id: &str, width: f64, height: f64, spec: &AxesSpec) -> Self {
        let mut svg = Svg::new(id, width, height);
        let right = if spec.colour_bar { MARGIN_RIGHT_BAR } else { MARGIN_RIGHT };
        let (left, top) = (MARGIN_LEFT, MARGIN_TOP);
        let pw = (width - left - right).max(10.0);
        let ph = (height - top - MARGIN_BOTTOM).max(10.0);
        // About one tick per 80 px across and 60 px up.
        let (nxt, nyt) = (((pw / 70.0) as usize).clamp(3, 8), ((ph / 60.0) as usize).clamp(2, 7));
        let (mut xr, mut yr) = if spec.tight {
            (LinearScale::new(spec.x_range, (0.0, 1.0)).domain, LinearScale::new(spec.y_range, (0.0, 1.0)).domain)
        } else {
            (nice_range(spec.x_range.0, spec.x_range.1, nxt), nice_range(spec.y_range.0, spec.y_range.1, nyt))
        };
        if spec.equal_aspect {
            // Widen the narrower range about its centre so that 1 unit is the same in x and y.
            let sx = (xr.1 - xr.0) / pw;
            let sy = (yr.1 - yr.0) / ph;
            if sx > sy {
                let c = 0.5 * (yr.0 + yr.1);
                let h = 0.5 * sx * ph;
                yr = (c - h, c + h);
            } else {
                let c = 0.5 * (xr.0 + xr.1);
                let h = 0.5 * sy * pw;
                xr = (c - h, c + h);
            }
        }
        let x = LinearScale::new(xr, (left, left + pw));
        let y = LinearScale::new(yr, (top + ph, top));
        svg.rect(0.0, 0.0, width, height, &Style::fill("#ffffff"));
        svg.rect(left, top, pw, ph, &Style::fill("#fafafa").filled("#fafafa", 1.0));
        let grid = Style::stroke("#dddddd", 1.0);
        let tick = Style::stroke("#444444", 1.0);
        let label = TextStyle::new(11.0, Anchor::Middle);
        let xt = nice_ticks(x.domain.0, x.domain.1, nxt);
        let xs = nice_step(x.domain.1 - x.domain.0, nxt);
        for v in &xt {
            let px = x.map(*v);
            svg.line(px, top, px, top + ph, &grid);
            svg.line(px, top + ph, px, top + ph + 5.0, &tick);
            svg.text(px, top + ph + 17.0, &tick_label(*v, xs), &label);
        }
        let yt = nice_ticks(y.domain.0, y.domain.1, nyt);
        let ys = nice_step(y.domain.1 - y.domain.0, nyt);
        let ylabel = TextStyle::new(11.0, Anchor::End);
        for v in &yt {
            let py = y.map(*v);
            svg.line(left, py, left + pw, py, &grid);
            svg.line(left - 5.0, py, left, py, &tick);
            svg.text(left - 8.0, py + 4.0, &tick_label(*v, ys), &ylabel);
        }
        svg.rect(left, top, pw, ph, &Style::stroke("#444444", 1.0));
        svg.text(left + pw / 2.0, height - 8.0, &spec.x_label, &TextStyle::new(12.0, Anchor::Middle));
        svg.text(15.0, top + ph / 2.0, &spec.y_label, &TextStyle::new(12.0, Anchor::Middle).rotated(-90.0));
        svg.text(left, 19.0, &spec.title, &TextStyle::new(13.0, Anchor::Start).bold());
        Axes { svg, x, y, left, top, width: pw, height: ph }
    }
    /// Data to px.
    pub fn px(&self, x: f64, y: f64) -> (f64, f64) {
        (self.x.map(x), self.y.map(y))
    }
    /// Starts drawing clipped to the plot area.
    pub fn begin_plot_area(&mut self) {
        self.svg.begin_clip(self.left, self.top, self.width, self.height);
    }
    /// Ends [`Axes::begin_plot_area`].
    pub fn end_plot_area(&mut self) {
        self.svg.end_group();
    }
    /// A line series in data coordinates; NaN values break the line.
    pub fn line_series(&mut self, xs: &[f64], ys: &[f64], style: &Style) {
        let mut run: Vec<(f64, f64)> = Vec::new();
        for (x, y) in xs.iter().zip(ys) {
            if x.is_finite() && y.is_finite() {
                run.push(self.px(*x, *y));
            } else {
                self.svg.polyline(&run, style);
                run.clear();
            }
        }
        self.svg.polyline(&run, style);
    }
    /// A horizontal reference line across the plot area with a label at its right end.
    pub fn hline(&mut self, y: f64, label: &str, style: &Style) {
        if !y.is_finite() || y < self.y.domain.0 || y > self.y.domain.1 {
            return;
        }
        let py = self.y.map(y);
        self.svg.line(self.left, py, self.left + self.width, py, style);
        self.svg.text(self.left + self.width - 4.0, py - 4.0, label, &TextStyle::new(11.0, Anchor::End).coloured(&style.stroke));
    }
    /// A legend in the top-right corner of the plot area: (colour, dash, label).
    pub fn legend(&mut self, entries: &[(&str, &str, &str)]) {
        if entries.is_empty() {
            return;
        }
        let w = entries.iter().map(|e| e.2.chars().count()).max().unwrap_or(0) as f64 * 6.4 + 36.0;
        let h = entries.len() as f64 * 16.0 + 6.0;
        let (x0, y0) = (self.left + self.width - w - 6.0, self.top + 6.0);
        self.svg.rect(x0, y0, w, h, &Style::stroke("#999999", 0.8).filled("#ffffff", 0.88));
        for (i, (colour, dash, label)) in entries.iter().enumerate() {
            let y = y0 + 14.0 + i as f64 * 16.0;
            self.svg.line(x0 + 6.0, y - 4.0, x0 + 26.0, y - 4.0, &Style::stroke(colour, 2.5).dashed(dash));
            self.svg.text(x0 + 30.0, y, label, &TextStyle::new(11.0, Anchor::Start));
        }
    }
    /// A vertical colour bar right of the plot area for values `range` of `map`, labelled
    /// `label` (with unit); `marks` are labelled reference values (e.g. the tolerance).
    pub fn colour_bar(&mut self, map: &ColorMap, range: (f64, f64), label: &str, marks: &[(f64, &str)]) {
        let x0 = self.left + self.width + 34.0;
        colour_bar(&mut self.svg, x0, self.top, self.height, map, range, label, marks);
    }
    /// The finished `<svg>` element.
    pub fn finish(&self, class: &str, label: &str) -> String {
        self.svg.finish(class, label)
    }
}

/// A vertical colour bar at `x0`, from `top` down `h` px, for values `range` of `map`, with ticks,
/// the rotated `label` (with unit) and labelled reference `marks` (drawn red with a white halo).
pub fn colour_bar(
    svg: &mut Svg,
    x0: f64,
    top: f64,
    h: f64,
    map: &ColorMap,
    range: (f64, f64),
    label: &str,
    marks: &[(f64, &str)],
) {
    let w = 14.0;
    let scale = LinearScale::new(range, (top + h, top));
    let n = 64;
    for k in 0..n {
        let t = (k as f64 + 0.5) / n as f64;
        let y = top + h * (1.0 - (k + 1) as f64 / n as f64);
        svg.rect(x0, y, w, h / n as f64 + 0.6, &Style::fill(&map.at(t).hex()));
    }
    svg.rect(x0, top, w, h, &Style::stroke("#444444", 0.8));
    let step = nice_step(scale.domain.1 - scale.domain.0, 5);
    let ts = TextStyle::new(10.0, Anchor::Start);
    for v in nice_ticks(scale.domain.0, scale.domain.1, 5) {
        let y = scale.map(v);
        svg.line(x0 + w, y, x0 + w + 4.0, y, &Style::stroke("#444444", 1.0));
        svg.text(x0 + w + 6.0, y + 3.5, &tick_label(v, step), &ts);
    }
    for (v, text) in marks {
        if v.is_finite() && *v >= scale.domain.0 && *v <= scale.domain.1 {
            let y = scale.map(*v);
            svg.line(x0 - 3.0, y, x0 + w + 3.0, y, &Style::stroke("#ffffff", 5.0));
            svg.line(x0 - 3.0, y, x0 + w + 3.0, y, &Style::stroke(TOLERANCE_COLOUR, 2.5));
            svg.text(x0 - 5.0, y + 3.5, text, &TextStyle::new(10.0, Anchor::End).coloured(TOLERANCE_COLOUR).bold());
        }
    }
    svg.text(x0 + w + 58.0, top + h / 2.0, label, &TextStyle::new(12.0, Anchor::Middle).rotated(-90.0));
}

/// Colour of tolerance marks and of points above the tolerance.
pub const TOLERANCE_COLOUR: &str = "#d62728";

/// Oblique (axonometric) projection of 3-D points for a viewer at azimuth `azimuth` about z
/// (from +x toward +y) and elevation `elevation` above the xy plane [rad]: returns the screen
/// (right, up) coordinates and the depth (larger = nearer the viewer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oblique {
    /// Azimuth [rad].
    pub azimuth: f64,
    /// Elevation [rad].
    pub elevation: f64,
}

impl Oblique {
    /// (right, up, depth) of a point.
    pub fn project(&self, p: [f64; 3]) -> (f64, f64, f64) {
        let (sa, ca) = self.azimuth.sin_cos();
        let (se, ce) = self.elevation.sin_cos();
        // Viewer direction d = (ce ca, ce sa, se); right = z x d normalized = (-sa, ca, 0); up = d x right.
        let right = -sa * p[0] + ca * p[1];
        let up = -se * ca * p[0] - se * sa * p[1] + ce * p[2];
        let depth = ce * ca * p[0] + ce * sa * p[1] + se * p[2];
        (right, up, depth)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn escaping_covers_markup_and_quotes() {
        assert_eq!(escape_xml("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;");
        assert_eq!(escape_xml("bell\u{7}tab\t"), "belltab\t");
        let mut s = Svg::new("t<1>", 10.0, 10.0);
        s.text(1.0, 2.0, "</text><script>x</script>", &TextStyle::new(10.0, Anchor::Start));
        let out = s.finish("c\"", "a & b");
        assert!(!out.contains("<script"));
        let doc = roxmltree::Document::parse(&out).unwrap();
        let text = doc.descendants().find(|n| n.has_tag_name("text")).unwrap();
        assert_eq!(text.text(), Some("</text><script>x</script>"));
        assert_eq!(doc.root_element().attribute("id"), Some("t<1>"));
    }

    #[test]
    fn ticks_are_nice_and_inside_the_range() {
        assert_eq!(nice_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        assert_eq!(nice_ticks(-3.0, 7.0, 5), vec![-2.0, 0.0, 2.0, 4.0, 6.0]);
        assert_eq!(nice_ticks(1900.0, 2100.0, 4), vec![1900.0, 1950.0, 2000.0, 2050.0, 2100.0]);
        assert_eq!(nice_step(0.037, 5), 0.01);
        assert_eq!(nice_step(0.037, 8), 0.005);
        assert_eq!(nice_step(730.0, 6), 100.0);
        assert_eq!(nice_range(0.013, 0.087, 5), (0.01, 0.09));
        for (lo, hi) in [(0.0013, 0.0871), (-512.0, 33.0), (5.0, 5.0)] {
            let (a, b) = nice_range(lo, hi, 5);
            assert!(a <= lo && b >= hi && b > a);
            let t = nice_ticks(a, b, 5);
            assert!(t.len() >= 2 && t.iter().all(|v| *v >= a - 1e-12 && *v <= b + 1e-12));
        }
        assert_eq!(tick_label(0.6000000000000001, 0.2), "0.6");
        assert_eq!(tick_label(-0.0, 0.5), "0.0");
        assert_eq!(tick_label(2050.0, 50.0), "2050");
        assert_eq!(tick_label(0.015, 0.005), "0.015");
    }

    #[test]
    fn scales_map_ends_and_degenerate_domains() {
        let s = LinearScale::new((10.0, 20.0), (300.0, 100.0));
        assert_eq!(s.map(10.0), 300.0);
        assert_eq!(s.map(20.0), 100.0);
        assert_eq!(s.map(15.0), 200.0);
        let d = LinearScale::new((3.0, 3.0), (0.0, 100.0));
        assert!((d.map(3.0) - 50.0).abs() < 1e-12);
        let n = LinearScale::new((f64::NAN, 1.0), (0.0, 1.0));
        assert!(n.map(0.5).is_finite());
    }

    #[test]
    fn colour_map_endpoints_and_monotone_lightness() {
        assert_eq!(VIRIDIS.at(0.0), Rgb(0x44, 0x01, 0x54));
        assert_eq!(VIRIDIS.at(1.0), Rgb(0xfd, 0xe7, 0x25));
        assert_eq!(VIRIDIS.at(-3.0), VIRIDIS.at(0.0));
        assert_eq!(VIRIDIS.at(7.0), VIRIDIS.at(1.0));
        assert_eq!(VIRIDIS.at(f64::NAN), NO_DATA);
        assert_eq!(VIRIDIS.at(1.0).hex(), "#fde725");
        // Perceptual order: relative luminance grows along the map.
        let lum = |c: Rgb| 0.2126 * c.0 as f64 + 0.7152 * c.1 as f64 + 0.0722 * c.2 as f64;
        let mut last = -1.0;
        for k in 0..=50 {
            let l = lum(VIRIDIS.at(k as f64 / 50.0));
            assert!(l > last, "luminance increases at {k}");
            last = l;
        }
    }

    #[test]
    fn output_is_deterministic_and_well_formed() {
        let spec = AxesSpec {
            title: "t".into(),
            x_label: "x [mm]".into(),
            y_label: "y [mm]".into(),
            x_range: (-1.0, 1.0),
            y_range: (0.0, 3.0),
            equal_aspect: true,
            colour_bar: true,
            tight: false,
        };
        let draw = || {
            let mut a = Axes::new("p", 400.0, 300.0, &spec);
            a.begin_plot_area();
            a.line_series(&[-1.0, 0.0, f64::NAN, 0.5, 1.0], &[0.0, 1.0, 2.0, 2.5, 3.0], &Style::stroke("#1f77b4", 2.0));
            a.end_plot_area();
            a.hline(2.0, "tol", &Style::stroke("#d62728", 1.0).dashed("4 2"));
            a.colour_bar(&VIRIDIS, (0.0, 0.2), "|d| [mm]", &[(0.1, "tol")]);
            a.legend(&[("#1f77b4", "", "series")]);
            a.finish("plot", "test")
        };
        let (a, b) = (draw(), draw());
        assert_eq!(a, b);
        let doc = roxmltree::Document::parse(&a).unwrap();
        // The NaN splits the series into two polylines.
        assert_eq!(doc.descendants().filter(|n| n.has_tag_name("polyline")).count(), 2);
        // Equal aspect: px per unit equal in x and y.
        let ax = Axes::new("q", 400.0, 300.0, &spec);
        let kx = (ax.x.range.1 - ax.x.range.0) / (ax.x.domain.1 - ax.x.domain.0);
        let ky = (ax.y.range.0 - ax.y.range.1) / (ax.y.domain.1 - ax.y.domain.0);
        assert!((kx - ky).abs() < 1e-9 * kx);
        assert!(ax.x.domain.0 <= -1.0 && ax.x.domain.1 >= 1.0 && ax.y.domain.0 <= 0.0 && ax.y.domain.1 >= 3.0);
        assert_eq!(fmt_coord(-0.001), "0");
        assert_eq!(fmt_coord(12.345), "12.35");
        assert_eq!(fmt_coord(3.0), "3");
    }

    #[test]
    fn oblique_projection_is_a_rotation() {
        let o = Oblique { azimuth: 0.6, elevation: 0.5 };
        let p = [0.3, -1.2, 0.7];
        let (r, u, d) = o.project(p);
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        assert!(((r * r + u * u + d * d).sqrt() - n).abs() < 1e-12, "orthonormal basis keeps lengths");
        // z projects straight up scaled by cos(elevation).
        let (r, u, _) = o.project([0.0, 0.0, 1.0]);
        assert!(r.abs() < 1e-15 && (u - 0.5f64.cos()).abs() < 1e-15);
    }
}
