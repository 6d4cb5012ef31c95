//! Deviation outputs: the results workbook (sheets "Summary" and "Points"), the per-point CSV
//! and the summary CSV. All files are written atomically.
//!
//! Units in the files: millimetres for positions and deviations, degrees for joint angles and
//! the angular singularity distances, newtons for forces. "Maximum"/"peak" values are
//! quasi-static per-tooth-period peaks: an upper bound of the real peak (the dynamic model gives
//! real peaks). Points whose status has no deviation (out of limits, unreachable) get empty
//! cells / fields for the deviations, never zeros or NaN; the same holds for any non-finite
//! value (a blank cell keeps the workbook charts free of fake zeros). A summary statistic with no
//! point to take it over (all unreachable) is "N/A" in the summary sheet and an empty CSV field,
//! and the summary says which points the statistics leave out (`evaluated`, `left_out`).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use robomach::deviation::{AxisSummary, DeviationSummary, PointDeviation, PointStatus};
use rust_xlsxwriter::{Format, FormatAlign, Workbook, Worksheet, XlsxError};

use crate::inputs::excel_interchange::MAX_DATA_ROWS;
pub use crate::outputs::atomic_write::{OutputCause, OutputError};
use crate::outputs::atomic_write::{save_workbook_atomic, write_atomic};
use crate::outputs::fixed_decimal::push_fixed;
use crate::outputs::{FILE_DECIMALS, one_based, tidy};

/// Name of the summary sheet.
pub const SUMMARY_SHEET: &str = "Summary";
/// Name of the per-point sheet.
pub const POINTS_SHEET: &str = "Points";

/// The label printed with every "Maximum" value.
pub const QUASI_STATIC_NOTE: &str = "\"Maximum\" and \"peak\" values are quasi-static per-tooth-period \
peaks: an upper bound of the real peak (the dynamic model gives real peaks). \"Mean\" values are \
tooth-period means.";

/// Zip compression level of the deviation workbook. Level 2 instead of the default 6: for
/// 100,000 points saving takes about 0.4 s instead of 2.6 s for a file about 20 % larger.
const ZIP_COMPRESSION_LEVEL: u8 = 2;

/// Description of a run, printed on the summary sheet.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunInfo {
    /// Title of the run.
    pub title: String,
    /// Robot model name.
    pub robot: String,
    /// Tool description.
    pub tool: String,
    /// Workpiece material.
    pub material: String,
    /// Job file the run came from.
    pub job_file: Option<String>,
    /// Free notes, e.g. labels of estimated parameters.
    pub notes: Vec<String>,
    /// Deviation tolerance [m].
    pub tolerance: f64,
}

// ---------------------------------------------------------------------------------------------
// Point columns (shared by the "Points" sheet and the CSV)
// ---------------------------------------------------------------------------------------------

/// How a column's numbers are shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Unsigned integer.
    Int,
    /// TRUE/FALSE.
    Bool,
    /// Text.
    Text,
    /// Millimetres.
    Mm,
    /// Degrees.
    Deg,
    /// Newtons.
    Newton,
}

/// Header and kind of every "Points" column, in order.
const POINT_COLUMNS: [(&str, Kind); 45] = [
    ("index", Kind::Int),
    ("operation", Kind::Int),
    ("motion", Kind::Int),
    ("line", Kind::Int),
    ("cutting", Kind::Bool),
    ("status", Kind::Text),
    ("x part [mm]", Kind::Mm),
    ("y part [mm]", Kind::Mm),
    ("z part [mm]", Kind::Mm),
    ("x base [mm]", Kind::Mm),
    ("y base [mm]", Kind::Mm),
    ("z base [mm]", Kind::Mm),
    ("path length [mm]", Kind::Mm),
    ("q1 [deg]", Kind::Deg),
    ("q2 [deg]", Kind::Deg),
    ("q3 [deg]", Kind::Deg),
    ("q4 [deg]", Kind::Deg),
    ("q5 [deg]", Kind::Deg),
    ("q6 [deg]", Kind::Deg),
    ("configuration", Kind::Text),
    ("wrist singularity [deg]", Kind::Deg),
    ("elbow singularity [deg]", Kind::Deg),
    ("shoulder singularity [mm]", Kind::Mm),
    ("Fx mean [N]", Kind::Newton),
    ("Fy mean [N]", Kind::Newton),
    ("Fz mean [N]", Kind::Newton),
    ("Fx peak [N]", Kind::Newton),
    ("Fy peak [N]", Kind::Newton),
    ("Fz peak [N]", Kind::Newton),
    ("dx base mean [mm]", Kind::Mm),
    ("dy base mean [mm]", Kind::Mm),
    ("dz base mean [mm]", Kind::Mm),
    ("dx base peak [mm]", Kind::Mm),
    ("dy base peak [mm]", Kind::Mm),
    ("dz base peak [mm]", Kind::Mm),
    ("dx part mean [mm]", Kind::Mm),
    ("dy part mean [mm]", Kind::Mm),
    ("dz part mean [mm]", Kind::Mm),
    ("dx part peak [mm]", Kind::Mm),
    ("dy part peak [mm]", Kind::Mm),
    ("dz part peak [mm]", Kind::Mm),
    ("|d| mean [mm]", Kind::Mm),
    ("|d| peak [mm]", Kind::Mm),
    ("SLE [mm]", Kind::Mm),
    ("wall-normal mean [mm]", Kind::Mm),
];

