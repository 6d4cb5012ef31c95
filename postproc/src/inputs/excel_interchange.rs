//! The published workflow's Excel interchange workbook (docs/nc-formats.md,
//! "Excel interchange"): one workbook per process, sheet `process`, one row per time sample with
//! the time, the six joint angles and the three orthogonal cutting forces.
//!
//! Layout as written:
//!
//! | time [s] | S [deg] | L [deg] | U [deg] | R [deg] | B [deg] | T [deg] | Fx [N] | Fy [N] | Fz [N] |
//!
//! Forces are the cutting force acting on the tool, in the robot base frame. In memory the
//! angles are radians ([`robomach::robot::Joints`]) and forces newtons.
//!
//! Reading is tolerant of hand-made files:
//! - the sheet named `process` (case-insensitive) is used, else the first sheet;
//! - the header row is the first row with at least four recognised column headers (title rows
//!   above it are skipped); unknown columns are ignored;
//! - headers are matched case-insensitively, ignoring spaces, `_`, `-` and `.`, with the unit in
//!   brackets or parentheses: `time [s]`, `Time (s)`, `t [ms]`; joints as `S..T` (or the names
//!   passed to [`read_interchange_with_names`]), `q1..q6`, `A1..A6`, `J1..J6`, `axis1..`,
//!   `joint1..`, in `[deg]` or `[rad]`; forces `Fx`, `F_x`, `Force X` in `[N]` or `[kN]`;
//!   if no joint header is recognised but exactly six other columns carry an angle unit, those
//!   are taken as joints 1..6 from left to right;
//! - every recognised column needs a unit (it decides the conversion); a missing unit is an
//!   error asking for one. `t`/`T` is the time with a time unit and joint 6 with an angle unit;
//! - numbers stored as text are accepted; empty trailing rows are ignored; an empty cell inside
//!   the data, a non-number, or a decreasing time is an error naming the cell (`process!C7`).

use std::fmt;
use std::path::{Path, PathBuf};

use calamine::{Data, Range, Reader, open_workbook_auto};
use nalgebra::Vector3;
use robomach::robot::Joints;

/// Name of the interchange sheet.
pub const SHEET_NAME: &str = "process";

/// Default joint names (Yaskawa axis letters S, L, U, R, B, T).
pub const DEFAULT_JOINT_NAMES: [&str; 6] = ["S", "L", "U", "R", "B", "T"];

/// Most data rows a sheet holds below one header row (Excel's limit is 1,048,576 rows).
pub const MAX_DATA_ROWS: usize = 1_048_575;

/// Minimum number of recognised headers for a row to be taken as the header row.
const MIN_HEADER_CELLS: usize = 4;

/// Time series of one process.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct InterchangeTable {
    /// Time [s], non-decreasing.
    pub time: Vec<f64>,
    /// Controller joint values [rad].
    pub q: Vec<Joints>,
    /// Cutting force on the tool in the robot base frame [N].
    pub force: Vec<Vector3<f64>>,
}

