//! The HTML report a planner looks at: one self-contained file (inline SVG and CSS; no
//! scripts, fonts or network) showing where the part will be out of tolerance and what an
//! optimization changed.
//!
//! [`render_html`] is fed plain data ([`ReportData`]): the CLI commands (`simulate`, `optimize`,
//! `demo`) and later analyses (dynamic simulation, modes) build one and call it; see
//! `report_data.rs` for the builders from runs. Inputs are SI (m, N, m/s, s); the report shows
//! mm, N, mm/min and s. The document is well-formed XML (polyglot HTML), so tests parse it.

pub use crate::inputs::job::DeviationColour;
use crate::outputs::atomic_write::{OutputError, write_atomic_bytes};
use crate::outputs::svg_plot::{
    Anchor, Axes, AxesSpec, LinearScale, Oblique, Style, Svg, TOLERANCE_COLOUR, TextStyle, VIRIDIS, colour_bar, escape_xml,
    nice_step, nice_ticks, tick_label,
};
use crate::pipeline::feed_remedies::{Remedy, ScheduleTrial};
use crate::pipeline::optimize::same_points;
use crate::pipeline::report_maps::{Footprint, StiffnessMaps, StiffnessSlice};
use crate::pipeline::verdict::{Verdict, coverage_note};
use robomach::deviation::{DeviationSummary, PointDeviation, ToleranceMetric};
use std::fmt::Write as _;
use std::path::Path;

/// One plan (a setup and feeds with its prediction): the initial plan, an optimized one, ...
#[derive(Debug, Clone)]
pub struct ReportPlan<'a> {
    /// Name shown in legends and tables.
    pub name: String,
    /// Per-point predictions in toolpath order.
    pub points: &'a [PointDeviation],
    /// Feed per point [m/s], when known.
    pub feed: Option<&'a [f64]>,
    /// Summary (against the report's tolerance).
    pub summary: DeviationSummary,
    /// Machining time of the feed moves [s], when known.
    pub process_time: Option<f64>,
    /// The setup in words (placement, tool spin).
    pub setup: String,
}

/// The cell seen from above, robot base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSketch {
    /// Robot name.
    pub robot: String,
    /// Table centre (x, y) [m].
    pub table_centre: [f64; 2],
    /// Table radius drawn [m].
    pub table_radius: f64,
    /// Whether the radius is nominal (not given by the job).
    pub table_radius_nominal: bool,
    /// Workpiece footprints, one per plan.
    pub footprints: Vec<Footprint>,
}

/// One natural mode.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeRow {
    /// Natural frequency [Hz].
    pub frequency_hz: f64,
    /// Modal damping ratio, when known.
    pub damping_ratio: Option<f64>,
    /// Short description (dominant joint or direction).
    pub description: String,
}

/// Natural frequencies at a pose (from a modal analysis).
#[derive(Debug, Clone, PartialEq)]
pub struct ModalTable {
    /// Where they were computed (pose, model).
    pub pose: String,
    /// Modes, lowest first.
    pub modes: Vec<ModeRow>,
}

/// The dynamic run beside the quasi-static one (`simulate --dynamic`).
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicTable {
    /// The analysis (`time` or `harmonic`).
    pub mode: String,
    /// Quasi-static summary (its period peaks are an upper bound).
    pub quasi_static: DeviationSummary,
    /// Dynamic summary.
    pub dynamic: DeviationSummary,
}

/// Everything the report shows.
#[derive(Debug, Clone, Default)]
pub struct ReportData<'a> {
    /// Title.
    pub title: String,
    /// Run description (label, value).
    pub run_info: Vec<(String, String)>,
    /// Deviation tolerance [m].
    pub tolerance: f64,
    /// What the tolerance is checked against.
    pub metric: ToleranceMetric,
    /// Colour of the deviation maps.
    pub colour: DeviationColour,
    /// Plans; the first is the reference ("before") of the improvement columns.
    pub plans: Vec<ReportPlan<'a>>,
    /// Stiffness maps, when computed.
    pub stiffness: Option<StiffnessMaps>,
    /// The cell from above.
    pub cell: Option<CellSketch>,
    /// Natural frequencies, where computed.
    pub modal: Option<ModalTable>,
    /// The dynamic run, where computed.
    pub dynamic: Option<DynamicTable>,
    /// Feed schedules tried (optimize): points out of tolerance vs cycle time.
    pub schedule_trials: Vec<ScheduleTrial>,
    /// Remedies where feed alone cannot bring points into tolerance (optimize).
    pub remedies: Vec<Remedy>,
    /// The compensation in words (optimize, when computed).
    pub compensation: Option<String>,
    /// Files written and what each is for (optimize: the files to load).
    pub files_to_load: Vec<(String, String)>,
    /// Warnings (unreachable points, singularity proximity, reader warnings).
    pub warnings: Vec<String>,
    /// Notes (estimated parameters, demo labels).
    pub notes: Vec<String>,
    /// The verdict, shown first (`pipeline::verdict`).
    pub verdict: Option<Verdict>,
}

/// Series colours of the plans (first = initial).
const PLAN_COLOURS: [&str; 4] = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd"];
const PLAN_DASHES: [&str; 4] = ["", "7 3", "", "2 2"];
/// At most this many coloured points per deviation map (the largest deviation per bucket is kept).
const MAX_MAP_POINTS: usize = 4000;
/// At most this many buckets per line plot (min and max per bucket are kept).
const MAX_LINE_BUCKETS: usize = 1500;
/// Plot sizes [px].
const WIDE: (f64, f64) = (580.0, 420.0);
const HEAT: (f64, f64) = (386.0, 340.0);

fn plan_colour(i: usize) -> &'static str {
    PLAN_COLOURS[i % PLAN_COLOURS.len()]
}

fn mm(v: f64) -> f64 {
    v * 1e3
}

/// Cumulative distance along the toolpath (part frame) [m].
fn path_length(points: &[PointDeviation]) -> Vec<f64> {
    let mut s = Vec::with_capacity(points.len());
    let mut acc = 0.0;
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            let d = (p.position_part - points[i - 1].position_part).norm();
            if d.is_finite() {
                acc += d;
            }
        }
        s.push(acc);
    }
    s
}

/// The value coloured in the maps [m] (NaN without a deviation).
fn colour_value(p: &PointDeviation, colour: DeviationColour, metric: ToleranceMetric) -> f64 {
    if !p.status.has_deviation() {
        return f64::NAN;
    }
    match colour {
        DeviationColour::Magnitude => p.magnitude(metric),
        DeviationColour::Axis(k) => p.deviation_base.mean[k.min(2)],
    }
}

/// Indices of the cutting points to draw: all of them, or per bucket the one of largest |value|.
fn map_subset(points: &[PointDeviation], values: &[f64]) -> Vec<usize> {
    let idx: Vec<usize> = (0..points.len()).filter(|&i| points[i].cutting && values[i].is_finite()).collect();
    if idx.len() <= MAX_MAP_POINTS {
        return idx;
    }
    let b = idx.len().div_ceil(MAX_MAP_POINTS);
    idx.chunks(b).filter_map(|c| c.iter().copied().max_by(|&i, &j| values[i].abs().total_cmp(&values[j].abs()))).collect()
}

/// A line series reduced to at most [`MAX_LINE_BUCKETS`] buckets keeping min and max of each
/// (NaN gaps are kept).
fn envelope(xs: &[f64], ys: &[f64]) -> (Vec<f64>, Vec<f64>) {
    if xs.len() <= 2 * MAX_LINE_BUCKETS {
        return (xs.to_vec(), ys.to_vec());
    }
    let b = xs.len().div_ceil(MAX_LINE_BUCKETS);
    let (mut ox, mut oy) = (Vec::new(), Vec::new());
    for k in (0..xs.len()).step_by(b) {
        let end = (k + b).min(xs.len());
        let finite: Vec<usize> = (k..end).filter(|&i| ys[i].is_finite()).collect();
        if let (Some(&lo), Some(&hi)) =
            (finite.iter().min_by(|&&i, &&j| ys[i].total_cmp(&ys[j])), finite.iter().max_by(|&&i, &&j| ys[i].total_cmp(&ys[j])))
        {
            let (a, c) = if lo <= hi { (lo, hi) } else { (hi, lo) };
            ox.push(xs[a]);
            oy.push(ys[a]);
            if c != a {
                ox.push(xs[c]);
                oy.push(ys[c]);
            }
        }
        if finite.len() < end - k {
            ox.push(xs[end - 1]);
            oy.push(f64::NAN);
        }
    }
    (ox, oy)
}

/// What the maps of a plan leave out when they thin a large toolpath ([`map_subset`],
/// [`failed_point_markers`]): `None` when every point is drawn.
fn map_thinning_note(data: &ReportData<'_>, plan: &ReportPlan<'_>) -> Option<String> {
    let values: Vec<f64> = plan.points.iter().map(|p| colour_value(p, data.colour, data.metric)).collect();
    let coloured = (0..plan.points.len()).filter(|&i| plan.points[i].cutting && values[i].is_finite()).count();
    let failed = plan.points.iter().filter(|p| !p.status.has_deviation()).count();
    if coloured <= MAX_MAP_POINTS && failed <= MAX_MAP_POINTS {
        return None;
    }
    let drawn = map_subset(plan.points, &values).len();
    let crosses = failed.div_ceil(failed.div_ceil(MAX_MAP_POINTS).max(1));
    let crosses = if failed > 0 { format!(" and {crosses} of the {failed} crosses") } else { String::new() };
    Some(format!(
        "{}: the maps draw {drawn} of the {coloured} coloured cutting points (the largest deviation of every {} consecutive ones){crosses}; every point is in the CSV file and the workbook.",
        plan.name,
        coloured.div_ceil(MAX_MAP_POINTS).max(1)
    ))
}