/// Header texts of the "Points" sheet and the per-point CSV.
pub fn point_headers() -> [&'static str; 45] {
    POINT_COLUMNS.map(|(h, _)| h)
}

/// Number of "Points" columns.
pub const POINT_COLUMN_COUNT: usize = POINT_COLUMNS.len();

/// One cell of a point row.
#[derive(Debug, Clone, PartialEq)]
enum Cell {
    Int(usize),
    Bool(bool),
    Text(String),
    /// A number in the file's unit (already converted); written empty when non-finite.
    Num(f64),
    Empty,
}

const M_TO_MM: f64 = 1000.0;

/// Running distance along the toolpath in the part frame [m] (the x of the charts and of the
/// report's along-path plots).
#[derive(Debug, Default)]
pub struct PathLength {
    previous: Option<nalgebra::Vector3<f64>>,
    total: f64,
}

impl PathLength {
    /// The distance to `p` (after the points before it).
    pub fn next(&mut self, p: &PointDeviation) -> f64 {
        self.to(p.position_part)
    }

    /// The distance to the point at `position` (part frame), after the points before it.
    pub fn to(&mut self, position: nalgebra::Vector3<f64>) -> f64 {
        if let Some(q) = self.previous {
            let d = (position - q).norm();
            if d.is_finite() {
                self.total += d;
            }
        }
        self.previous = Some(position);
        self.total
    }
}

/// The cells of one point, in [`POINT_COLUMNS`] order, converted to file units.
/// `path_length` [m] is the distance along the toolpath (part frame) to the point.
fn point_cells(p: &PointDeviation, path_length: f64, out: &mut Vec<Cell>) {
    out.clear();
    let num = |v: f64| {
        if v.is_finite() { Cell::Num(tidy(v, FILE_DECIMALS)) } else { Cell::Empty }
    };
    let reachable = p.status != PointStatus::Unreachable;
    let deviation = p.status.has_deviation();
    out.push(Cell::Int(one_based(p.index)));
    out.push(Cell::Int(one_based(p.operation)));
    out.push(Cell::Int(one_based(p.motion)));
    out.push(Cell::Int(p.line));
    out.push(Cell::Bool(p.cutting));
    out.push(Cell::Text(p.status.as_str().to_string()));
    for v in p.position_part.iter().chain(p.position_base.iter()) {
        out.push(num(v * M_TO_MM));
    }
    out.push(num(path_length * M_TO_MM));
    for v in p.q.iter() {
        out.push(if reachable { num(v.to_degrees()) } else { Cell::Empty });
    }
    if reachable {
        out.push(Cell::Text(p.configuration.label()));
        out.push(num(p.singularity.wrist.to_degrees()));
        out.push(num(p.singularity.elbow.to_degrees()));
        out.push(num(p.singularity.shoulder * M_TO_MM));
    } else {
        out.extend([Cell::Empty, Cell::Empty, Cell::Empty, Cell::Empty]);
    }
    // Forces come from the cutting model and do not depend on the arm: written when finite.
    for v in p.force_base.mean.iter().chain(p.force_base.peak.iter()) {
        out.push(num(*v));
    }
    let dev = [&p.deviation_base.mean, &p.deviation_base.peak, &p.deviation_part.mean, &p.deviation_part.peak];
    for v in dev.iter().flat_map(|v| v.iter()) {
        out.push(if deviation { num(v * M_TO_MM) } else { Cell::Empty });
    }
    for v in [p.deviation_base.mean.norm(), p.peak_norm] {
        out.push(if deviation { num(v * M_TO_MM) } else { Cell::Empty });
    }
    // The surface location error exists only where the tool cuts the wall.
    for v in [p.surface_location_error, p.wall_normal_mean] {
        out.push(if deviation && p.cutting { num(v * M_TO_MM) } else { Cell::Empty });
    }
}

// ---------------------------------------------------------------------------------------------
// Workbook
// ---------------------------------------------------------------------------------------------

/// Formats built once per workbook (no per-cell allocation).
struct Formats {
    bold: Format,
    header: Format,
    title: Format,
    section: Format,
    note: Format,
    mm: Format,
    deg: Format,
    newton: Format,
    int: Format,
}

impl Formats {
    fn new() -> Self {
        Self {
            bold: Format::new().set_bold(),
            header: Format::new().set_bold().set_text_wrap().set_align(FormatAlign::Center),
            title: Format::new().set_bold().set_font_size(14),
            section: Format::new().set_bold().set_font_size(12),
            note: Format::new().set_italic(),
            mm: Format::new().set_num_format("0.000"),
            deg: Format::new().set_num_format("0.000"),
            newton: Format::new().set_num_format("0.0"),
            int: Format::new().set_num_format("0"),
        }
    }
    fn of(&self, kind: Kind) -> &Format {
        match kind {
            Kind::Mm => &self.mm,
            Kind::Deg => &self.deg,
            Kind::Newton => &self.newton,
            Kind::Int | Kind::Bool | Kind::Text => &self.int,
        }
    }
}