impl InterchangeTable {
    /// Number of samples (the length of `time`).
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether the table holds no sample.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Checks equal lengths, finite values and non-decreasing time.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.time.len();
        if self.q.len() != n || self.force.len() != n {
            return Err(format!(
                "columns of different lengths: {} times, {} joint rows, {} force rows",
                n,
                self.q.len(),
                self.force.len()
            ));
        }
        for i in 0..n {
            let finite = self.time[i].is_finite()
                && self.q[i].iter().all(|v| v.is_finite())
                && self.force[i].iter().all(|v| v.is_finite());
            if !finite {
                return Err(format!("sample {i} holds a non-finite value"));
            }
            if i > 0 && self.time[i] < self.time[i - 1] {
                return Err(format!("time decreases at sample {i}: {} s after {} s", self.time[i], self.time[i - 1]));
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// What kind of problem an [`InterchangeError`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InterchangeErrorKind {
    /// The file could not be opened or is not a workbook.
    Open,
    /// The workbook has no sheet or the sheet could not be read.
    Sheet,
    /// No header row was found.
    NoHeader,
    /// A required column is missing.
    MissingColumn,
    /// Two columns claim the same quantity.
    DuplicateColumn,
    /// A header has no unit or an unknown one.
    Unit,
    /// A data cell is empty.
    EmptyCell,
    /// A data cell is not a number.
    NotANumber,
    /// Time decreases.
    DecreasingTime,
    /// No data row below the header.
    NoData,
}

/// Error reading an interchange workbook: the file, the sheet, the cell (A1 notation with the
/// sheet, e.g. `process!C7`, or a range for a row) and what was expected.
#[derive(Debug, Clone, PartialEq)]
pub struct InterchangeError {
    /// The workbook file.
    pub path: PathBuf,
    /// The sheet, when one was chosen.
    pub sheet: Option<String>,
    /// The cell or range, e.g. `process!C7` or `process!A1:J1`.
    pub cell: Option<String>,
    /// Kind of problem.
    pub kind: InterchangeErrorKind,
    /// What was found and what was expected.
    pub message: String,
}

impl fmt::Display for InterchangeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        match (&self.cell, &self.sheet) {
            (Some(cell), _) => write!(f, ": {cell}")?,
            (None, Some(sheet)) => write!(f, ": sheet `{sheet}`")?,
            (None, None) => {}
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for InterchangeError {}

// ---------------------------------------------------------------------------------------------
// Header recognition
// ---------------------------------------------------------------------------------------------

/// Quantity a column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Time,
    Joint(usize),
    Force(usize),
}

impl Role {
    fn describe(self, joint_names: &[&str; 6]) -> String {
        match self {
            Role::Time => "time (header like `time [s]`)".to_string(),
            Role::Joint(j) => format!(
                "joint {} (header like `{} [deg]`, `q{} [rad]`, `A{}` or `J{}` with a unit)",
                j + 1,
                joint_names[j],
                j + 1,
                j + 1,
                j + 1
            ),
            Role::Force(k) => {
                let a = ["x", "y", "z"][k];
                format!("force F{a} (header like `F{a} [N]` or `F{a} [kN]`)")
            }
        }
    }
}

/// Unit of a header, with the factor to SI (s, rad, N).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Unit {
    Time(f64),
    Angle(f64),
    Force(f64),
}

/// Lower-case, without spaces, `_`, `-`, `.`.
pub(crate) fn normalize(s: &str) -> String {
    s.chars().filter(|c| !c.is_whitespace() && !matches!(c, '_' | '-' | '.')).flat_map(char::to_lowercase).collect()
}

/// Splits `name [unit]` / `name (unit)` into the name and the unit (None when absent/empty).
fn split_header(text: &str) -> (&str, Option<&str>) {
    let t = text.trim();
    for (open, close) in [('[', ']'), ('(', ')')] {
        if let Some(body) = t.strip_suffix(close) {
            if let Some(pos) = body.rfind(open) {
                let unit = body[pos + open.len_utf8()..].trim();
                let name = body[..pos].trim();
                return (name, if unit.is_empty() { None } else { Some(unit) });
            }
        }
    }
    (t, None)
}

fn parse_unit(unit: &str) -> Option<Unit> {
    let u = normalize(unit);
    Some(match u.as_str() {
        "s" | "sec" | "second" | "seconds" => Unit::Time(1.0),
        "ms" => Unit::Time(1e-3),
        "min" => Unit::Time(60.0),
        "deg" | "°" | "degree" | "degrees" => Unit::Angle(std::f64::consts::PI / 180.0),
        "rad" | "radian" | "radians" => Unit::Angle(1.0),
        "n" => Unit::Force(1.0),
        "kn" => Unit::Force(1e3),
        _ => return None,
    })
}

/// Roles a header name (without unit) may stand for.
fn candidate_roles(name: &str, joint_names: &[&str; 6]) -> Vec<Role> {
    let n = normalize(name);
    let mut roles = Vec::new();
    if n == "time" || n == "t" {
        roles.push(Role::Time);
    }
    for j in 0..6 {
        let k = j + 1;
        let generic = [format!("q{k}"), format!("a{k}"), format!("j{k}"), format!("axis{k}"), format!("joint{k}")];
        if normalize(joint_names[j]) == n || normalize(DEFAULT_JOINT_NAMES[j]) == n || generic.contains(&n) {
            roles.push(Role::Joint(j));
        }
    }
    for (k, a) in ["x", "y", "z"].iter().enumerate() {
        if n == format!("f{a}") || n == format!("force{a}") {
            roles.push(Role::Force(k));
        }
    }
    roles.dedup();
    roles
}

fn unit_fits(role: Role, unit: Unit) -> bool {
    matches!((role, unit), (Role::Time, Unit::Time(_)) | (Role::Joint(_), Unit::Angle(_)) | (Role::Force(_), Unit::Force(_)))
}

fn unit_hint(role: Role) -> &'static str {
    match role {
        Role::Time => "[s] (or [ms], [min])",
        Role::Joint(_) => "[deg] or [rad]",
        Role::Force(_) => "[N] or [kN]",
    }
}