/// What the along-path plots of a plan leave out ([`envelope`]): `None` when every point is drawn.
fn line_thinning_note(plan: &ReportPlan<'_>) -> Option<String> {
    let n = plan.points.len();
    if n <= 2 * MAX_LINE_BUCKETS {
        return None;
    }
    let b = n.div_ceil(MAX_LINE_BUCKETS);
    Some(format!(
        "{}: the lines along the path draw the smallest and the largest value of every {b} consecutive points of the {n} ({} groups); every point is in the CSV file and the workbook.",
        plan.name,
        n.div_ceil(b)
    ))
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut r: Option<(f64, f64)> = None;
    for v in values.filter(|v| v.is_finite()) {
        r = Some(match r {
            None => (v, v),
            Some((a, b)) => (a.min(v), b.max(v)),
        });
    }
    r
}

/// The 5th to 95th percentile of the finite values: a colour range that near-singular outliers
/// (stiffness peaks) do not wash out; values beyond get the end colours.
fn robust_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(0.05), at(0.95));
    Some(if hi > lo { (lo, hi) } else { (v[0], v[v.len() - 1]) })
}

/// The shared colour range of the deviation maps [mm].
fn colour_range(data: &ReportData<'_>) -> (f64, f64) {
    let vals = data
        .plans
        .iter()
        .flat_map(|p| p.points.iter().filter(|d| d.cutting).map(|d| mm(colour_value(d, data.colour, data.metric))));
    match (data.colour, finite_range(vals)) {
        (DeviationColour::Magnitude, Some((_, hi))) => (0.0, hi.max(mm(data.tolerance) * 1.05).max(1e-6)),
        (DeviationColour::Magnitude, None) => (0.0, mm(data.tolerance).max(1e-3)),
        (DeviationColour::Axis(_), Some((lo, hi))) => {
            let m = lo.abs().max(hi.abs()).max(1e-6);
            (-m, m)
        }
        (DeviationColour::Axis(_), None) => (-1e-3, 1e-3),
    }
}

fn colour_label(data: &ReportData<'_>) -> String {
    match data.colour {
        DeviationColour::Magnitude => match data.metric {
            ToleranceMetric::PeriodMean => "|d| period mean [mm]".into(),
            ToleranceMetric::PeriodPeak => "|d| period peak [mm]".into(),
        },
        DeviationColour::Axis(k) => format!("d{} base, mean [mm]", ["x", "y", "z"][k.min(2)]),
    }
}

/// Top view of the toolpath coloured by deviation.
fn deviation_top_view(id: &str, data: &ReportData<'_>, plan: &ReportPlan<'_>, range: (f64, f64)) -> String {
    let pts = plan.points;
    let values: Vec<f64> = pts.iter().map(|p| colour_value(p, data.colour, data.metric)).collect();
    let xr = finite_range(pts.iter().map(|p| mm(p.position_part.x))).unwrap_or((0.0, 1.0));
    let yr = finite_range(pts.iter().map(|p| mm(p.position_part.y))).unwrap_or((0.0, 1.0));
    let pad = 0.04 * (xr.1 - xr.0).max(yr.1 - yr.0).max(1.0);
    let spec = AxesSpec {
        title: format!("{}: top view", plan.name),
        x_label: "x part [mm]".into(),
        y_label: "y part [mm]".into(),
        x_range: (xr.0 - pad, xr.1 + pad),
        y_range: (yr.0 - pad, yr.1 + pad),
        equal_aspect: true,
        colour_bar: true,
        tight: false,
    };
    let mut a = Axes::new(id, WIDE.0, WIDE.1, &spec);
    a.begin_plot_area();
    // The whole path (rapids included) as a thin grey line under the coloured cutting points.
    let (lx, ly) = envelope(
        &pts.iter().map(|p| mm(p.position_part.x)).collect::<Vec<_>>(),
        &pts.iter().map(|p| mm(p.position_part.y)).collect::<Vec<_>>(),
    );
    a.line_series(&lx, &ly, &Style::stroke("#b0b0b0", 0.8));
    let tol = mm(data.tolerance);
    let scale = LinearScale::new(range, (0.0, 1.0));
    for i in map_subset(pts, &values) {
        let (x, y) = a.px(mm(pts[i].position_part.x), mm(pts[i].position_part.y));
        let v = mm(values[i]);
        a.svg.circle(x, y, 2.6, &Style::fill(&VIRIDIS.at(scale.map(v)).hex()));
        if out_of_tolerance(data, &pts[i]) {
            // An outline ring around the point: its colour stays readable.
            a.svg.circle(x, y, 4.4, &Style::stroke(TOLERANCE_COLOUR, 1.3));
        }
    }
    failed_point_markers(&mut a, pts, |p| (mm(p.position_part.x), mm(p.position_part.y)));
    a.end_plot_area();
    let marks = if data.colour == DeviationColour::Magnitude { vec![(tol, "tol")] } else { vec![] };
    a.colour_bar(&VIRIDIS, range, &colour_label(data), &marks);
    a.finish("plot deviation-map", &format!("{}: deviation along the toolpath, top view", plan.name))
}

/// Whether a point's deviation (the magnitude the tolerance is checked against) is above the
/// tolerance: the maps ring it, whatever they colour.
fn out_of_tolerance(data: &ReportData<'_>, p: &PointDeviation) -> bool {
    p.cutting && p.status.has_deviation() && p.magnitude(data.metric) > data.tolerance
}

/// Black crosses at points without a deviation (unreachable, out of limits).
fn failed_point_markers(a: &mut Axes, pts: &[PointDeviation], at: impl Fn(&PointDeviation) -> (f64, f64)) {
    let failed: Vec<&PointDeviation> = pts.iter().filter(|p| !p.status.has_deviation()).collect();
    let step = failed.len().div_ceil(MAX_MAP_POINTS).max(1);
    let s = Style::stroke("#000000", 1.2);
    for p in failed.iter().step_by(step) {
        let (x, y) = at(p);
        let (x, y) = a.px(x, y);
        a.svg.line(x - 3.0, y - 3.0, x + 3.0, y + 3.0, &s);
        a.svg.line(x - 3.0, y + 3.0, x + 3.0, y - 3.0, &s);
    }
}