/// Writes the deviation workbook at `path` (atomically): sheet "Summary" (paper-style tables,
/// counts, run info, notes) and sheet "Points" (one row per point, see [`point_headers`]).
pub fn write_deviation_workbook(
    path: &Path,
    info: &RunInfo,
    summary: &DeviationSummary,
    points: &[PointDeviation],
) -> Result<(), OutputError> {
    if points.len() > MAX_DATA_ROWS {
        return Err(OutputError::invalid(
            path,
            format!("{} points do not fit one sheet (at most {MAX_DATA_ROWS} rows); write the CSV instead", points.len()),
        ));
    }
    let mut workbook = Workbook::new();
    workbook.set_zip_compression_level(ZIP_COMPRESSION_LEVEL);
    build_deviation_workbook(&mut workbook, info, summary, points).map_err(|e| OutputError::xlsx(path, e))?;
    save_workbook_atomic(path, &mut workbook)
}

fn build_deviation_workbook(
    workbook: &mut Workbook,
    info: &RunInfo,
    summary: &DeviationSummary,
    points: &[PointDeviation],
) -> Result<(), XlsxError> {
    let f = Formats::new();
    let sheet = workbook.add_worksheet();
    sheet.set_name(SUMMARY_SHEET)?;
    write_summary_sheet(sheet, &f, info, summary)?;
    add_point_charts(sheet, points, info.tolerance)?;
    // The points sheet streams its rows to a temp file (constant memory mode).
    let sheet = workbook.add_worksheet_with_constant_memory()?;
    sheet.set_name(POINTS_SHEET)?;
    write_points_sheet(sheet, &f, points)?;
    // Colour scales: signed columns (deviation components, SLE, wall-normal) diverge from white
    // at 0 to blue (negative) and red (positive) at +-max|v|, so the worst undercut and the worst
    // overcut are equally loud; magnitudes go green (0) - yellow (tolerance) - red.
    use crate::outputs::workbook_charts::{diverging_colour_scale, magnitude_colour_scale};
    let n = points.len() as u32;
    let mut cells = Vec::with_capacity(POINT_COLUMN_COUNT);
    let mut largest = vec![0.0f64; POINT_COLUMN_COUNT];
    for p in points {
        point_cells(p, 0.0, &mut cells);
        for (m, c) in largest.iter_mut().zip(&cells) {
            // Cells hold finite numbers only (`point_cells` leaves the others empty).
            if let Cell::Num(v) = c {
                *m = m.max(v.abs());
            }
        }
    }
    let tol = info.tolerance * M_TO_MM;
    for c in point_column("dx base mean [mm]")..=point_column("wall-normal mean [mm]") {
        let header = POINT_COLUMNS[c as usize].0;
        if header.starts_with("|d|") {
            magnitude_colour_scale(sheet, 1, n, c, tol, largest[c as usize])?;
        } else {
            diverging_colour_scale(sheet, 1, n, c, largest[c as usize])?;
        }
    }
    Ok(())
}

/// Column index of a "Points" header.
fn point_column(header: &str) -> u16 {
    POINT_COLUMNS.iter().position(|(h, _)| *h == header).unwrap_or(0) as u16
}

/// Charts of the main series on the summary sheet (right of the tables), from the "Points" sheet,
/// against the path length; the deviation magnitude chart carries the tolerance line (its two
/// points are written on the summary sheet, column [`TOLERANCE_LINE_COLUMN`]).
fn add_point_charts(ws: &mut Worksheet, points: &[PointDeviation], tolerance: f64) -> Result<(), XlsxError> {
    use crate::outputs::workbook_charts::{ChartData, add_tolerance_line, insert_charts, line_chart};
    if points.is_empty() {
        return Ok(());
    }
    let n = points.len();
    let mut along = PathLength::default();
    let length = points.iter().map(|p| along.next(p)).last().unwrap_or(0.0) * M_TO_MM;
    let data = ChartData { sheet: POINTS_SHEET, first_row: 1, last_row: n as u32, x_col: point_column("path length [mm]") };
    let c = point_column;
    let x = "path length [mm]";
    let mut magnitude = line_chart(
        "Deviation magnitude along the toolpath",
        x,
        "|d| [mm]",
        &data,
        &[("|d| mean", c("|d| mean [mm]")), ("|d| peak", c("|d| peak [mm]"))],
    );
    add_tolerance_line(ws, SUMMARY_SHEET, TOLERANCE_LINE_COLUMN, length, tolerance * M_TO_MM, &mut magnitude)?;
    let charts = [
        magnitude,
        line_chart(
            "Tool deviation in the robot base (tooth-period mean)",
            x,
            "deviation [mm]",
            &data,
            &[("dx", c("dx base mean [mm]")), ("dy", c("dy base mean [mm]")), ("dz", c("dz base mean [mm]"))],
        ),
        line_chart(
            "Cutting force in the robot base (tooth-period mean)",
            x,
            "force [N]",
            &data,
            &[("Fx", c("Fx mean [N]")), ("Fy", c("Fy mean [N]")), ("Fz", c("Fz mean [N]"))],
        ),
        line_chart("Surface location error along the toolpath", x, "SLE [mm]", &data, &[("SLE", c("SLE [mm]"))]),
    ];
    insert_charts(ws, 1, 6, &charts)
}

/// Summary-sheet column of the tolerance line's two points (right of the charts).
const TOLERANCE_LINE_COLUMN: u16 = 20;

/// Writes `v` when finite, else "N/A" (a summary statistic with no point to take it over).
fn write_num(ws: &mut Worksheet, row: u32, col: u16, v: f64, fmt: &Format) -> Result<(), XlsxError> {
    if v.is_finite() {
        ws.write_number_with_format(row, col, tidy(v, FILE_DECIMALS), fmt)?;
    } else {
        ws.write_string(row, col, "N/A")?;
    }
    Ok(())
}