// ---------------------------------------------------------------------------------------------
// Cell references
// ---------------------------------------------------------------------------------------------

/// Column letters of a 0-based column index (0 -> A, 26 -> AA).
fn column_letters(col: u32) -> String {
    let mut n = col as u64 + 1;
    let mut out = Vec::new();
    while n > 0 {
        let r = ((n - 1) % 26) as u8;
        out.push(b'A' + r);
        n = (n - 1) / 26;
    }
    out.reverse();
    String::from_utf8_lossy(&out).into_owned()
}

/// Sheet name as used in a reference (quoted when it holds other than letters, digits, `_`).
fn sheet_ref(sheet: &str) -> String {
    if !sheet.is_empty() && sheet.chars().all(|c| c.is_alphanumeric() || c == '_') {
        sheet.to_string()
    } else {
        format!("'{}'", sheet.replace('\'', "''"))
    }
}

/// The sheet and the range, with A1 references of cells at relative positions.
struct SheetView<'a> {
    sheet: &'a str,
    range: &'a Range<Data>,
    row0: u32,
    col0: u32,
}

impl SheetView<'_> {
    fn a1(&self, row: usize, col: usize) -> String {
        format!("{}{}", column_letters(self.col0.saturating_add(col as u32)), self.row0 as u64 + row as u64 + 1)
    }
    fn cell_ref(&self, row: usize, col: usize) -> String {
        format!("{}!{}", sheet_ref(self.sheet), self.a1(row, col))
    }
    fn row_ref(&self, row: usize) -> String {
        let last = self.range.width().saturating_sub(1);
        format!("{}!{}:{}", sheet_ref(self.sheet), self.a1(row, 0), self.a1(row, last))
    }
    fn get(&self, row: usize, col: usize) -> &Data {
        self.range.get((row, col)).unwrap_or(&Data::Empty)
    }
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

/// A resolved column: where, what, and the factor to SI.
#[derive(Debug, Clone)]
struct Column {
    col: usize,
    header: String,
    factor: f64,
}

/// Reads an interchange workbook with the default joint names (see the module doc for what is
/// accepted). Angles are returned in radians, forces in newtons, time in seconds.
pub fn read_interchange(path: &Path) -> Result<InterchangeTable, InterchangeError> {
    read_interchange_with_names(path, &DEFAULT_JOINT_NAMES)
}