/// Oblique 3-D view of the toolpath coloured by deviation, with a labelled bounding box.
fn deviation_3d_view(id: &str, data: &ReportData<'_>, plan: &ReportPlan<'_>, range: (f64, f64)) -> String {
    let pts = plan.points;
    let values: Vec<f64> = pts.iter().map(|p| colour_value(p, data.colour, data.metric)).collect();
    let (w, h) = WIDE;
    let mut svg = Svg::new(id, w, h);
    svg.rect(0.0, 0.0, w, h, &Style::fill("#ffffff"));
    svg.text(64.0, 19.0, &format!("{}: oblique 3-D view", plan.name), &TextStyle::new(13.0, Anchor::Start).bold());
    let b: Vec<(f64, f64)> = (0..3)
        .map(|k| finite_range(pts.iter().map(|p| mm(p.position_part[k]))).unwrap_or((0.0, 1.0)))
        .map(|(lo, hi)| if hi - lo < 1.0 { (lo - 0.5, hi + 0.5) } else { (lo, hi) })
        .collect();
    let view = Oblique { azimuth: (-58f64).to_radians(), elevation: 28f64.to_radians() };
    let corner = |i: usize| {
        [
            if i & 1 == 0 { b[0].0 } else { b[0].1 },
            if i & 2 == 0 { b[1].0 } else { b[1].1 },
            if i & 4 == 0 { b[2].0 } else { b[2].1 },
        ]
    };
    let proj: Vec<(f64, f64, f64)> = (0..8).map(|i| view.project(corner(i))).collect();
    let (ur, vr) = (
        finite_range(proj.iter().map(|p| p.0)).unwrap_or((0.0, 1.0)),
        finite_range(proj.iter().map(|p| p.1)).unwrap_or((0.0, 1.0)),
    );
    // Fit the projected box into the plot area with equal scale, leaving room for labels.
    let (left, top, pw, ph) = (70.0, 40.0, w - 70.0 - 150.0, h - 40.0 - 60.0);
    let k = (pw / (ur.1 - ur.0).max(1e-9)).min(ph / (vr.1 - vr.0).max(1e-9));
    let (cu, cv) = (0.5 * (ur.0 + ur.1), 0.5 * (vr.0 + vr.1));
    let (cx, cy) = (left + pw / 2.0, top + ph / 2.0);
    let to_px = |p: [f64; 3]| {
        let (u, v, _) = view.project(p);
        (cx + k * (u - cu), cy - k * (v - cv))
    };
    // Box edges; edges touching the corner nearest the viewer are drawn last (solid).
    let nearest = (0..8).max_by(|&i, &j| proj[i].2.total_cmp(&proj[j].2)).unwrap_or(0);
    let farthest = 7 - nearest;
    let mut edges = Vec::new();
    for i in 0..8usize {
        for bit in [1usize, 2, 4] {
            if i & bit == 0 {
                edges.push((i, i | bit));
            }
        }
    }
    for &(i, j) in &edges {
        let (p, q) = (to_px(corner(i)), to_px(corner(j)));
        let hidden = i == farthest || j == farthest;
        let style = if hidden { Style::stroke("#c8c8c8", 1.0).dashed("3 3") } else { Style::stroke("#c8c8c8", 1.0) };
        svg.line(p.0, p.1, q.0, q.1, &style);
    }
    // Ticks along three outer edges of the box (see `axis_base_corner`).
    let axes_info = [(0usize, "x [mm]"), (1, "y [mm]"), (2, "z [mm]")];
    for (axis, name) in axes_info {
        let base = corner(axis_base_corner(axis, &view));
        let (lo, hi) = b[axis];
        let step = nice_step(hi - lo, 4);
        let ticks = nice_ticks(lo, hi, 4);
        let mut p0 = base;
        p0[axis] = lo;
        let mut p1 = base;
        p1[axis] = hi;
        let (a0, a1) = (to_px(p0), to_px(p1));
        svg.line(a0.0, a0.1, a1.0, a1.1, &Style::stroke("#444444", 1.2));
        // Tick direction: away from the box centre on screen.
        let centre = to_px([0.5 * (b[0].0 + b[0].1), 0.5 * (b[1].0 + b[1].1), 0.5 * (b[2].0 + b[2].1)]);
        let mid = ((a0.0 + a1.0) / 2.0, (a0.1 + a1.1) / 2.0);
        let (mut dx, mut dy) = (mid.0 - centre.0, mid.1 - centre.1);
        let n = (dx * dx + dy * dy).sqrt().max(1e-9);
        dx /= n;
        dy /= n;
        let anchor = if dx > 0.3 {
            Anchor::Start
        } else if dx < -0.3 {
            Anchor::End
        } else {
            Anchor::Middle
        };
        for t in &ticks {
            let mut p = base;
            p[axis] = *t;
            let (x, y) = to_px(p);
            svg.line(x, y, x + 5.0 * dx, y + 5.0 * dy, &Style::stroke("#444444", 1.0));
            svg.text(x + 9.0 * dx, y + 9.0 * dy + 4.0, &tick_label(*t, step), &TextStyle::new(10.0, anchor));
        }
        // Axis name beyond the tick labels (the vertical axis: above its top end).
        if axis == 2 {
            svg.text(a1.0, a1.1 - 12.0, name, &TextStyle::new(12.0, Anchor::Middle).bold());
        } else {
            svg.text(mid.0 + 36.0 * dx, mid.1 + 36.0 * dy + 4.0, name, &TextStyle::new(12.0, Anchor::Middle).bold());
        }
    }
    // Points, far first.
    let mut order = map_subset(pts, &values);
    order.sort_by(|&i, &j| {
        let di = view.project([pts[i].position_part.x, pts[i].position_part.y, pts[i].position_part.z]).2;
        let dj = view.project([pts[j].position_part.x, pts[j].position_part.y, pts[j].position_part.z]).2;
        di.total_cmp(&dj).then(i.cmp(&j))
    });
    let scale = LinearScale::new(range, (0.0, 1.0));
    let tol = mm(data.tolerance);
    for i in order {
        let p = pts[i].position_part;
        let (x, y) = to_px([mm(p.x), mm(p.y), mm(p.z)]);
        let v = mm(values[i]);
        svg.circle(x, y, 2.6, &Style::fill(&VIRIDIS.at(scale.map(v)).hex()));
        if out_of_tolerance(data, &pts[i]) {
            svg.circle(x, y, 4.4, &Style::stroke(TOLERANCE_COLOUR, 1.3));
        }
    }
    let marks = if data.colour == DeviationColour::Magnitude { vec![(tol, "tol")] } else { vec![] };
    colour_bar(&mut svg, w - 118.0 + 34.0, 30.0, h - 30.0 - 46.0, &VIRIDIS, range, &colour_label(data), &marks);
    svg.finish("plot deviation-3d", &format!("{}: deviation along the toolpath, oblique 3-D view", plan.name))
}

/// The box corner whose edge along `axis` is drawn with ticks: an outer (silhouette) edge on
/// the lower/front side of the view.
fn axis_base_corner(axis: usize, view: &Oblique) -> usize {
    // For x and y: the edge at z min on the side nearest the viewer in the other horizontal axis;
    // for z: the vertical edge at the left of the screen.
    let (sa, ca) = view.azimuth.sin_cos();
    let near_x = ca > 0.0; // viewer on +x side
    let near_y = sa > 0.0;
    match axis {
        0 => {
            if near_y {
                2
            } else {
                0
            }
        }
        1 => {
            if near_x {
                1
            } else {
                0
            }
        }
        _ => {
            // Leftmost corner on screen among the bottom ones (screen right = (-sa, ca)).
            let x_bit = if -sa > 0.0 { 0 } else { 1 };
            let y_bit = if ca > 0.0 { 0 } else { 2 };
            x_bit | y_bit
        }
    }
}