/// One frame's small table: a title, the header and one row per definition (the |d| of a row is
/// the magnitude of the same quantity): the max over points of the period peak, of the period
/// mean, and the mean over points of the period mean. Returns the next free row.
fn write_axis_table(ws: &mut Worksheet, f: &Formats, row: u32, title: &str, s: &AxisSummary) -> Result<u32, XlsxError> {
    ws.write_string_with_format(row, 0, title, &f.section)?;
    let headers = ["", "X [mm]", "Y [mm]", "Z [mm]", "|d| [mm]"];
    for (c, h) in headers.iter().enumerate() {
        ws.write_string_with_format(row + 1, c as u16, *h, &f.header)?;
    }
    let rows = [
        ("Max of the period peak", s.max_abs, s.max_peak_norm),
        ("Max of the period mean", s.max_mean_abs, s.max_norm),
        ("Mean of the period mean", s.mean_abs, s.mean_norm),
    ];
    for (i, (name, v, norm)) in rows.iter().enumerate() {
        let r = row + 2 + i as u32;
        ws.write_string_with_format(r, 0, *name, &f.bold)?;
        for k in 0..3 {
            write_num(ws, r, 1 + k as u16, v[k] * M_TO_MM, &f.mm)?;
        }
        write_num(ws, r, 4, norm * M_TO_MM, &f.mm)?;
    }
    Ok(row + 2 + rows.len() as u32)
}

fn write_summary_sheet(ws: &mut Worksheet, f: &Formats, info: &RunInfo, s: &DeviationSummary) -> Result<(), XlsxError> {
    ws.set_column_width(0, 34)?;
    for c in 1..5u16 {
        ws.set_column_width(c, 12)?;
    }
    let title = if info.title.is_empty() {
        "Predicted tool deviation".to_string()
    } else {
        format!("Predicted tool deviation: {}", info.title)
    };
    ws.write_string_with_format(0, 0, title, &f.title)?;
    ws.write_string_with_format(1, 0, QUASI_STATIC_NOTE, &f.note)?;
    ws.write_string_with_format(
        2,
        0,
        "Each row one quantity: X, Y, Z its components' |value|, |d| its magnitude; \
         period peak: the largest over the tooth period; period mean: the tooth-period mean; \
         max / mean: over the cutting points.",
        &f.note,
    )?;

    let mut row = 4;
    row = write_axis_table(ws, f, row, "Deviation in the robot base frame", &s.base)? + 1;
    row = write_axis_table(ws, f, row, "Deviation in the part (workpiece) frame", &s.part)? + 1;

    ws.write_string_with_format(row, 0, "Surface location error", &f.section)?;
    ws.write_string_with_format(row + 1, 0, "SLE maximum |SLE| [mm]", &f.bold)?;
    write_num(ws, row + 1, 1, s.sle_max_abs * M_TO_MM, &f.mm)?;
    ws.write_string_with_format(row + 2, 0, "SLE mean |SLE| [mm]", &f.bold)?;
    write_num(ws, row + 2, 1, s.sle_mean_abs * M_TO_MM, &f.mm)?;
    row += 4;

    ws.write_string_with_format(row, 0, "Points", &f.section)?;
    let counts = [
        ("points", s.points),
        ("cutting points", s.cutting_points),
        ("ok", s.ok),
        ("near singularity", s.near_singularity),
        ("out of limits", s.out_of_limits),
        ("unreachable", s.unreachable),
        ("cutting points in the statistics", s.evaluated),
        ("cutting points left out (no pose)", s.left_out()),
        ("above tolerance", s.above_tolerance),
    ];
    for (i, (label, n)) in counts.iter().enumerate() {
        let r = row + 1 + i as u32;
        ws.write_string_with_format(r, 0, *label, &f.bold)?;
        ws.write_number_with_format(r, 1, *n as f64, &f.int)?;
    }
    row += counts.len() as u32 + 1;
    if let Some(note) = crate::pipeline::verdict::coverage_note(s) {
        ws.write_string_with_format(row, 0, note, &f.note)?;
    }
    row += 1;

    ws.write_string_with_format(row, 0, "Run", &f.section)?;
    let texts = [
        ("title", info.title.as_str()),
        ("robot", info.robot.as_str()),
        ("tool", info.tool.as_str()),
        ("material", info.material.as_str()),
        ("job file", info.job_file.as_deref().unwrap_or("")),
    ];
    for (i, (label, text)) in texts.iter().enumerate() {
        let r = row + 1 + i as u32;
        ws.write_string_with_format(r, 0, *label, &f.bold)?;
        if !text.is_empty() {
            ws.write_string(r, 1, *text)?;
        }
    }
    let r = row + 1 + texts.len() as u32;
    ws.write_string_with_format(r, 0, "tolerance [mm]", &f.bold)?;
    write_num(ws, r, 1, info.tolerance * M_TO_MM, &f.mm)?;
    row = r + 2;

    ws.write_string_with_format(row, 0, "Notes", &f.section)?;
    for (i, note) in info.notes.iter().enumerate() {
        ws.write_string(row + 1 + i as u32, 0, note.as_str())?;
    }
    Ok(())
}