/// As [`read_interchange`], also recognising `joint_names` as joint headers.
pub fn read_interchange_with_names(path: &Path, joint_names: &[&str; 6]) -> Result<InterchangeTable, InterchangeError> {
    let err = |sheet: Option<&str>, cell: Option<String>, kind, message: String| InterchangeError {
        path: path.to_path_buf(),
        sheet: sheet.map(str::to_string),
        cell,
        kind,
        message,
    };
    let mut workbook = open_workbook_auto(path)
        .map_err(|e| err(None, None, InterchangeErrorKind::Open, format!("cannot open the workbook: {e}")))?;
    let names = workbook.sheet_names();
    let sheet = names
        .iter()
        .find(|n| n.trim().eq_ignore_ascii_case(SHEET_NAME))
        .or_else(|| names.first())
        .cloned()
        .ok_or_else(|| err(None, None, InterchangeErrorKind::Sheet, "the workbook has no sheet".to_string()))?;
    let range = workbook
        .worksheet_range(&sheet)
        .map_err(|e| err(Some(&sheet), None, InterchangeErrorKind::Sheet, format!("cannot read the sheet: {e}")))?;
    parse_sheet(path, &sheet, &range, joint_names)
}

fn parse_sheet(
    path: &Path,
    sheet: &str,
    range: &Range<Data>,
    joint_names: &[&str; 6],
) -> Result<InterchangeTable, InterchangeError> {
    let (row0, col0) = range.start().unwrap_or((0, 0));
    let view = SheetView { sheet, range, row0, col0 };
    let err = |cell: Option<String>, kind, message: String| InterchangeError {
        path: path.to_path_buf(),
        sheet: Some(sheet.to_string()),
        cell,
        kind,
        message,
    };
    let (height, width) = range.get_size();

    // Header row: the first row with enough recognised header names.
    let header_row = (0..height)
        .find(|&r| {
            (0..width)
                .filter(|&c| match view.get(r, c) {
                    Data::String(s) => !candidate_roles(split_header(s).0, joint_names).is_empty(),
                    _ => false,
                })
                .count()
                >= MIN_HEADER_CELLS
        })
        .ok_or_else(|| {
            err(
                None,
                InterchangeErrorKind::NoHeader,
                format!(
                    "no header row found: expected a row with `time [s]`, six joint angle columns \
                     (`{} [deg]` .. `{} [deg]`, or q1..q6 / A1..A6 / J1..J6 with [deg] or [rad]) \
                     and `Fx [N]`, `Fy [N]`, `Fz [N]`",
                    joint_names[0], joint_names[5]
                ),
            )
        })?;

    // Resolve the columns.
    let mut time: Option<Column> = None;
    let mut joints: [Option<Column>; 6] = Default::default();
    let mut forces: [Option<Column>; 3] = Default::default();
    let mut angle_unclaimed: Vec<Column> = Vec::new();
    for c in 0..width {
        let Data::String(text) = view.get(header_row, c) else {
            continue;
        };
        let (name, unit_text) = split_header(text);
        let roles = candidate_roles(name, joint_names);
        let unit = unit_text.and_then(parse_unit);
        if roles.is_empty() {
            if let Some(Unit::Angle(f)) = unit {
                angle_unclaimed.push(Column { col: c, header: text.trim().to_string(), factor: f });
            }
            continue;
        }
        let cell = view.cell_ref(header_row, c);
        let Some(unit) = unit else {
            let what = match unit_text {
                None => "has no unit".to_string(),
                Some(u) => format!("has an unknown unit `{u}`"),
            };
            let hints: Vec<&str> = roles.iter().map(|r| unit_hint(*r)).collect();
            return Err(err(
                Some(cell),
                InterchangeErrorKind::Unit,
                format!(
                    "header `{}` {what}: write the unit in brackets, e.g. `{name} {}`; expected {}",
                    text.trim(),
                    hints.first().map(|h| h.split(' ').next().unwrap_or("")).unwrap_or(""),
                    hints.join(" or ")
                ),
            ));
        };
        let Some(role) = roles.iter().copied().find(|r| unit_fits(*r, unit)) else {
            return Err(err(
                Some(cell),
                InterchangeErrorKind::Unit,
                format!(
                    "header `{}`: unit `{}` does not fit; expected {}",
                    text.trim(),
                    unit_text.unwrap_or(""),
                    unit_hint(roles[0])
                ),
            ));
        };
        let factor = match unit {
            Unit::Time(f) | Unit::Angle(f) | Unit::Force(f) => f,
        };
        let column = Column { col: c, header: text.trim().to_string(), factor };
        let slot = match role {
            Role::Time => &mut time,
            Role::Joint(j) => &mut joints[j],
            Role::Force(k) => &mut forces[k],
        };
        if let Some(prev) = slot {
            return Err(err(
                Some(cell),
                InterchangeErrorKind::DuplicateColumn,
                format!(
                    "header `{}` is a second column for {} (the first is `{}` at {})",
                    text.trim(),
                    role.describe(joint_names),
                    prev.header,
                    view.cell_ref(header_row, prev.col)
                ),
            ));
        }
        *slot = Some(column);
    }
    // Positional fallback: no joint header recognised, exactly six angle columns.
    if joints.iter().all(Option::is_none) && angle_unclaimed.len() == 6 {
        for (slot, column) in joints.iter_mut().zip(angle_unclaimed) {
            *slot = Some(column);
        }
    }

    let missing = |role: Role| {
        err(
            Some(view.row_ref(header_row)),
            InterchangeErrorKind::MissingColumn,
            format!("the header row has no column for {}", role.describe(joint_names)),
        )
    };
    let time = time.ok_or_else(|| missing(Role::Time))?;
    let mut joint_cols = Vec::with_capacity(6);
    for (j, c) in joints.into_iter().enumerate() {
        joint_cols.push(c.ok_or_else(|| missing(Role::Joint(j)))?);
    }
    let mut force_cols = Vec::with_capacity(3);
    for (k, c) in forces.into_iter().enumerate() {
        force_cols.push(c.ok_or_else(|| missing(Role::Force(k)))?);
    }
    let mut all: Vec<&Column> = Vec::with_capacity(10);
    all.push(&time);
    all.extend(joint_cols.iter());
    all.extend(force_cols.iter());

    // Data rows: up to the last row with any value in a required column.
    let first = header_row + 1;
    let last = (first..height).rev().find(|&r| all.iter().any(|c| !is_blank(view.get(r, c.col))));
    let Some(last) = last else {
        return Err(err(
            Some(view.row_ref(header_row)),
            InterchangeErrorKind::NoData,
            "no data rows below the header row".to_string(),
        ));
    };

    let n = last + 1 - first;
    let mut table = InterchangeTable { time: Vec::with_capacity(n), q: Vec::with_capacity(n), force: Vec::with_capacity(n) };
    let value = |r: usize, c: &Column| -> Result<f64, InterchangeError> {
        let cell = view.get(r, c.col);
        match number(cell) {
            Ok(v) => Ok(v * c.factor),
            Err(found) => Err(err(
                Some(view.cell_ref(r, c.col)),
                if is_blank(cell) { InterchangeErrorKind::EmptyCell } else { InterchangeErrorKind::NotANumber },
                format!("expected a number for column `{}`, found {found}", c.header),
            )),
        }
    };
    for r in first..=last {
        let t = value(r, &time)?;
        if let Some(&prev) = table.time.last() {
            if t < prev {
                return Err(err(
                    Some(view.cell_ref(r, time.col)),
                    InterchangeErrorKind::DecreasingTime,
                    format!("expected increasing (non-decreasing) time: {t} s follows {prev} s"),
                ));
            }
        }
        let mut q = Joints::zeros();
        for (j, c) in joint_cols.iter().enumerate() {
            q[j] = value(r, c)?;
        }
        let mut f = Vector3::zeros();
        for (k, c) in force_cols.iter().enumerate() {
            f[k] = value(r, c)?;
        }
        table.time.push(t);
        table.q.push(q);
        table.force.push(f);
    }
    Ok(table)
}