/// Line plot of a quantity along the path for every plan.
fn along_path_plot(
    id: &str,
    title: &str,
    y_label: &str,
    data: &ReportData<'_>,
    series: &dyn Fn(&ReportPlan<'_>) -> Option<Vec<f64>>,
    tolerance: Option<f64>,
) -> Option<String> {
    let lines: Vec<(usize, Vec<f64>, Vec<f64>)> = data
        .plans
        .iter()
        .enumerate()
        .filter_map(|(i, p)| series(p).map(|ys| (i, path_length(p.points).into_iter().map(mm).collect(), ys)))
        .collect();
    if lines.is_empty() {
        return None;
    }
    let Some(values) = finite_range(lines.iter().flat_map(|l| l.2.iter().copied())) else {
        // Every value N/A (no pose anywhere): say so instead of drawing empty axes.
        return Some(format!(
            "<p class=\"lead no-data\" id=\"{}\">{}: no value to draw (no cutting point has a pose).</p>",
            escape_xml(id),
            escape_xml(title)
        ));
    };
    let all_zero = values.0 == 0.0 && values.1 == 0.0;
    let xr = finite_range(lines.iter().flat_map(|l| l.1.iter().copied())).unwrap_or((0.0, 1.0));
    let yr = finite_range(lines.iter().flat_map(|l| l.2.iter().copied()).chain(tolerance)).unwrap_or((0.0, 1.0));
    let spec = AxesSpec {
        title: title.into(),
        x_label: "path length [mm]".into(),
        y_label: y_label.into(),
        x_range: xr,
        // An all-zero series gets a unit axis (a range of 1e-12 would print 15-digit ticks).
        y_range: if all_zero { (0.0, 1.0) } else { (yr.0.min(0.0), yr.1 * 1.08 + 1e-12) },
        equal_aspect: false,
        colour_bar: false,
        tight: false,
    };
    let mut a = Axes::new(id, WIDE.0, WIDE.1, &spec);
    a.begin_plot_area();
    for (i, xs, ys) in &lines {
        let (ex, ey) = envelope(xs, ys);
        a.line_series(&ex, &ey, &Style::stroke(plan_colour(*i), 1.6).dashed(PLAN_DASHES[*i % PLAN_DASHES.len()]));
    }
    a.end_plot_area();
    if let Some(t) = tolerance {
        a.hline(t, &format!("tolerance {t:.3} mm"), &Style::stroke(TOLERANCE_COLOUR, 1.5).dashed("6 4"));
    }
    if all_zero {
        let (cx, cy) = (a.left + a.width / 2.0, a.top + a.height / 2.0);
        a.svg.text(cx, cy, "all values are 0", &TextStyle::new(12.0, Anchor::Middle));
    }
    let mut svg = a.finish("plot along-path", title);
    if lines.len() > 1 {
        // The legend below the plot, outside the data.
        svg.push_str("<figcaption class=\"legend\">");
        for (i, _, _) in &lines {
            let dash = if PLAN_DASHES[*i % PLAN_DASHES.len()].is_empty() { "solid" } else { "dashed" };
            let _ = write!(
                svg,
                "<span class=\"key\"><span class=\"line\" style=\"border-top:3px {dash} {}\"></span>{}</span>",
                plan_colour(*i),
                escape_xml(&data.plans[*i].name)
            );
        }
        svg.push_str("</figcaption>");
    }
    Some(svg)
}

/// Fill and cross of a map cell whose Eq. 15 value is inflated (deflection component near 0).
const INFLATED_FILL: &str = "#f4f4f4";
const INFLATED_MARK: &str = "#b42318";

/// Whether cell `index` of component `comp` (Eq. 15 only) is inflated.
fn inflated_cell(slice: &StiffnessSlice, comp: usize, index: usize) -> bool {
    comp < 3 && slice.inflated[comp].get(index).copied().unwrap_or(false)
}

/// Heatmap of one stiffness component (K_x, K_y, K_z, principal) on one slice, with the footprints.
fn stiffness_heatmap(id: &str, maps: &StiffnessMaps, slice: &StiffnessSlice, comp: usize, range: (f64, f64)) -> String {
    let (nx, ny) = (maps.x.len(), maps.y.len());
    let dx = if nx > 1 { maps.x[1] - maps.x[0] } else { 0.1 };
    let dy = if ny > 1 { maps.y[1] - maps.y[0] } else { 0.1 };
    let x0 = mm(maps.x.first().copied().unwrap_or(0.0) - dx / 2.0);
    let x1 = mm(maps.x.last().copied().unwrap_or(0.0) + dx / 2.0);
    let y0 = mm(maps.y.first().copied().unwrap_or(0.0) - dy / 2.0);
    let y1 = mm(maps.y.last().copied().unwrap_or(0.0) + dy / 2.0);
    let name = ["K_x", "K_y", "K_z", "K_min"][comp];
    let spec = AxesSpec {
        title: format!(
            "{name} at z = {:.0} mm, tool spin {:.1} deg",
            mm(slice.z),
            crate::outputs::tidy(maps.tool_spin.to_degrees(), 1)
        ),
        x_label: "x table [mm]".into(),
        y_label: "y table [mm]".into(),
        x_range: (x0, x1),
        y_range: (y0, y1),
        equal_aspect: true,
        colour_bar: true,
        tight: true,
    };
    // Height so that the plot area has the grid's aspect (margins of `Axes`: 182 px across, 76 px up).
    let pw = HEAT.0 - 182.0;
    let height = (76.0 + pw * (y1 - y0) / (x1 - x0).max(1e-9)).clamp(200.0, HEAT.1);
    let mut a = Axes::new(id, HEAT.0, height, &spec);
    a.begin_plot_area();
    let scale = LinearScale::new(range, (0.0, 1.0));
    a.svg.begin_crisp();
    for j in 0..ny {
        for i in 0..nx {
            let v = slice.k[comp].get(i + nx * j).copied().unwrap_or(f64::NAN) / 1e3;
            let (px0, py1) = a.px(mm(maps.x[i] - dx / 2.0), mm(maps.y[j] - dy / 2.0));
            let (px1, py0) = a.px(mm(maps.x[i] + dx / 2.0), mm(maps.y[j] + dy / 2.0));
            if inflated_cell(slice, comp, i + nx * j) {
                // Not a stiffness of the arm (d_i ~ 0): crossed out, never the "stiff" colour.
                a.svg.rect(px0, py0, px1 - px0 + 0.4, py1 - py0 + 0.4, &Style::fill(INFLATED_FILL));
                a.svg.line(px0, py0, px1, py1, &Style::stroke(INFLATED_MARK, 1.0));
                a.svg.line(px0, py1, px1, py0, &Style::stroke(INFLATED_MARK, 1.0));
                continue;
            }
            let colour = VIRIDIS.at(if v.is_finite() { scale.map(v) } else { f64::NAN }).hex();
            // A hair wider than the cell so that no background shows between cells.
            a.svg.rect(px0, py0, px1 - px0 + 0.4, py1 - py0 + 0.4, &Style::fill(&colour));
        }
    }
    a.svg.end_group();
    for (k, f) in maps.footprints.iter().enumerate() {
        let pts: Vec<(f64, f64)> = f.outline.iter().map(|p| a.px(mm(p[0]), mm(p[1]))).collect();
        a.svg.polygon(&pts, &Style::stroke("#ffffff", 4.0));
        a.svg.polygon(&pts, &Style::stroke(plan_colour(k), 2.0).dashed(PLAN_DASHES[k % PLAN_DASHES.len()]));
    }
    a.end_plot_area();
    a.colour_bar(&VIRIDIS, range, &format!("{name} [N/mm]"), &[]);
    a.finish("plot stiffness-map", &format!("stiffness map {name} at z = {:.0} mm (table frame)", mm(slice.z)))
}

/// "colour (dashed): plan" for each footprint, for captions.
fn outline_legend(footprints: &[Footprint]) -> String {
    let names = ["blue", "orange dashed", "green", "purple dotted"];
    footprints
        .iter()
        .enumerate()
        .map(|(i, f)| format!("{} {}", names[i % names.len()], escape_xml(&f.plan)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The cell from above: robot base, table, workpiece footprints, dimensions.
fn cell_sketch(id: &str, c: &CellSketch) -> String {
    let mut xs = vec![-0.45, 0.45, c.table_centre[0] - c.table_radius, c.table_centre[0] + c.table_radius];
    let mut ys = vec![-0.45, 0.45, c.table_centre[1] - c.table_radius, c.table_centre[1] + c.table_radius];
    for f in &c.footprints {
        xs.extend(f.outline.iter().map(|p| p[0]));
        ys.extend(f.outline.iter().map(|p| p[1]));
    }
    let xr = finite_range(xs.into_iter().map(mm)).unwrap_or((0.0, 1.0));
    let yr = finite_range(ys.into_iter().map(mm)).unwrap_or((0.0, 1.0));
    let spec = AxesSpec {
        title: format!("Cell from above ({}, robot base frame)", c.robot),
        x_label: "x base [mm]".into(),
        y_label: "y base [mm]".into(),
        x_range: (xr.0 - 150.0, xr.1 + 150.0),
        y_range: (yr.0 - 250.0, yr.1 + 150.0),
        equal_aspect: true,
        colour_bar: false,
        tight: false,
    };
    let mut a = Axes::new(id, WIDE.0, WIDE.1, &spec);
    a.begin_plot_area();
    let k = (a.x.range.1 - a.x.range.0) / (a.x.domain.1 - a.x.domain.0);
    // Robot base: a 0.9 m square plinth with the base axes.
    let (bx0, by0) = a.px(-450.0, 450.0);
    a.svg.rect(bx0, by0, 900.0 * k, 900.0 * k, &Style::stroke("#555555", 1.2).filled("#d9d9d9", 1.0));
    let (ox, oy) = a.px(0.0, 0.0);
    a.svg.circle(ox, oy, 250.0 * k, &Style::stroke("#555555", 1.0).filled("#bdbdbd", 1.0));
    let (axx, _) = a.px(400.0, 0.0);
    let (_, ayy) = a.px(0.0, 400.0);
    a.svg.line(ox, oy, axx, oy, &Style::stroke("#d62728", 2.0));
    a.svg.line(ox, oy, ox, ayy, &Style::stroke("#2ca02c", 2.0));
    a.svg.text(axx + 3.0, oy + 4.0, "x", &TextStyle::new(11.0, Anchor::Start).coloured("#d62728").bold());
    a.svg.text(ox, ayy - 4.0, "y", &TextStyle::new(11.0, Anchor::Middle).coloured("#2ca02c").bold());
    a.svg.text(ox, oy + 250.0 * k + 14.0, &format!("{} base", c.robot), &TextStyle::new(11.0, Anchor::Middle));
    // Table.
    let (tx, ty) = a.px(mm(c.table_centre[0]), mm(c.table_centre[1]));
    a.svg.circle(tx, ty, mm(c.table_radius) * k, &Style::stroke("#7f7f7f", 1.2).filled("#f0e6d2", 1.0));
    a.svg.circle(tx, ty, 3.0, &Style::fill("#7f7f7f"));
    let label = if c.table_radius_nominal {
        format!("rotary table (drawn {:.0} mm dia., nominal)", 2.0 * mm(c.table_radius))
    } else {
        "rotary table".to_string()
    };
    a.svg.text(tx, ty + mm(c.table_radius) * k + 14.0, &label, &TextStyle::new(11.0, Anchor::Middle));
    for (i, f) in c.footprints.iter().enumerate() {
        let pts: Vec<(f64, f64)> = f.outline.iter().map(|p| a.px(mm(p[0]), mm(p[1]))).collect();
        a.svg.polygon(
            &pts,
            &Style::stroke(plan_colour(i), 2.0).dashed(PLAN_DASHES[i % PLAN_DASHES.len()]).filled(plan_colour(i), 0.15),
        );
    }
    // Dimension: base origin to table centre along x, and the table centre's y offset.
    let dim_y = a.y.map(a.y.domain.0) - 22.0;
    let ds = Style::stroke("#333333", 1.0);
    a.svg.line(ox, dim_y, tx, dim_y, &ds);
    for x in [ox, tx] {
        a.svg.line(x, dim_y - 5.0, x, dim_y + 5.0, &ds);
        a.svg.line(x, dim_y, x, dim_y - 1.0, &ds);
    }
    a.svg.text(
        (ox + tx) / 2.0,
        dim_y - 5.0,
        &format!("{:.0} mm", mm(c.table_centre[0])),
        &TextStyle::new(11.0, Anchor::Middle).bold(),
    );
    if c.table_centre[1].abs() > 1e-6 {
        a.svg.line(tx, oy, tx, ty, &ds.clone().dashed("3 2"));
        a.svg.text(
            tx + 4.0,
            (oy + ty) / 2.0,
            &format!("y {:.0} mm", mm(c.table_centre[1])),
            &TextStyle::new(11.0, Anchor::Start),
        );
    }
    a.end_plot_area();
    if !c.footprints.is_empty() {
        let entries: Vec<(&str, &str, &str)> = c
            .footprints
            .iter()
            .enumerate()
            .map(|(i, f)| (plan_colour(i), PLAN_DASHES[i % PLAN_DASHES.len()], f.plan.as_str()))
            .collect();
        a.legend(&entries);
    }
    a.finish("plot cell-sketch", "the cell seen from above")
}

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() { format!("{:.decimals$}", crate::outputs::tidy(v, decimals as i32)) } else { "N/A".into() }
}

/// Background colours of the verdict banner: in tolerance, out of tolerance, infeasible.
pub const VERDICT_COLOURS: [&str; 3] = ["#d8f0dd", "#fbe3c8", "#f8d0d0"];

/// The verdict banner on the report's first screen: headline, coverage, stretches by program
/// line and motion with their causes, actions and the next command.
fn verdict_banner(v: &Verdict) -> String {
    let (class, colour) = if !v.feasible {
        ("verdict infeasible", VERDICT_COLOURS[2])
    } else if v.in_tolerance {
        ("verdict ok", VERDICT_COLOURS[0])
    } else {
        ("verdict out", VERDICT_COLOURS[1])
    };
    let mut h = format!(
        "<div id=\"verdict\" class=\"{class}\" style=\"background:{colour}\">\n<p class=\"headline\">{}</p>\n",
        escape_xml(&v.headline)
    );
    if let Some(c) = &v.coverage {
        let _ = writeln!(h, "<p>{}</p>", escape_xml(c));
    }
    if !v.stretches.is_empty() {
        h.push_str("<ul>\n");
        for s in &v.stretches {
            let worst = if s.worst.is_finite() { format!(", max {:.3} mm", s.worst * 1e3) } else { String::new() };
            let _ = writeln!(
                h,
                "<li>operation {} ({}), lines {}-{}, motions {}-{}: {} points{worst}; {}</li>",
                s.operation + 1,
                escape_xml(&s.operation_name),
                s.lines.0,
                s.lines.1,
                s.motions.0,
                s.motions.1,
                s.points,
                escape_xml(&s.cause.describe())
            );
        }
        if v.more_stretches > 0 {
            let _ = writeln!(h, "<li>... and {} more stretches</li>", v.more_stretches);
        }
        h.push_str("</ul>\n");
    }
    for a in &v.actions {
        let _ = writeln!(h, "<p>Action: {}</p>", escape_xml(a));
    }
    let _ = writeln!(h, "<p>Next: <code>{}</code></p>\n</div>", escape_xml(&v.next_command));
    h
}

/// Improvement in percent (positive = smaller = better).
fn improvement(before: f64, after: f64) -> f64 {
    if before == 0.0 && after == 0.0 {
        0.0 // no change (a count that stays 0)
    } else if !(before.is_finite() && after.is_finite()) || before.abs() < 1e-300 {
        f64::NAN
    } else {
        100.0 * (before - after) / before.abs()
    }
}

/// The comparison table like the published ones: max/mean per axis, points above tolerance,
/// process time; improvement columns against the first plan.
fn comparison_table(data: &ReportData<'_>) -> String {
    type Row = (&'static str, &'static str, usize, fn(&ReportPlan<'_>) -> f64);
    let rows: [Row; 13] = [
        ("points above tolerance", "", 0, |p| p.summary.above_tolerance as f64),
        ("unreachable, out of limits or near a singularity", "", 0, |p| p.summary.infeasible() as f64),
        ("process time", "s", 2, |p| p.process_time.unwrap_or(f64::NAN)),
        ("max period peak |d_x|", "mm", 4, |p| mm(p.summary.base.max_abs.x)),
        ("max period peak |d_y|", "mm", 4, |p| mm(p.summary.base.max_abs.y)),
        ("max period peak |d_z|", "mm", 4, |p| mm(p.summary.base.max_abs.z)),
        ("max period peak |d|", "mm", 4, |p| mm(p.summary.base.max_peak_norm)),
        ("max period mean |d|", "mm", 4, |p| mm(p.summary.base.max_norm)),
        ("mean period mean |d_x|", "mm", 4, |p| mm(p.summary.base.mean_abs.x)),
        ("mean period mean |d_y|", "mm", 4, |p| mm(p.summary.base.mean_abs.y)),
        ("mean period mean |d_z|", "mm", 4, |p| mm(p.summary.base.mean_abs.z)),
        ("mean period mean |d|", "mm", 4, |p| mm(p.summary.base.mean_norm)),
        ("max |SLE|", "mm", 4, |p| mm(p.summary.sle_max_abs)),
    ];
    let mut t = String::from("<table class=\"data\" id=\"table-deviation\">\n<thead><tr><th>robot base frame</th>");
    for (i, p) in data.plans.iter().enumerate() {
        let _ =
            write!(t, "<th><span class=\"swatch\" style=\"background:{}\"></span>{}</th>", plan_colour(i), escape_xml(&p.name));
        if i > 0 {
            t.push_str("<th>improvement %</th>");
        }
    }
    t.push_str("</tr></thead>\n<tbody>\n");
    for (name, unit, dec, f) in rows {
        let label = if unit.is_empty() { name.to_string() } else { format!("{name} [{unit}]") };
        let _ = write!(t, "<tr><th>{}</th>", escape_xml(&label));
        let first = data.plans.first().map(f).unwrap_or(f64::NAN);
        // Statistics over the evaluated points compare only between plans on the same points.
        let over_all_points = matches!(name, "unreachable, out of limits or near a singularity" | "process time");
        for (i, p) in data.plans.iter().enumerate() {
            let v = f(p);
            let _ = write!(t, "<td>{}</td>", num(v, dec));
            if i > 0 {
                let comparable = over_all_points || data.plans.first().is_some_and(|q| same_points(&q.summary, &p.summary));
                let imp = if comparable { improvement(first, v) } else { f64::NAN };
                let class = if imp > 0.05 {
                    "better"
                } else if imp < -0.05 {
                    "worse"
                } else {
                    ""
                };
                let _ = write!(t, "<td class=\"{class}\">{}</td>", num(imp, 1));
            }
        }
        t.push_str("</tr>\n");
    }
    t.push_str("</tbody></table>\n");
    t
}

/// The dynamic run's peaks and means beside the quasi-static ones (one definition per row).
fn dynamic_table(d: &DynamicTable) -> String {
    type Row = (&'static str, usize, fn(&DeviationSummary) -> f64);
    let rows: [Row; 7] = [
        ("max period peak |d| [mm]", 4, |s| mm(s.base.max_peak_norm)),
        ("max period peak |d_x| [mm]", 4, |s| mm(s.base.max_abs.x)),
        ("max period peak |d_y| [mm]", 4, |s| mm(s.base.max_abs.y)),
        ("max period peak |d_z| [mm]", 4, |s| mm(s.base.max_abs.z)),
        ("max period mean |d| [mm]", 4, |s| mm(s.base.max_norm)),
        ("mean period mean |d| [mm]", 4, |s| mm(s.base.mean_norm)),
        ("points above tolerance", 0, |s| s.above_tolerance as f64),
    ];
    let mut t = format!(
        "<table class=\"data\" id=\"table-dynamic\">\n<thead><tr><th>robot base frame</th><th>quasi-static (peaks: upper bound)</th><th>dynamic ({})</th></tr></thead>\n<tbody>\n",
        escape_xml(&d.mode)
    );
    for (name, dec, f) in rows {
        let _ =
            writeln!(t, "<tr><th>{name}</th><td>{}</td><td>{}</td></tr>", num(f(&d.quasi_static), dec), num(f(&d.dynamic), dec));
    }
    t.push_str("</tbody></table>\n");
    t
}

/// The optimize sections: the schedules tried (table and chart of points out of tolerance vs
/// cycle time), the remedies where feed alone cannot help, the compensation and the files to
/// load. Empty for a simulation.
fn schedule_section(data: &ReportData<'_>) -> String {
    let mut h = String::new();
    if !data.schedule_trials.is_empty() {
        h.push_str("<h2 id=\"trade-off\">Feed schedules tried: points out of tolerance vs cycle time</h2>\n");
        h.push_str("<table class=\"data\" id=\"table-trade-off\">\n<thead><tr><th>schedule</th><th>cycle-time bound</th><th>points above tolerance</th><th>feed-move time [s]</th></tr></thead>\n<tbody>\n");
        for t in &data.schedule_trials {
            let name = if t.chosen { format!("{} (chosen)", t.name) } else { t.name.clone() };
            let _ = writeln!(
                h,
                "<tr><th>{}</th><td>{}</td><td>{}</td><td>{}</td></tr>",
                escape_xml(&name),
                escape_xml(&crate::outputs::text::cycle_bound_text(t.max_cycle_time_ratio)),
                t.above_tolerance,
                num(t.process_time, 2)
            );
        }
        h.push_str("</tbody></table>\n");
        let _ =
            writeln!(h, "<div class=\"grid\">\n<figure>{}</figure>\n</div>", trade_off_plot("trade-off", &data.schedule_trials));
    }
    if !data.remedies.is_empty() {
        h.push_str("<h2 id=\"remedies\">Where feed alone cannot reach the tolerance</h2>\n<p class=\"lead\">Each remedy re-simulated by the model.</p>\n");
        h.push_str("<table class=\"data\" id=\"table-remedies\">\n<thead><tr><th>remedy</th><th>points above tolerance</th><th>feed-move time [s]</th><th>how</th></tr></thead>\n<tbody>\n");
        for r in &data.remedies {
            let _ = writeln!(
                h,
                "<tr><th>{}</th><td>{}</td><td>{}</td><td class=\"text\">{}</td></tr>",
                escape_xml(&r.action),
                r.above_tolerance,
                num(r.process_time, 2),
                escape_xml(&r.detail)
            );
        }
        h.push_str("</tbody></table>\n");
    }
    if data.compensation.is_some() || !data.files_to_load.is_empty() {
        h.push_str("<h2 id=\"files\">Compensation and the files to load</h2>\n");
        match &data.compensation {
            Some(c) => {
                let _ = writeln!(h, "<p class=\"lead\" id=\"compensation\">Deflection compensation: {}.</p>", escape_xml(c));
            }
            None => h.push_str("<p class=\"lead\" id=\"compensation\">Deflection compensation: not computed ([optimize] compensate = false).</p>\n"),
        }
        if !data.files_to_load.is_empty() {
            h.push_str(
                "<table class=\"data\" id=\"table-files\">\n<thead><tr><th>file</th><th>what for</th></tr></thead>\n<tbody>\n",
            );
            for (f, what) in &data.files_to_load {
                let _ = writeln!(h, "<tr><th>{}</th><td class=\"text\">{}</td></tr>", escape_xml(f), escape_xml(what));
            }
            h.push_str("</tbody></table>\n");
        }
    }
    h
}

/// Points out of tolerance against the feed-move time of each schedule tried; the chosen one is
/// ringed.
fn trade_off_plot(id: &str, trials: &[ScheduleTrial]) -> String {
    let xr = finite_range(trials.iter().map(|t| t.process_time)).unwrap_or((0.0, 1.0));
    let yr = finite_range(trials.iter().map(|t| t.above_tolerance as f64)).unwrap_or((0.0, 1.0));
    let pad = 0.05 * (xr.1 - xr.0).max(1e-3 * xr.1.abs()).max(1e-9);
    let spec = AxesSpec {
        title: "Points above tolerance vs feed-move time".into(),
        x_label: "feed-move time [s]".into(),
        y_label: "points above tolerance".into(),
        x_range: (xr.0 - pad, xr.1 + pad),
        y_range: (0.0, (yr.1 * 1.1).max(1.0)),
        equal_aspect: false,
        colour_bar: false,
        tight: false,
    };
    let mut a = Axes::new(id, WIDE.0, WIDE.1, &spec);
    a.begin_plot_area();
    let xs: Vec<f64> = trials.iter().filter(|t| !t.max_cycle_time_ratio.is_nan()).map(|t| t.process_time).collect();
    let ys: Vec<f64> = trials.iter().filter(|t| !t.max_cycle_time_ratio.is_nan()).map(|t| t.above_tolerance as f64).collect();
    a.line_series(&xs, &ys, &Style::stroke(plan_colour(2), 1.4));
    for t in trials {
        let (x, y) = a.px(t.process_time, t.above_tolerance as f64);
        let colour = if t.max_cycle_time_ratio.is_nan() { plan_colour(0) } else { plan_colour(2) };
        a.svg.circle(x, y, 4.0, &Style::fill(colour));
        if t.chosen {
            a.svg.circle(x, y, 7.5, &Style::stroke("#000000", 1.5));
        }
        let label = crate::outputs::text::cycle_bound_text(t.max_cycle_time_ratio);
        a.svg.text(x + 8.0, y - 6.0, &label, &TextStyle::new(11.0, Anchor::Start));
    }
    a.end_plot_area();
    a.finish("plot trade-off", "Points above tolerance vs feed-move time of the schedules tried")
}

/// Point counts by status per plan.
fn status_table(data: &ReportData<'_>) -> String {
    let mut t = String::from("<table class=\"data\" id=\"table-points\">\n<thead><tr><th>points</th>");
    for p in &data.plans {
        let _ = write!(t, "<th>{}</th>", escape_xml(&p.name));
    }
    t.push_str("</tr></thead>\n<tbody>\n");
    type CountRow = (&'static str, fn(&DeviationSummary) -> usize);
    let rows: [CountRow; 8] = [
        ("toolpath points", |s| s.points),
        ("cutting points", |s| s.cutting_points),
        ("ok", |s| s.ok),
        ("near a singularity", |s| s.near_singularity),
        ("out of joint limits", |s| s.out_of_limits),
        ("unreachable", |s| s.unreachable),
        ("cutting points left out (no pose)", |s| s.left_out()),
        ("above tolerance", |s| s.above_tolerance),
    ];
    for (name, f) in rows {
        let _ = write!(t, "<tr><th>{name}</th>");
        for p in &data.plans {
            let n = f(&p.summary);
            let warn = n > 0
                && matches!(
                    name,
                    "out of joint limits"
                        | "unreachable"
                        | "above tolerance"
                        | "near a singularity"
                        | "cutting points left out (no pose)"
                );
            let _ = write!(t, "<td{}>{n}</td>", if warn { " class=\"worse\"" } else { "" });
        }
        t.push_str("</tr>\n");
    }
    t.push_str("<tr><th>setup</th>");
    for p in &data.plans {
        let _ = write!(t, "<td class=\"text\">{}</td>", escape_xml(&p.setup));
    }
    t.push_str("</tr>\n</tbody></table>\n");
    t
}

fn modal_table(m: &ModalTable) -> String {
    let mut t = format!(
        "<p>{}</p>\n<table class=\"data\" id=\"table-modes\">\n<thead><tr><th>mode</th><th>frequency [Hz]</th><th>damping ratio [%]</th><th>description</th></tr></thead>\n<tbody>\n",
        escape_xml(&m.pose)
    );
    for (i, r) in m.modes.iter().enumerate() {
        let _ = writeln!(
            t,
            "<tr><th>{}</th><td>{}</td><td>{}</td><td class=\"text\">{}</td></tr>",
            i + 1,
            num(r.frequency_hz, 2),
            r.damping_ratio.map_or("&#8211;".to_string(), |z| num(z * 100.0, 2)),
            escape_xml(&r.description)
        );
    }
    t.push_str("</tbody></table>\n");
    t
}

const CSS: &str = "body{font-family:sans-serif;margin:0;padding:16px 24px;color:#222;background:#fff;max-width:1216px}\
h1{font-size:22px;margin:4px 0 8px}h2{font-size:17px;margin:26px 0 8px;border-bottom:1px solid #ccc;padding-bottom:3px}\
p.lead{margin:4px 0 10px;color:#444}.grid{display:grid;grid-template-columns:repeat(auto-fit,minmax(min(100%,420px),580px));gap:16px 24px}\
.grid3{display:grid;grid-template-columns:repeat(3,minmax(0,386px));gap:12px 13px}figure{margin:0;min-width:0}\
figcaption{font-size:12px;color:#555;margin-top:2px}svg.plot{display:block;border:1px solid #e2e2e2;max-width:100%;height:auto}\
figcaption.legend .key{display:inline-block;margin-right:14px}figcaption.legend .line{display:inline-block;width:22px;margin:0 5px 3px 0;vertical-align:middle}\
table.data{border-collapse:collapse;font-size:13px;margin:6px 0 10px}table.data th,table.data td{border:1px solid #ccc;padding:3px 8px}\
table.data td{text-align:right;font-variant-numeric:tabular-nums}table.data td.text{text-align:left}table.data thead th{background:#f0f0f0}\
table.data tbody th{text-align:left;font-weight:normal;background:#fafafa}td.better{color:#1a7f37}td.worse{color:#b42318;font-weight:bold}\
.swatch{display:inline-block;width:10px;height:10px;margin-right:5px;border-radius:2px}\
ul.warnings li{color:#8a4b00;white-space:pre-wrap}ul.notes li{color:#555}table.info th{text-align:left;padding-right:12px;font-weight:normal;color:#555}\
table.info{font-size:13px}div.verdict{border-radius:6px;padding:8px 14px;margin:10px 0 6px;font-size:14px}\
div.verdict p{margin:4px 0}div.verdict p.headline{font-weight:bold;font-size:16px}div.verdict ul{margin:4px 0 4px 18px;padding:0}";

/// Renders the report as one HTML document.
pub fn render_html(data: &ReportData<'_>) -> String {
    let mut h = String::with_capacity(1 << 20);
    h.push_str("<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n");
    h.push_str("<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'; img-src data:\"/>\n");
    let _ = writeln!(h, "<title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>", escape_xml(&data.title));
    let _ = writeln!(h, "<h1>{}</h1>", escape_xml(&data.title));
    let tol = mm(data.tolerance);
    let metric = match data.metric {
        ToleranceMetric::PeriodMean => "period-mean deviation magnitude",
        ToleranceMetric::PeriodPeak => "per-tooth-period peak deviation magnitude",
    };
    let _ = writeln!(
        h,
        "<p class=\"lead\">Tolerance {tol:.3} mm on the {metric}. Red ring: points above the tolerance; crosses: points without a pose (unreachable or out of joint limits).</p>"
    );
    h.push_str("<table class=\"info\">\n");
    for (k, v) in &data.run_info {
        let _ = writeln!(h, "<tr><th>{}</th><td>{}</td></tr>", escape_xml(k), escape_xml(v));
    }
    h.push_str("</table>\n");
    if let Some(v) = &data.verdict {
        h.push_str(&verdict_banner(v));
    }

    if !data.warnings.is_empty() {
        h.push_str("<h2 id=\"warnings\">Warnings</h2>\n<ul class=\"warnings\">\n");
        for w in &data.warnings {
            let _ = writeln!(h, "<li>{}</li>", escape_xml(w));
        }
        h.push_str("</ul>\n");
    }

    h.push_str("<h2 id=\"tables\">Deviation, points and process time</h2>\n");
    h.push_str(&comparison_table(data));
    h.push_str(&status_table(data));
    for p in &data.plans {
        if let Some(c) = coverage_note(&p.summary) {
            let _ = writeln!(h, "<p class=\"lead coverage\">{}: {}.</p>", escape_xml(&p.name), escape_xml(&c));
        }
    }
    h.push_str("<p class=\"lead\">Period peak: the largest deviation over the tooth period (quasi-static: an upper bound), per axis and as a magnitude; period mean: the tooth-period mean (what the arm follows); max: over the cutting points, mean: averaged over them. Improvement against the first column.</p>\n");
    if let Some(d) = &data.dynamic {
        h.push_str("<h2 id=\"dynamic\">Dynamic model beside the quasi-static bound</h2>\n");
        h.push_str(&dynamic_table(d));
    }

    if !data.plans.is_empty() {
        h.push_str("<h2 id=\"deviation-maps\">Deviation along the toolpath</h2>\n");
        for note in data.plans.iter().filter_map(|p| map_thinning_note(data, p)) {
            let _ = writeln!(h, "<p class=\"lead thinned\">{}</p>", escape_xml(&note));
        }
        h.push_str("<div class=\"grid\">\n");
        let range = colour_range(data);
        for (i, p) in data.plans.iter().enumerate() {
            let _ = writeln!(h, "<figure>{}</figure>", deviation_top_view(&format!("map-top-{i}"), data, p, range));
            let _ = writeln!(h, "<figure>{}</figure>", deviation_3d_view(&format!("map-3d-{i}"), data, p, range));
        }
        h.push_str("</div>\n");
    }

    h.push_str("<h2 id=\"along-path\">Force, deviation and feed along the path</h2>\n");
    for note in data.plans.iter().filter_map(line_thinning_note) {
        let _ = writeln!(h, "<p class=\"lead thinned\">{}</p>", escape_xml(&note));
    }
    h.push_str("<div class=\"grid\">\n");
    let metric = data.metric;
    let dev_label = match metric {
        ToleranceMetric::PeriodMean => "|d| period mean [mm]",
        ToleranceMetric::PeriodPeak => "|d| period peak [mm]",
    };
    let deviation = move |p: &ReportPlan<'_>| {
        // Gaps, not zeros, where no deviation was computed (no pose).
        Some(
            p.points
                .iter()
                .map(|d| if d.cutting && d.status.has_deviation() { mm(d.magnitude(metric)) } else { f64::NAN })
                .collect(),
        )
    };
    if let Some(s) =
        along_path_plot("path-deviation", "Deviation magnitude along the path", dev_label, data, &deviation, Some(tol))
    {
        let _ = writeln!(h, "<figure>{s}</figure>");
    }
    let force =
        |p: &ReportPlan<'_>| Some(p.points.iter().map(|d| if d.cutting { d.force_base.mean.norm() } else { f64::NAN }).collect());
    if let Some(s) =
        along_path_plot("path-force", "Cutting force along the path (tooth-period mean)", "|F| [N]", data, &force, None)
    {
        let _ = writeln!(h, "<figure>{s}</figure>");
    }
    let feed = |p: &ReportPlan<'_>| {
        p.feed.map(|f| f.iter().zip(p.points).map(|(v, d)| if d.cutting { v * 60e3 } else { f64::NAN }).collect())
    };
    if let Some(s) = along_path_plot("path-feed", "Feed rate along the path", "feed [mm/min]", data, &feed, None) {
        let _ = writeln!(h, "<figure>{s}</figure>");
    }
    h.push_str("</div>\n");

    if let Some(m) = &data.stiffness {
        let any_pose = m.slices.iter().any(|s| s.k.iter().any(|c| c.iter().any(|v| v.is_finite())));
        if !any_pose && !m.slices.is_empty() {
            h.push_str("<h2 id=\"stiffness\">Stiffness maps (Eq. 15) with the workpiece footprint</h2>\n<p class=\"lead no-data\" id=\"stiffness-none\">No cell of the map has a pose: the robot reaches no point of the table at these heights, so there is no stiffness to draw.</p>\n");
        } else if !m.slices.is_empty() && !m.x.is_empty() && !m.y.is_empty() {
            let _ = writeln!(
                h,
                "<h2 id=\"stiffness\">Stiffness maps (Eq. 15) with the workpiece footprint</h2>\n<p class=\"lead\">{} Grey cells: no pose. Colours span the 5th to 95th percentile. Outlines: {}.</p>\n<div class=\"grid3\">",
                escape_xml(&m.note),
                outline_legend(&m.footprints)
            );
            for comp in 0..4 {
                if comp == 3 {
                    h.push_str("</div>\n<h3 id=\"principal-stiffness\">Principal (minimum eigen-) stiffness: the weakest direction</h3>\n<div class=\"grid3\">");
                }
                // Inflated cells are left out of the colour range (they are crossed out).
                let values = m.slices.iter().flat_map(|s| {
                    s.k[comp].iter().enumerate().filter(move |(n, _)| !inflated_cell(s, comp, *n)).map(|(_, v)| v / 1e3)
                });
                let range = robust_range(values).unwrap_or((0.0, 1.0));
                for (si, s) in m.slices.iter().enumerate() {
                    let _ = write!(h, "<figure style=\"grid-column:{};grid-row:{}\">", comp % 3 + 1, si + 1);
                    h.push_str(&stiffness_heatmap(&format!("stiffness-{si}-{comp}"), m, s, comp, range));
                    h.push_str("</figure>\n");
                }
            }
            h.push_str("</div>\n");
        }
    }

    h.push_str(&schedule_section(data));

    if let Some(c) = &data.cell {
        let _ = writeln!(
            h,
            "<h2 id=\"cell\">The cell</h2>\n<div class=\"grid\">\n<figure>{}</figure>\n</div>",
            cell_sketch("cell-sketch", c)
        );
    }

    h.push_str("<h2 id=\"modes\">Natural frequencies</h2>\n");
    match &data.modal {
        Some(m) => h.push_str(&modal_table(m)),
        None => h.push_str("<p class=\"lead\">Not computed in this run.</p>\n"),
    }

    if !data.notes.is_empty() {
        h.push_str("<h2 id=\"notes\">Notes</h2>\n<ul class=\"notes\">\n");
        for n in &data.notes {
            let _ = writeln!(h, "<li>{}</li>", escape_xml(n));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

/// Renders and writes the report at `path` (atomically).
pub fn write_html_report(path: &Path, data: &ReportData<'_>) -> Result<(), OutputError> {
    write_atomic_bytes(path, render_html(data).as_bytes()).map_err(|e| OutputError::io(path, e))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use robomach::deviation::{PeriodStats, PointStatus};

    fn point(i: usize, x: f64, y: f64, d: f64, status: PointStatus) -> PointDeviation {
        let v = Vector3::new(d, 0.0, 0.0);
        PointDeviation {
            index: i,
            operation: 0,
            motion: 0,
            line: 1,
            cutting: true,
            position_part: Vector3::new(x, y, 0.01),
            position_base: Vector3::new(1.9 + x, y, 0.66),
            status,
            q: Default::default(),
            configuration: Default::default(),
            singularity: Default::default(),
            force_base: PeriodStats { mean: Vector3::new(10.0, 20.0, 5.0), peak: Vector3::new(12.0, 25.0, 6.0) },
            deviation_base: PeriodStats { mean: v, peak: v * 1.5 },
            deviation_part: PeriodStats { mean: v, peak: v * 1.5 },
            peak_norm: d * 1.5,
            surface_location_error: d,
            wall_normal_mean: d,
        }
    }

    fn sample() -> Vec<PointDeviation> {
        (0..200)
            .map(|i| {
                let t = i as f64 / 200.0 * std::f64::consts::TAU;
                let status = if i == 7 { PointStatus::Unreachable } else { PointStatus::Ok };
                point(i, 0.05 * t.cos(), 0.03 * t.sin(), 1e-4 * (1.0 + t.sin()), status)
            })
            .collect()
    }

    #[test]
    fn report_is_well_formed_self_contained_and_complete() {
        let before = sample();
        let after: Vec<PointDeviation> = sample()
            .into_iter()
            .map(|mut p| {
                p.deviation_base.mean *= 0.5;
                p
            })
            .collect();
        let feed = vec![0.03; 200];
        let summary = DeviationSummary { points: 200, cutting_points: 200, above_tolerance: 42, ..Default::default() };
        let maps = StiffnessMaps {
            x: vec![-0.1, 0.0, 0.1],
            y: vec![-0.1, 0.1],
            slices: vec![StiffnessSlice {
                z: 0.0,
                k: [vec![1e6, 2e6, f64::NAN, 1e6, 1e6, 3e6], vec![5e5; 6], vec![8e5; 6], vec![4e5; 6]],
                inflated: [vec![false, false, false, false, false, true], vec![false; 6], vec![false; 6]],
            }],
            footprints: vec![Footprint { plan: "a".into(), outline: vec![[-0.05, -0.03], [0.05, -0.03], [0.05, 0.03]] }],
            note: "note".into(),
            tool_spin: 0.0,
        };
        let data = ReportData {
            title: "Part <A> & \"B\"".into(),
            run_info: vec![("robot".into(), "GP225".into())],
            tolerance: 1.5e-4,
            plans: vec![
                ReportPlan {
                    name: "initial".into(),
                    points: &before,
                    feed: Some(&feed),
                    summary,
                    process_time: Some(10.0),
                    setup: "x 0".into(),
                },
                ReportPlan {
                    name: "after".into(),
                    points: &after,
                    feed: Some(&feed),
                    summary: DeviationSummary { above_tolerance: 21, ..summary },
                    process_time: Some(12.5),
                    setup: "x 1".into(),
                },
            ],
            stiffness: Some(maps),
            cell: Some(CellSketch {
                robot: "GP225".into(),
                table_centre: [1.9, 0.0],
                table_radius: 0.5,
                table_radius_nominal: true,
                footprints: vec![],
            }),
            modal: Some(ModalTable {
                pose: "home pose".into(),
                modes: vec![ModeRow { frequency_hz: 12.345, damping_ratio: Some(0.02), description: "axis 1".into() }],
            }),
            warnings: vec!["1 points unreachable".into()],
            ..Default::default()
        };
        let html = render_html(&data);
        assert_eq!(html, render_html(&data), "deterministic");
        // Polyglot: the whole document parses as XML.
        let opts = roxmltree::ParsingOptions { allow_dtd: true, ..Default::default() };
        let doc = roxmltree::Document::parse_with_options(&html, opts).unwrap();
        let ids: Vec<&str> = doc.descendants().filter(|n| n.has_tag_name("svg")).filter_map(|n| n.attribute("id")).collect();
        for id in [
            "map-top-0",
            "map-3d-0",
            "map-top-1",
            "map-3d-1",
            "path-deviation",
            "path-force",
            "path-feed",
            "stiffness-0-0",
            "stiffness-0-1",
            "stiffness-0-2",
            "stiffness-0-3",
            "cell-sketch",
        ] {
            assert!(ids.contains(&id), "{id} in {ids:?}");
        }
        assert_eq!(doc.descendants().find(|n| n.has_tag_name("h1")).unwrap().text(), Some("Part <A> & \"B\""));
        assert!(!html.contains("<script") && !html.contains("http://www.w3.org/2000/svg\"/>"));
        let external = html.matches("http").count();
        assert_eq!(
            external,
            html.matches("http://www.w3.org/").count() + html.matches("http-equiv").count(),
            "only namespace URIs"
        );
        // Tables: above tolerance 42 -> 21 is a 50 % improvement; process time 10 -> 12.5 is -25 %.
        let table = doc.descendants().find(|n| n.attribute("id") == Some("table-deviation")).unwrap();
        let rows: Vec<Vec<String>> = table
            .descendants()
            .filter(|n| n.has_tag_name("tr"))
            .map(|r| {
                r.children()
                    .filter(|c| c.is_element())
                    .map(|c| c.descendants().filter(|t| t.is_text()).filter_map(|t| t.text()).collect::<String>())
                    .collect()
            })
            .collect();
        assert_eq!(rows[1], vec!["points above tolerance", "42", "21", "50.0"]);
        assert_eq!(rows[2], vec!["unreachable, out of limits or near a singularity", "0", "0", "0.0"]);
        assert_eq!(rows[3], vec!["process time [s]", "10.00", "12.50", "-25.0"]);
        let modes = doc.descendants().find(|n| n.attribute("id") == Some("table-modes")).unwrap();
        assert!(modes.descendants().any(|n| n.text() == Some("12.35")) && modes.descendants().any(|n| n.text() == Some("2.00")));
        // The unreachable point is marked, the tolerance shows on the colour bar and as a line.
        assert!(html.contains("tolerance 0.150 mm") && html.contains(">tol</text>"));
        // The NaN stiffness cell is drawn in the no-data grey.
        assert!(html.contains(&crate::outputs::svg_plot::NO_DATA.hex()));
        // The inflated K_x cell is crossed out (two lines in the mark colour) in the K_x map only,
        // and the principal map follows under its own heading.
        let kx = doc.descendants().find(|n| n.attribute("id") == Some("stiffness-0-0")).unwrap();
        let marks = |n: roxmltree::Node| {
            n.descendants().filter(|c| c.has_tag_name("line") && c.attribute("stroke") == Some(INFLATED_MARK)).count()
        };
        assert_eq!(marks(kx), 2);
        let ky = doc.descendants().find(|n| n.attribute("id") == Some("stiffness-0-1")).unwrap();
        assert_eq!(marks(ky), 0);
        assert!(html.contains("id=\"principal-stiffness\""));
    }

    /// A plan of `points` with a nominal summary.
    fn plan<'a>(name: &str, points: &'a [PointDeviation]) -> ReportPlan<'a> {
        ReportPlan {
            name: name.into(),
            points,
            feed: None,
            summary: DeviationSummary { points: 200, cutting_points: 200, ..Default::default() },
            process_time: Some(1.0),
            setup: String::new(),
        }
    }

    /// Displays that do not mislead: points above the tolerance get a ring (their own colour
    /// stays inside it), an all-N/A plan gets a sentence instead of empty axes and no NaN
    /// reaches the page, the legend of the along-path plots sits outside the plot, and the
    /// plots shrink to a 900 px window.
    #[test]
    fn out_of_tolerance_rings_all_na_series_and_legends() {
        let pts = sample();
        let data = ReportData { tolerance: 1.5e-4, plans: vec![plan("a", &pts), plan("b", &pts)], ..Default::default() };
        let html = render_html(&data);
        let above = pts.iter().filter(|p| p.status.has_deviation() && p.deviation_base.mean.norm() > 1.5e-4).count();
        assert!(above > 0);
        let ring = format!("fill=\"none\" stroke=\"{TOLERANCE_COLOUR}\"");
        // Each plan: a ring per point above the tolerance in the top and the 3-D view.
        let rings = html.split("<circle").skip(1).filter(|c| c.split("/>").next().is_some_and(|e| e.contains(&ring))).count();
        assert_eq!(rings, 2 * 2 * above, "rings, not filled halos");
        assert!(html.contains("<figcaption class=\"legend\">"), "legend outside the plot");
        assert!(html.contains("minmax(min(100%,420px),580px)") && html.contains("max-width:100%;height:auto"));
        // Every point without a pose: no line to draw, said in words.
        let none: Vec<PointDeviation> = sample()
            .into_iter()
            .map(|mut p| {
                p.status = PointStatus::Unreachable;
                p
            })
            .collect();
        let data = ReportData { tolerance: 1.5e-4, plans: vec![plan("n/a", &none)], ..Default::default() };
        let html = render_html(&data);
        assert!(html.contains("id=\"path-deviation\">Deviation magnitude along the path: no value to draw"), "all N/A");
        assert!(!html.contains("NaN"), "no NaN on the page");
        // An all-zero series: said in words, on a unit axis with short tick labels.
        let zeros = |p: &ReportPlan<'_>| Some(vec![0.0; p.points.len()]);
        let data = ReportData { tolerance: 1.5e-4, plans: vec![plan("zero", &pts)], ..Default::default() };
        let svg = along_path_plot("zero", "Zero", "|F| [N]", &data, &zeros, None).unwrap();
        assert!(svg.contains("all values are 0"));
        let labels: Vec<&str> = svg.split("</text>").filter_map(|t| t.rsplit('>').next()).collect();
        assert!(labels.iter().all(|l| l.len() <= 20), "short labels: {labels:?}");
        assert!(labels.iter().any(|l| l.trim() == "1" || l.trim() == "1.0"), "a unit axis: {labels:?}");
    }

    #[test]
    fn large_toolpaths_are_thinned_keeping_the_worst_points() {
        let n = 3 * MAX_MAP_POINTS + 5;
        let pts: Vec<PointDeviation> =
            (0..n).map(|i| point(i, i as f64 * 1e-4, 0.0, if i == 1234 { 1.0 } else { 1e-5 }, PointStatus::Ok)).collect();
        let values: Vec<f64> = pts.iter().map(|p| p.deviation_base.mean.norm()).collect();
        let keep = map_subset(&pts, &values);
        assert!(keep.len() <= MAX_MAP_POINTS && keep.len() > MAX_MAP_POINTS / 2);
        assert!(keep.contains(&1234), "the largest deviation survives");
        let xs: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let (ex, ey) = envelope(&xs, &values);
        assert!(ex.len() <= 2 * MAX_LINE_BUCKETS + 2);
        assert!(ey.contains(&1.0), "the peak survives the envelope");
        // The report says what it left out, with the counts; a small path gets no such note.
        let data = ReportData { tolerance: 1.5e-4, plans: vec![plan("big", &pts)], ..Default::default() };
        let html = render_html(&data);
        let b = n.div_ceil(MAX_MAP_POINTS);
        let note = format!(
            "big: the maps draw {} of the {n} coloured cutting points (the largest deviation of every {b} consecutive ones)",
            keep.len()
        );
        assert!(html.contains(&note), "map thinning said");
        let lb = n.div_ceil(MAX_LINE_BUCKETS);
        assert!(html.contains(&format!(
            "big: the lines along the path draw the smallest and the largest value of every {lb} consecutive points of the {n}"
        )));
        let few = sample();
        let small = render_html(&ReportData { tolerance: 1.5e-4, plans: vec![plan("small", &few)], ..Default::default() });
        assert!(!small.contains("class=\"lead thinned\""), "every point drawn: no note");
    }
}