fn write_points_sheet(ws: &mut Worksheet, f: &Formats, points: &[PointDeviation]) -> Result<(), XlsxError> {
    // Widths and panes first: constant memory mode writes rows out as they complete.
    for (c, (h, kind)) in POINT_COLUMNS.iter().enumerate() {
        let width = match kind {
            Kind::Int | Kind::Bool => 9.0,
            Kind::Text => 16.0,
            _ => (h.len() as f64 * 0.55).max(10.0),
        };
        ws.set_column_width(c as u16, width)?;
        // Number formats per column: unformatted cells inherit them (no per-cell format lookup).
        if matches!(kind, Kind::Mm | Kind::Deg | Kind::Newton) {
            ws.set_column_format(c as u16, f.of(*kind))?;
        }
    }
    ws.set_freeze_panes(1, 0)?;
    ws.set_row_height(0, 30)?;
    for (c, (h, _)) in POINT_COLUMNS.iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &f.header)?;
    }
    let mut cells = Vec::with_capacity(POINT_COLUMN_COUNT);
    let mut along = PathLength::default();
    for (i, p) in points.iter().enumerate() {
        let row = i as u32 + 1;
        point_cells(p, along.next(p), &mut cells);
        for (c, cell) in cells.iter().enumerate() {
            let col = c as u16;
            match cell {
                Cell::Int(n) => {
                    ws.write_number(row, col, *n as f64)?;
                }
                Cell::Bool(b) => {
                    ws.write_boolean(row, col, *b)?;
                }
                Cell::Text(s) => {
                    ws.write_string(row, col, s.as_str())?;
                }
                Cell::Num(v) if v.is_finite() => {
                    ws.write_number(row, col, *v)?;
                }
                Cell::Num(_) => {}
                Cell::Empty => {}
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------------------------

/// Appends a CSV field, quoted when it holds a comma, quote or line break.
fn push_csv_text(line: &mut String, s: &str) {
    if s.contains([',', '"', '\n', '\r']) {
        line.push('"');
        line.push_str(&s.replace('"', "\"\""));
        line.push('"');
    } else {
        line.push_str(s);
    }
}

/// Writes one row per point (columns as the "Points" sheet, header line with units, `.` decimal,
/// 6 decimals, empty fields for missing values) at `path`, atomically.
pub fn write_deviation_csv(path: &Path, points: &[PointDeviation]) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        let mut line = String::with_capacity(512);
        for (c, h) in point_headers().iter().enumerate() {
            if c > 0 {
                line.push(',');
            }
            push_csv_text(&mut line, h);
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
        let mut cells = Vec::with_capacity(POINT_COLUMN_COUNT);
        let mut along = PathLength::default();
        for p in points {
            line.clear();
            point_cells(p, along.next(p), &mut cells);
            for (c, cell) in cells.iter().enumerate() {
                if c > 0 {
                    line.push(',');
                }
                match cell {
                    Cell::Int(n) => {
                        let _ = write!(line, "{n}");
                    }
                    Cell::Bool(b) => line.push_str(if *b { "TRUE" } else { "FALSE" }),
                    Cell::Text(s) => push_csv_text(&mut line, s),
                    Cell::Num(v) if v.is_finite() => push_fixed(&mut line, *v, FILE_DECIMALS as usize),
                    Cell::Num(_) | Cell::Empty => {}
                }
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

/// The summary as `quantity,value,unit` lines (see [`write_summary_csv`]).
fn summary_rows(s: &DeviationSummary) -> Vec<(String, Option<f64>, &'static str)> {
    let count = |name: &str, n: usize| (name.to_string(), Some(n as f64), "count");
    let mm = |name: String, v: f64| (name, if v.is_finite() { Some(v * M_TO_MM) } else { None }, "mm");
    let mut rows = vec![
        count("points", s.points),
        count("cutting_points", s.cutting_points),
        count("ok", s.ok),
        count("near_singularity", s.near_singularity),
        count("out_of_limits", s.out_of_limits),
        count("unreachable", s.unreachable),
        count("evaluated", s.evaluated),
        count("left_out", s.left_out()),
        count("above_tolerance", s.above_tolerance),
    ];
    for (frame, a) in [("base", &s.base), ("part", &s.part)] {
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            rows.push(mm(format!("{frame}_max_abs_{axis}"), a.max_abs[k]));
        }
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            rows.push(mm(format!("{frame}_mean_abs_{axis}"), a.mean_abs[k]));
        }
        rows.push(mm(format!("{frame}_max_norm"), a.max_norm));
        rows.push(mm(format!("{frame}_mean_norm"), a.mean_norm));
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            rows.push(mm(format!("{frame}_max_mean_abs_{axis}"), a.max_mean_abs[k]));
        }
        rows.push(mm(format!("{frame}_max_peak_norm"), a.max_peak_norm));
    }
    rows.push(mm("sle_max_abs".to_string(), s.sle_max_abs));
    rows.push(mm("sle_mean_abs".to_string(), s.sle_mean_abs));
    rows
}

/// Writes the summary at `path` (atomically) as `quantity,value,unit` lines: the counts (with
/// `evaluated`, the cutting points the statistics are over, and `left_out`, those without a
/// pose), then per
/// frame (`base`, `part`) `max_abs_{x,y,z}` (quasi-static per-tooth-period peaks, an upper bound
/// of the real peak), `mean_abs_{x,y,z}`, `max_norm` (max of the period-mean magnitude),
/// `mean_norm`, `max_mean_abs_{x,y,z}` (max of the period-mean components) and `max_peak_norm`
/// (max of the period-peak magnitude), then `sle_max_abs`,
/// `sle_mean_abs`; lengths in mm with 6 decimals, an empty value when not available.
pub fn write_summary_csv(path: &Path, summary: &DeviationSummary) -> Result<(), OutputError> {
    let rows = summary_rows(summary);
    write_atomic(path, |w| {
        writeln!(w, "quantity,value,unit")?;
        for (name, value, unit) in &rows {
            match (value, *unit) {
                (Some(v), "count") => writeln!(w, "{name},{v:.0},{unit}")?,
                (Some(v), _) => writeln!(w, "{name},{:.6},{unit}", tidy(*v, FILE_DECIMALS))?,
                (None, _) => writeln!(w, "{name},,{unit}")?,
            }
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::outputs::atomic_write::tests::test_dir;
    use calamine::{Data, Reader, open_workbook_auto};
    use nalgebra::Vector3;
    use robomach::deviation::{Configuration, PeriodStats, SingularityProximity};
    use robomach::robot::Joints;

    fn point(i: usize, status: PointStatus) -> PointDeviation {
        let s = i as f64;
        let q = if status == PointStatus::Unreachable {
            Joints::repeat(f64::NAN)
        } else {
            Joints::new(0.1 * s, -0.5, 1.0, 0.2, -0.3 - 0.01 * s, 3.0)
        };
        PointDeviation {
            index: i,
            operation: 1,
            motion: 10 + i,
            line: 100 + i,
            cutting: i % 2 == 0,
            position_part: Vector3::new(0.1 + 0.001 * s, 0.2, -0.05),
            position_base: Vector3::new(1.1 + 0.001 * s, 0.3, 0.45),
            status,
            q,
            configuration: Configuration { back: false, elbow_down: i == 1, flip: false },
            singularity: SingularityProximity { wrist: 0.5, elbow: 0.25, shoulder: 0.3 },
            force_base: PeriodStats { mean: Vector3::new(100.0 + s, -50.0, 20.0), peak: Vector3::new(180.0, -90.5, 35.25) },
            deviation_base: PeriodStats {
                mean: Vector3::new(1.2e-4 * (s + 1.0), -3.4e-5, 5.6e-6),
                peak: Vector3::new(2.5e-4, -7.0e-5, 1.0e-5),
            },
            deviation_part: PeriodStats {
                mean: Vector3::new(-1.1e-4, 4.4e-5 * (s + 1.0), 7.0e-6),
                peak: Vector3::new(-2.2e-4, 9.0e-5, 1.3e-5),
            },
            peak_norm: 3.0e-4,
            surface_location_error: 4.2e-5,
            wall_normal_mean: -1.5e-5,
        }
    }

    fn points() -> Vec<PointDeviation> {
        vec![
            point(0, PointStatus::Ok),
            point(1, PointStatus::NearSingularity),
            point(2, PointStatus::Unreachable),
            point(3, PointStatus::OutOfLimits),
            point(4, PointStatus::Ok),
        ]
    }

    fn summary() -> DeviationSummary {
        let axis = AxisSummary {
            max_abs: Vector3::new(2.5e-4, 7.0e-5, 1.0e-5),
            mean_abs: Vector3::new(1.5e-4, 3.4e-5, 5.6e-6),
            max_norm: 6.0e-4,
            mean_norm: 1.6e-4,
            max_mean_abs: Vector3::new(2.0e-4, 6.0e-5, 8.0e-6),
            max_peak_norm: 7.0e-4,
        };
        DeviationSummary {
            points: 5,
            cutting_points: 3,
            ok: 2,
            near_singularity: 1,
            out_of_limits: 1,
            unreachable: 1,
            evaluated: 2,
            cutting_unreachable: 1,
            cutting_out_of_limits: 0,
            above_tolerance: 1,
            base: axis,
            part: AxisSummary { max_norm: 5.0e-4, ..axis },
            sle_max_abs: 4.2e-5,
            sle_mean_abs: 3.0e-5,
        }
    }

    fn info() -> RunInfo {
        RunInfo {
            title: "pocket test".into(),
            robot: "MH180".into(),
            tool: "D16 Z3 end mill".into(),
            material: "AlMg3".into(),
            job_file: Some("jobs/pocket.toml".into()),
            notes: vec!["joint stiffness: estimated".into(), "Kc: from handbook".into()],
            tolerance: 1e-4,
        }
    }

    fn col(name: &str) -> usize {
        point_headers().iter().position(|h| *h == name).unwrap()
    }

    fn find_label(r: &calamine::Range<Data>, label: &str) -> usize {
        (0..r.height())
            .find(|&i| r.get((i, 0)).map(|d| d.to_string()) == Some(label.to_string()))
            .unwrap_or_else(|| panic!("label {label} not found"))
    }

    #[test]
    fn deviation_workbook_layout_and_values() {
        let dir = test_dir("dev-xlsx");
        let path = dir.join("deviation.xlsx");
        let pts = points();
        write_deviation_workbook(&path, &info(), &summary(), &pts).unwrap();

        let mut wb = open_workbook_auto(&path).unwrap();
        assert_eq!(wb.sheet_names(), vec!["Summary".to_string(), "Points".to_string()]);

        let p = wb.worksheet_range("Points").unwrap();
        assert_eq!(p.get_size(), (pts.len() + 1, POINT_COLUMN_COUNT));
        let headers: Vec<String> = (0..POINT_COLUMN_COUNT).map(|c| p.get((0, c)).unwrap().to_string()).collect();
        assert_eq!(headers, point_headers().map(str::to_string).to_vec());
        assert_eq!(headers[0], "index");
        assert_eq!(headers[col("dx base mean [mm]")], "dx base mean [mm]");
        assert_eq!(headers[43], "SLE [mm]");
        assert_eq!(headers[44], "wall-normal mean [mm]");

        let num = |r: usize, name: &str| match p.get((r, col(name))) {
            Some(Data::Float(v)) => *v,
            other => panic!("row {r} {name}: {other:?}"),
        };
        // Path length: the distance along the part-frame positions, from 0 at the first point.
        let mut along = 0.0;
        for (i, w) in pts.windows(2).enumerate() {
            along += (w[1].position_part - w[0].position_part).norm() * 1000.0;
            assert!((num(i + 2, "path length [mm]") - along).abs() < 1e-6, "row {}", i + 2);
        }
        assert_eq!(num(1, "path length [mm]"), 0.0);
        // Deviation in mm = m * 1000.
        assert!((num(1, "dx base mean [mm]") - pts[0].deviation_base.mean.x * 1000.0).abs() < 1e-6);
        assert!((num(2, "dy part peak [mm]") - pts[1].deviation_part.peak.y * 1000.0).abs() < 1e-6);
        // (written rounded to FILE_DECIMALS)
        assert!((num(1, "|d| mean [mm]") - pts[0].deviation_base.mean.norm() * 1000.0).abs() < 1e-6);
        assert!((num(1, "SLE [mm]") - 0.042).abs() < 1e-6);
        assert!((num(1, "q1 [deg]") - 0.0).abs() < 1e-6);
        assert!((num(2, "q5 [deg]") - (-0.31f64).to_degrees()).abs() < 1e-6);
        assert!((num(1, "x base [mm]") - 1100.0).abs() < 1e-9);
        assert!((num(1, "Fy peak [N]") - -90.5).abs() < 1e-6);
        assert!((num(1, "wrist singularity [deg]") - 0.5f64.to_degrees()).abs() < 1e-6);
        assert_eq!(p.get((1, col("status"))), Some(&Data::String("ok".into())));
        assert_eq!(p.get((2, col("status"))), Some(&Data::String("near_singularity".into())));
        assert_eq!(p.get((2, col("configuration"))), Some(&Data::String("front/down/noflip".into())));
        assert_eq!(p.get((1, col("cutting"))), Some(&Data::Bool(true)));
        assert_eq!(p.get((2, col("cutting"))), Some(&Data::Bool(false)));
        assert_eq!(p.get((3, col("index"))), Some(&Data::Float(3.0)));
        // Not cutting: no SLE.
        assert_eq!(p.get((2, col("SLE [mm]"))), Some(&Data::Empty));

        // Unreachable row (row 3): no deviations, no joints, no configuration.
        let unreachable = 3;
        assert_eq!(p.get((unreachable, col("status"))), Some(&Data::String("unreachable".into())));
        for c in col("dx base mean [mm]")..POINT_COLUMN_COUNT {
            assert_eq!(p.get((unreachable, c)), Some(&Data::Empty), "column {}", headers[c]);
        }
        for c in col("q1 [deg]")..=col("shoulder singularity [mm]") {
            assert_eq!(p.get((unreachable, c)), Some(&Data::Empty), "column {}", headers[c]);
        }
        assert!(matches!(p.get((unreachable, col("x part [mm]"))), Some(Data::Float(_))));
        // Out of limits (row 4): joints and configuration written, deviations empty.
        assert!(matches!(p.get((4, col("q1 [deg]"))), Some(Data::Float(_))));
        assert_eq!(p.get((4, col("dx part peak [mm]"))), Some(&Data::Empty));

        // Summary sheet.
        let s = wb.worksheet_range("Summary").unwrap();
        let text = |r: usize, c: usize| s.get((r, c)).map(|d| d.to_string()).unwrap_or_default();
        let sv = |r: usize, c: usize| match s.get((r, c)) {
            Some(Data::Float(v)) => *v,
            other => panic!("summary ({r},{c}): {other:?}"),
        };
        let all_text: String = (0..s.height()).map(|r| text(r, 0) + "\n").collect();
        assert!(all_text.contains("quasi-static"), "{all_text}");
        assert!(all_text.contains("upper bound"), "{all_text}");
        let base = find_label(&s, "Deviation in the robot base frame");
        assert_eq!((1..5).map(|c| text(base + 1, c)).collect::<Vec<_>>(), ["X [mm]", "Y [mm]", "Z [mm]", "|d| [mm]"]);
        // One definition per row: the |d| column is the magnitude of the row's quantity.
        assert_eq!(text(base + 2, 0), "Max of the period peak");
        assert_eq!(text(base + 3, 0), "Max of the period mean");
        assert_eq!(text(base + 4, 0), "Mean of the period mean");
        assert!((sv(base + 2, 1) - 0.25).abs() < 1e-12);
        assert!((sv(base + 2, 4) - 0.7).abs() < 1e-12);
        assert!((sv(base + 3, 1) - 0.2).abs() < 1e-12);
        assert!((sv(base + 3, 4) - 0.6).abs() < 1e-12);
        assert!((sv(base + 4, 2) - 0.034).abs() < 1e-12);
        let part = find_label(&s, "Deviation in the part (workpiece) frame");
        assert_eq!(text(part + 3, 0), "Max of the period mean");
        assert!((sv(part + 3, 4) - 0.5).abs() < 1e-12);
        let r = find_label(&s, "SLE maximum |SLE| [mm]");
        assert!((sv(r, 1) - 0.042).abs() < 1e-12);
        assert_eq!(sv(find_label(&s, "unreachable"), 1), 1.0);
        assert_eq!(sv(find_label(&s, "cutting points"), 1), 3.0);
        assert_eq!(sv(find_label(&s, "above tolerance"), 1), 1.0);
        assert_eq!(text(find_label(&s, "robot"), 1), "MH180");
        assert_eq!(text(find_label(&s, "job file"), 1), "jobs/pocket.toml");
        assert!((sv(find_label(&s, "tolerance [mm]"), 1) - 0.1).abs() < 1e-12);
        let notes = find_label(&s, "Notes");
        assert_eq!(text(notes + 1, 0), "joint stiffness: estimated");
        assert_eq!(text(notes + 2, 0), "Kc: from handbook");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn deviation_csv_parses_back() {
        let dir = test_dir("dev-csv");
        let path = dir.join("points.csv");
        let pts = points();
        write_deviation_csv(&path, &pts).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), pts.len() + 1);
        let header: Vec<&str> = lines[0].split(',').collect();
        assert_eq!(header, point_headers().to_vec());
        for line in &lines[1..] {
            assert_eq!(line.split(',').count(), POINT_COLUMN_COUNT, "{line}");
        }
        let field = |row: usize, name: &str| lines[row].split(',').nth(col(name)).unwrap().to_string();
        let value = |row: usize, name: &str| field(row, name).parse::<f64>().unwrap();
        assert!((value(1, "dx base mean [mm]") - pts[0].deviation_base.mean.x * 1000.0).abs() < 1e-6);
        assert_eq!(field(1, "dx base mean [mm]"), "0.120000");
        assert!((value(5, "dz part peak [mm]") - 0.013).abs() < 1e-9);
        assert!((value(2, "q5 [deg]") - (-0.31f64).to_degrees()).abs() < 1e-6);
        assert_eq!(field(1, "status"), "ok");
        assert_eq!(field(1, "cutting"), "TRUE");
        assert_eq!(field(2, "cutting"), "FALSE");
        assert_eq!(field(3, "index"), "3"); // 1-based
        assert_eq!(field(2, "configuration"), "front/down/noflip");
        // Unreachable: empty deviation, joint and configuration fields, positions present.
        assert_eq!(field(3, "status"), "unreachable");
        for name in ["dx base mean [mm]", "dz part peak [mm]", "|d| mean [mm]", "SLE [mm]", "q1 [deg]", "configuration"] {
            assert_eq!(field(3, name), "", "{name}");
        }
        assert_eq!(field(3, "x part [mm]"), "102.000000");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn summary_csv_parses_back() {
        let dir = test_dir("sum-csv");
        let path = dir.join("summary.csv");
        write_summary_csv(&path, &summary()).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("quantity,value,unit"));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert!(rows.iter().all(|r| r.len() == 3));
        let get = |name: &str| rows.iter().find(|r| r[0] == name).unwrap().clone();
        assert_eq!(get("points"), ["points", "5", "count"]);
        assert_eq!(get("unreachable")[1], "1");
        assert_eq!(get("base_max_abs_x"), ["base_max_abs_x", "0.250000", "mm"]);
        assert_eq!(get("part_max_norm")[1], "0.500000");
        assert_eq!(get("sle_mean_abs")[1], "0.030000");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn output_error_names_path_and_cause() {
        let dir = test_dir("dev-err");
        let path = dir.join("missing-dir").join("points.csv");
        let err = write_deviation_csv(&path, &points()).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("missing-dir"), "{msg}");
        assert!(msg.contains("points.csv"), "{msg}");
        assert!(matches!(err.cause, OutputCause::Io(_)));
        let err = write_deviation_workbook(&dir.join("x/y.xlsx"), &info(), &summary(), &[]).unwrap_err();
        assert!(err.to_string().contains("y.xlsx"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Writes 100,000 points; run with
    /// `cargo test --release -p robomach-postproc write_100k -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn write_100k_points_timing() {
        let dir = test_dir("dev-100k");
        let statuses = [PointStatus::Ok, PointStatus::Ok, PointStatus::NearSingularity, PointStatus::Unreachable];
        let pts: Vec<PointDeviation> = (0..100_000).map(|i| point(i, statuses[i % 4])).collect();
        let t0 = std::time::Instant::now();
        write_deviation_workbook(&dir.join("big.xlsx"), &info(), &summary(), &pts).unwrap();
        let xlsx = t0.elapsed();
        let t1 = std::time::Instant::now();
        write_deviation_csv(&dir.join("big.csv"), &pts).unwrap();
        let csv = t1.elapsed();
        let size = std::fs::metadata(dir.join("big.xlsx")).unwrap().len();
        let csv_size = std::fs::metadata(dir.join("big.csv")).unwrap().len();
        println!("100k points: xlsx {xlsx:?} ({size} bytes), csv {csv:?} ({csv_size} bytes)");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