fn is_blank(cell: &Data) -> bool {
    match cell {
        Data::Empty => true,
        Data::String(s) => s.trim().is_empty(),
        _ => false,
    }
}

/// The finite number in a cell, or a description of what was found instead.
fn number(cell: &Data) -> Result<f64, String> {
    let v = match cell {
        Data::Float(f) => *f,
        Data::Int(i) => *i as f64,
        Data::String(s) if s.trim().is_empty() => return Err("an empty cell".to_string()),
        Data::String(s) => match s.trim().parse::<f64>() {
            Ok(v) => v,
            Err(_) => return Err(format!("text \"{s}\"")),
        },
        Data::Empty => return Err("an empty cell".to_string()),
        Data::Bool(b) => return Err(format!("the boolean {}", if *b { "TRUE" } else { "FALSE" })),
        Data::DateTime(d) => return Err(format!("a date/time ({})", d.as_f64())),
        Data::DateTimeIso(s) => return Err(format!("a date/time \"{s}\"")),
        Data::DurationIso(s) => return Err(format!("a duration \"{s}\"")),
        Data::Error(e) => return Err(format!("the error value {e}")),
    };
    if v.is_finite() { Ok(v) } else { Err(format!("the non-finite value {v}")) }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::outputs::atomic_write::tests::test_dir;
    use approx::assert_relative_eq;
    use rust_xlsxwriter::Workbook;

    /// Writes a user-style workbook: a title row, a blank row, then `headers`, then `rows`.
    fn write_user_book(path: &Path, sheet: &str, headers: &[&str], rows: &[Vec<Option<Data>>]) {
        // An extra sheet: before the data sheet when that one is named `process` (found by
        // name), after it otherwise (the first sheet is used).
        let notes_first = sheet.eq_ignore_ascii_case("process");
        let mut wb = Workbook::new();
        if notes_first {
            wb.add_worksheet().set_name("notes").unwrap().write_string(0, 0, "ignore me").unwrap();
        }
        let ws = wb.add_worksheet();
        ws.set_name(sheet).unwrap();
        ws.write_string(0, 0, "Process 7 exported from CAM").unwrap();
        for (c, h) in headers.iter().enumerate() {
            ws.write_string(2, c as u16, *h).unwrap();
        }
        for (r, row) in rows.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                let (r, c) = (3 + r as u32, c as u16);
                match v {
                    Some(Data::Float(f)) => ws.write_number(r, c, *f).unwrap(),
                    Some(Data::String(s)) => ws.write_string(r, c, s.as_str()).unwrap(),
                    Some(Data::Bool(b)) => ws.write_boolean(r, c, *b).unwrap(),
                    _ => ws,
                };
            }
        }
        if !notes_first {
            wb.add_worksheet().set_name("notes").unwrap().write_string(0, 0, "ignore me").unwrap();
        }
        wb.save(path).unwrap();
    }

    fn num_row(vals: &[f64]) -> Vec<Option<Data>> {
        vals.iter().map(|v| Some(Data::Float(*v))).collect()
    }

    const USER_HEADERS: [&str; 11] = [
        "Time (s)", "J1 [rad]", "J2 [rad]", "J3 [rad]", "J4 [rad]", "J5 [rad]", "J6 [rad]", "comment", "Fx [kN]", "Fy [kN]",
        "Fz [kN]",
    ];

    #[test]
    fn interchange_reads_user_headers_and_converts() {
        let dir = test_dir("ic-user");
        let path = dir.join("user.xlsx");
        let mut rows = vec![
            num_row(&[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.0, 0.1, -0.2, 0.35]),
            num_row(&[0.5, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 0.0, 1.0, 2.0, 3.0]),
            num_row(&[0.5, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ];
        // Comment column holds text, number stored as text in a data column.
        rows[1][7] = Some(Data::String("note".into()));
        rows[2][3] = Some(Data::String(" 2.5 ".into()));
        // Trailing empty rows (cells with only spaces) are ignored.
        rows.push(vec![Some(Data::String("  ".into())); 11]);
        write_user_book(&path, "Process", &USER_HEADERS, &rows);
        let t = read_interchange(&path).unwrap();
        assert_eq!(t.len(), 3);
        assert_eq!(t.time, vec![0.0, 0.5, 0.5]);
        assert_relative_eq!(t.q[1], Joints::new(1.1, 1.2, 1.3, 1.4, 1.5, 1.6), epsilon = 1e-15);
        assert_relative_eq!(t.q[2][2], 2.5, epsilon = 1e-15);
        assert_relative_eq!(t.force[0], Vector3::new(100.0, -200.0, 350.0), epsilon = 1e-9);
        assert_relative_eq!(t.force[1], Vector3::new(1000.0, 2000.0, 3000.0), epsilon = 1e-9);

        // Other spellings: t [ms], q1..q6 [deg], F_x (N); "T" with an angle unit is joint 6.
        let headers =
            ["t [ms]", "q1 [deg]", "q2 [deg]", "q3 [deg]", "q4 [deg]", "q5 [deg]", "T (deg)", "F_x (N)", "Force Y [N]", "fz [n]"];
        write_user_book(&path, "Sheet1", &headers, &[num_row(&[1500.0, 90.0, 0.0, 0.0, 0.0, 0.0, 180.0, 1.0, 2.0, 3.0])]);
        let t = read_interchange(&path).unwrap();
        assert_relative_eq!(t.time[0], 1.5, epsilon = 1e-15);
        assert_relative_eq!(t.q[0][0], std::f64::consts::FRAC_PI_2, epsilon = 1e-15);
        assert_relative_eq!(t.q[0][5], std::f64::consts::PI, epsilon = 1e-15);
        assert_eq!(t.force[0], Vector3::new(1.0, 2.0, 3.0));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn interchange_error_text_in_number_column() {
        let dir = test_dir("ic-text");
        let path = dir.join("user.xlsx");
        let mut rows = vec![num_row(&[0.0; 11]); 5];
        for (i, r) in rows.iter_mut().enumerate() {
            r[0] = Some(Data::Float(i as f64));
        }
        rows[3][2] = Some(Data::String("abc".into())); // sheet row 7, column C
        write_user_book(&path, "process", &USER_HEADERS, &rows);
        let e = read_interchange(&path).unwrap_err();
        assert_eq!(e.kind, InterchangeErrorKind::NotANumber);
        assert_eq!(e.cell.as_deref(), Some("process!C7"));
        assert_eq!(e.sheet.as_deref(), Some("process"));
        let msg = e.to_string();
        assert!(msg.contains("user.xlsx"), "{msg}");
        assert!(msg.contains("process!C7"), "{msg}");
        assert!(msg.contains("expected a number"), "{msg}");
        assert!(msg.contains("J2 [rad]"), "{msg}");
        assert!(msg.contains("\"abc\""), "{msg}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn interchange_error_missing_column() {
        let dir = test_dir("ic-missing");
        let path = dir.join("user.xlsx");
        let headers = &USER_HEADERS[..10]; // no Fz
        write_user_book(&path, "process", headers, &[num_row(&[0.0; 10])]);
        let e = read_interchange(&path).unwrap_err();
        assert_eq!(e.kind, InterchangeErrorKind::MissingColumn);
        assert_eq!(e.cell.as_deref(), Some("process!A3:J3"));
        assert!(e.to_string().contains("Fz [N]"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn interchange_errors_blank_cell_time_units() {
        let dir = test_dir("ic-errors");
        let path = dir.join("user.xlsx");
        let base = || {
            let mut rows = vec![num_row(&[0.0; 11]); 4];
            for (i, r) in rows.iter_mut().enumerate() {
                r[0] = Some(Data::Float(i as f64));
            }
            rows
        };
        // Blank cell in the middle of the data: sheet row 5 (third data row), column J (Fy).
        let mut rows = base();
        rows[1][9] = None;
        write_user_book(&path, "process", &USER_HEADERS, &rows);
        let e = read_interchange(&path).unwrap_err();
        assert_eq!((e.kind, e.cell.as_deref()), (InterchangeErrorKind::EmptyCell, Some("process!J5")));

        // A whole blank row in the middle is an error too.
        let mut rows = base();
        rows[2] = vec![None; 11];
        write_user_book(&path, "process", &USER_HEADERS, &rows);
        let e = read_interchange(&path).unwrap_err();
        assert_eq!((e.kind, e.cell.as_deref()), (InterchangeErrorKind::EmptyCell, Some("process!A6")));

        // Decreasing time.
        let mut rows = base();
        rows[3][0] = Some(Data::Float(1.5));
        write_user_book(&path, "process", &USER_HEADERS, &rows);
        let e = read_interchange(&path).unwrap_err();
        assert_eq!((e.kind, e.cell.as_deref()), (InterchangeErrorKind::DecreasingTime, Some("process!A7")));
        assert!(e.to_string().contains("increasing"), "{e}");

        // A boolean is not a number.
        let mut rows = base();
        rows[0][1] = Some(Data::Bool(true));
        write_user_book(&path, "process", &USER_HEADERS, &rows);
        let e = read_interchange(&path).unwrap_err();
        assert_eq!((e.kind, e.cell.as_deref()), (InterchangeErrorKind::NotANumber, Some("process!B4")));

        // A joint header without unit.
        let mut headers = USER_HEADERS;
        headers[4] = "J4";
        write_user_book(&path, "process", &headers, &base());
        let e = read_interchange(&path).unwrap_err();
        assert_eq!((e.kind, e.cell.as_deref()), (InterchangeErrorKind::Unit, Some("process!E3")));
        assert!(e.to_string().contains("[deg] or [rad]"), "{e}");

        // A force in degrees.
        let mut headers = USER_HEADERS;
        headers[8] = "Fx [deg]";
        write_user_book(&path, "process", &headers, &base());
        let e = read_interchange(&path).unwrap_err();
        assert_eq!((e.kind, e.cell.as_deref()), (InterchangeErrorKind::Unit, Some("process!I3")));

        // Duplicate column.
        let mut headers = USER_HEADERS;
        headers[7] = "q1 [deg]";
        write_user_book(&path, "process", &headers, &base());
        let e = read_interchange(&path).unwrap_err();
        assert_eq!((e.kind, e.cell.as_deref()), (InterchangeErrorKind::DuplicateColumn, Some("process!H3")));

        // No data below the header.
        write_user_book(&path, "process", &USER_HEADERS, &[]);
        let e = read_interchange(&path).unwrap_err();
        assert_eq!(e.kind, InterchangeErrorKind::NoData);

        // No header at all.
        write_user_book(&path, "process", &["a", "b"], &base());
        let e = read_interchange(&path).unwrap_err();
        assert_eq!(e.kind, InterchangeErrorKind::NoHeader);

        // Not a workbook / missing file.
        std::fs::write(&path, b"not a zip").unwrap();
        assert_eq!(read_interchange(&path).unwrap_err().kind, InterchangeErrorKind::Open);
        let e = read_interchange(&dir.join("absent.xlsx")).unwrap_err();
        assert_eq!(e.kind, InterchangeErrorKind::Open);
        assert!(e.to_string().contains("absent.xlsx"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn interchange_cell_reference_helpers() {
        assert_eq!(column_letters(0), "A");
        assert_eq!(column_letters(25), "Z");
        assert_eq!(column_letters(26), "AA");
        assert_eq!(column_letters(701), "ZZ");
        assert_eq!(column_letters(702), "AAA");
        assert_eq!(sheet_ref("process"), "process");
        assert_eq!(sheet_ref("my sheet"), "'my sheet'");
        assert_eq!(sheet_ref("it's"), "'it''s'");
        assert_eq!(split_header("Time (s)"), ("Time", Some("s")));
        assert_eq!(split_header(" J1 [rad] "), ("J1", Some("rad")));
        assert_eq!(split_header("J1"), ("J1", None));
        assert_eq!(split_header("J1 []"), ("J1", None));
    }
}
