//! APT CLDATA (cutter-location text files as CAM systems write them) as an [`NcDialect`].
//!
//! # Reading
//! A statement is a major word, optionally `/` and comma-separated parameters (numbers or
//! minor words). Words are case-insensitive; blanks are free everywhere (`GOTO / x, y, z`); a
//! line ending in `$` continues on the next line; `$$` starts a comment to the end of the line.
//! `PARTNO`, `PPRINT`, `INSERT`, `REMARK` and `PPFUN` take the rest of their line verbatim. Every
//! statement not listed below (`CUTTER`, `COOLNT`, `MACHIN`, `SELCTL`, `CLRSRF`, ...) is kept as
//! written and not interpreted.
//! - `UNITS/MM | INCHES`: lengths of the file (before it: mm, or inch with
//!   [`NcOptions::default_units_inch`], and a warning).
//! - `MULTAX[/ON|/OFF]`: noted; a `GOTO` with six values always carries `i, j, k`.
//! - `GOTO/x,y,z[,i,j,k]`: a linear motion (rapid after `RAPID`) to the tool tip `x,y,z` with
//!   the tool axis `i,j,k` (normalized; tip toward the spindle); with three values the axis stays
//!   (initially +Z, or the last `TLAXIS/i,j,k`). `FROM/x,y,z[,i,j,k]` is a rapid (the start
//!   point). `GODLTA/dx,dy,dz` moves by a delta, `GODLTA/d` along the tool axis.
//! - `RAPID`: the next motion is a rapid ([`Feed::Maximum`]).
//! - `FEDRAT/f[,MMPM|MMPR|IPM|IPR]` (minor word before or after the number): mm/min, mm per
//!   spindle revolution, inch/min, inch/rev; without a minor word, per minute in the file's units.
//!   Per revolution needs the spindle speed of `SPINDL/rpm[,RPM][,CLW|CCLW]` (`SPINDL/OFF` or a
//!   surface speed `SMM`/`SFM` make it an error). Feeds become [`Feed::Tcp`].
//! - `MOVARC/xc,yc,zc,i,j,k,r` (or `CIRCLE/...` with the same first seven values): the next
//!   `GOTO` moves on the circle with centre `xc,yc,zc`, axis `i,j,k` and radius `r`, turning
//!   right-handed about the axis (counter-clockwise seen from its tip; the CL convention of
//!   ISO 4343 / the CAM CL outputs) by up to a full turn: [`Interpolation::Circular`] (via = the
//!   point at half the sweep) or, with a height change along the axis or a full circle,
//!   [`Interpolation::Helical`]. Start and end must lie at the radius (within 1e-6 r plus the
//!   chord tolerance).
//! - `LOADTL/n`: the tool of the following motions (`FrameId::Number(n)`).
//! - `FINI` (or `END`): the end; text after it is ignored with a warning.
//! - Errors: `CYCLE` (other than `CYCLE/OFF`: its GOTOs would be hole positions) and APT source
//!   motion statements (`GOFWD`, `GOLFT`, `INDIRV`, `TLON`, ...) that are not cutter locations.
//!   `CUTCOM` gives a warning (compensation not applied).
//! - CLDATA has no frame: every target is in the part frame, `FrameId::Number(0)`.
//! - Spans: `statement` = the `GOTO` statement (all its lines), `target_span` = its parameters,
//!   `feed_span` = the number of the `FEDRAT` in force.
//!
//! # Writing
//! Text outside the edits is kept byte for byte; new statements are written as a copy of the
//! statement they stand for (the `FEDRAT` in force, the `GOTO` being split, its `MOVARC`) with
//! only the numbers changed, so spacing, case and continuation style follow the file; numbers
//! keep the decimals of the number they replace (at least 3 for mm, 4 for inch, 6 for axes).
//! - `FeedEdit::Set(v)`: the `FEDRAT` in force is replaced if this motion is its first user,
//!   else a `FEDRAT` (in the same minor unit) is inserted before the motion (before its `MOVARC`);
//!   the next motion that used the old one gets a copy of it inserted before it.
//! - `FeedEdit::Split`: `GOTO`s (after a copy of the `MOVARC` for circular motions) are inserted
//!   before the motion, each after a `FEDRAT` with its feed where it changes; tool axes by slerp.
//!   Rapids, `FROM`, `GODLTA` and full circles cannot be split (error).
//! - `FeedEdit::Corrected` (compensation): `GOTO`s to the corrected points are inserted like a
//!   split's, the motion's own `GOTO` goes to the corrected end, and the `MOVARC` of a circular
//!   motion becomes a `$$` comment (the corrected points are not on a circle: straight GOTOs).
//!   A `GODLTA` right after a corrected motion is an error (it would carry the correction).
//! - `placement`: CLDATA has no frame statement, so every `GOTO`/`FROM` (position and axis),
//!   `GODLTA` delta, `MOVARC` centre and axis and `TLAXIS` is transformed by `old^-1 * new`. A
//!   rotation that tilts the tool axis of motions without `i,j,k` (3-axis files) is an error.
//! - `max_lines_per_file`: CLDATA files are not paged (CLDATA has no subprogram call): a file
//!   longer than the limit is an error.

mod lex;

#[cfg(test)]
mod tests;

use super::gcode_program::{FText, NumberStyle, check_segments, error_at, ftext, slerp_axis};
use super::text_edit::{TextEdit, apply_edits, line_end_of};
use super::{
    DialectKind, Feed, FeedEdit, FrameId, Interpolation, Motion, NcDialect, NcOptions, NcProgram, ProgramEdits, SourceFile,
    SourceSpan, Target,
};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use lex::{Kind, Stmt, Tok, is_blank, word_at};
use nalgebra::{Isometry3, Point3, Rotation3, Unit, Vector3};

const MM: f64 = 1e-3;
const INCH: f64 = 25.4e-3;
/// The reader stops after this many errors.
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept.
pub const MAX_WARNINGS: usize = 200;
/// Most lines of one statement (continuations).
pub const MAX_STATEMENT_LINES: usize = 1000;
/// Most parameters of one statement.
pub const MAX_PARAMETERS: usize = 10_000;
/// Most motions of one file.
pub const MAX_MOTIONS: usize = 20_000_000;

/// APT CLDATA dialect (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
pub struct AptCldata;

impl NcDialect for AptCldata {
    fn kind(&self) -> DialectKind {
        DialectKind::AptCldata
    }

    fn parse(&self, files: Vec<SourceFile>, options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        let mut sink = ParseSink::default();
        let lines: usize = files.iter().map(|f| f.text.bytes().filter(|&b| b == b'\n').count() + 1).sum();
        sink.motions.reserve(lines.min(2_000_000));
        let warnings = read(&files, options, &mut sink)?;
        Ok(NcProgram { dialect: DialectKind::AptCldata, files, motions: sink.motions, frames: Vec::new(), warnings })
    }

    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        rewrite(program, edits, options)
    }
}

/// Parse `data` (lossy UTF-8) as one CLDATA file; on success, rewriting with no edits must give
/// the input back (panics otherwise: for fuzzing).
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data).into_owned();
    let files = vec![SourceFile { name: "fuzz.cl".into(), path: None, text }];
    let options = NcOptions::default();
    if let Ok(p) = AptCldata.parse(files.clone(), &options) {
        assert!(p.motions.iter().all(|m| match &m.target {
            Target::ToolAxis { position, axis } => position.iter().all(|c| c.is_finite()) && (axis.norm() - 1.0).abs() < 1e-9,
            _ => false,
        }));
        assert_eq!(AptCldata.rewrite(&p, &ProgramEdits::default(), &options).ok(), Some(files));
        assert_eq!(text_edits(&p, &ProgramEdits::default(), &options).map(|e| e.len()), Ok(0));
    }
}

// ---------------------------------------------------------------------------------------------
// Statements and tokens
// ---------------------------------------------------------------------------------------------

/// Statements whose parameters are the rest of the line, verbatim.
const TEXT_WORDS: [&str; 5] = ["PARTNO", "PPRINT", "INSERT", "REMARK", "PPFUN"];
/// Statements this reader interprets (their syntax is checked).
const INTERPRETED: [&str; 15] = [
    "GOTO", "FROM", "GODLTA", "RAPID", "FEDRAT", "SPINDL", "UNITS", "MULTAX", "LOADTL", "MOVARC", "CIRCLE", "TLAXIS", "FINI",
    "END", "CYCLE",
];
/// APT source motion statements (not cutter locations).
const SOURCE_MOTIONS: [&str; 13] =
    ["GOFWD", "GOLFT", "GORGT", "GOBACK", "GOUP", "GODOWN", "INDIRV", "INDIRP", "TLLFT", "TLRGT", "TLON", "PSIS", "AUTOPS"];

/// What a feed rate statement says.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fedrat {
    index: usize,
    value: f64,
    per_rev: bool,
    /// Length unit of the value [m].
    unit: f64,
    num: (usize, usize),
    stmt: (usize, usize),
    line_no: usize,
}

/// A pending MOVARC / CIRCLE.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Circle {
    centre: Vector3<f64>,
    axis: Vector3<f64>,
    radius: f64,
    stmt: (usize, usize),
    line_start: usize,
    line_no: usize,
    nums: [(usize, usize); 7],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Word {
    Goto,
    From,
    Godlta,
}

/// A motion as read, with what the writer needs (offsets are bytes of the file).
#[derive(Debug, Clone, PartialEq)]
struct AptMotion {
    index: usize,
    word: Word,
    rapid: bool,
    stmt: (usize, usize),
    line_no: usize,
    /// Where statements for this motion are inserted: the start of its first line (the MOVARC's
    /// for circular motions).
    insert_at: usize,
    /// Leading blanks of that line.
    indent: (usize, usize),
    start: Vector3<f64>,
    end: Vector3<f64>,
    axis_start: Vector3<f64>,
    axis_end: Vector3<f64>,
    axis_default: bool,
    circle: Option<Circle>,
    sweep: f64,
    /// A full circle or a height change along the axis above a tenth of the chord tolerance.
    helical: bool,
    nums: [(usize, usize); 6],
    count: usize,
    feed: Feed,
    fedrat: Option<Fedrat>,
    inch: bool,
    tool: Option<u32>,
    length: f64,
}

trait AptSink {
    fn fedrat(&mut self, _f: &Fedrat) {}
    fn motion(&mut self, m: &AptMotion);
    fn tlaxis(&mut self, _nums: &[(usize, usize); 3], _v: &Vector3<f64>, _line_no: usize) {}
}

struct Reader<'a, 's> {
    file: &'a SourceFile,
    text: &'a str,
    options: &'a NcOptions,
    sink: &'s mut dyn AptSink,
    errors: Vec<Diagnostic>,
    warnings: Vec<Diagnostic>,
    dropped: usize,
    warned: Vec<&'static str>,
    inch: bool,
    units_seen: bool,
    /// MULTAX/ON seen (informative: six-value GOTOs always carry the axis).
    multax: bool,
    pos: Vector3<f64>,
    axis: Vector3<f64>,
    axis_given: bool,
    rapid_next: bool,
    circle: Option<Circle>,
    fedrat: Option<Fedrat>,
    fed_count: usize,
    spindle: Option<f64>,
    spindle_note: Option<&'static str>,
    tool: Option<u32>,
    motions: usize,
    ended: Option<usize>,
    stop: bool,
    toks: Vec<Tok>,
    /// Lexing problems of the current statement, reported only if it is interpreted.
    lex_errors: Vec<(usize, usize, usize, String)>,
}

/// `x > min` (false for NaN).
fn above(x: f64, min: f64) -> bool {
    x > min
}

impl<'a, 's> Reader<'a, 's> {
    fn diag(&mut self, severity: Severity, line_no: usize, line_start: usize, offset: usize, message: String) {
        if self.stop && severity == Severity::Error {
            return;
        }
        let text = self.text;
        let line_end = text[line_start.min(text.len())..].find('\n').map_or(text.len(), |i| line_start + i);
        let line = text.get(line_start..line_end).unwrap_or("");
        let mut o = offset.clamp(line_start, line_end);
        while !text.is_char_boundary(o) {
            o -= 1;
        }
        let column = text.get(line_start..o).map_or(1, |s| s.chars().count() + 1);
        let d = Diagnostic::new(severity, &self.file.name, line_no, column, line, message);
        match severity {
            Severity::Error => {
                self.errors.push(d);
                if self.errors.len() >= MAX_ERRORS {
                    let msg = format!("too many errors ({MAX_ERRORS}): the rest of the file is not checked");
                    self.errors.push(Diagnostic::error(&self.file.name, line_no, 0, line, msg));
                    self.stop = true;
                }
            }
            Severity::Warning if self.warnings.len() < MAX_WARNINGS => self.warnings.push(d),
            Severity::Warning => self.dropped += 1,
        }
    }

    fn err_tok(&mut self, t: &Tok, message: String) {
        self.diag(Severity::Error, t.line_no, t.line_start, t.start, message);
    }

    fn err_stmt(&mut self, s: &Stmt, message: String) {
        self.diag(Severity::Error, s.line_no, s.line_start, s.start, message);
    }

    fn warn_once(&mut self, key: &'static str, s: &Stmt, message: String) {
        if !self.warned.contains(&key) {
            self.warned.push(key);
            self.diag(Severity::Warning, s.line_no, s.line_start, s.start, format!("{message} (reported once)"));
        }
    }

    fn unit(&self) -> f64 {
        if self.inch { INCH } else { MM }
    }

    fn run(&mut self) {
        let text = self.text;
        let bytes = text.as_bytes();
        let mut pos = if text.starts_with('\u{feff}') { 3 } else { 0 };
        let mut line_no = 0;
        while pos <= text.len() && !self.stop {
            // One statement: its first line, then continuations.
            let mut stmt = Stmt::default();
            self.toks.clear();
            self.lex_errors.clear();
            let mut lines = 0;
            let mut first = true;
            let mut text_stmt = false;
            loop {
                let line_start = pos;
                let line_end = text[pos..].find('\n').map_or(text.len(), |i| pos + i);
                pos = line_end + 1;
                line_no += 1;
                lines += 1;
                let content_end = if line_end > line_start && bytes[line_end - 1] == b'\r' { line_end - 1 } else { line_end };
                if first {
                    let (ws, we) = word_at(bytes, line_start);
                    let ws = ws.min(content_end);
                    stmt = Stmt { start: ws, end: ws, line_no, line_start };
                    let word = &text[ws..we.min(content_end).max(ws)];
                    text_stmt = TEXT_WORDS.iter().any(|w| w.eq_ignore_ascii_case(word));
                    if let Some(end_line) = self.ended {
                        let rest = text[line_start..content_end].trim();
                        if !rest.is_empty() && !rest.starts_with("$$") {
                            let msg = format!("text after FINI on line {end_line} is ignored");
                            self.diag(Severity::Warning, line_no, line_start, ws, msg);
                            self.stop = true;
                        }
                        break;
                    }
                }
                if text_stmt {
                    stmt.end = content_end;
                    break;
                }
                let mut end = text[line_start..content_end].find("$$").map_or(content_end, |i| line_start + i);
                while end > line_start && is_blank(bytes[end - 1]) {
                    end -= 1;
                }
                let continued = end > line_start && bytes[end - 1] == b'$';
                let content = if continued { end - 1 } else { end };
                self.tokenize(line_start, content, line_no, line_start);
                if let Some(t) = self.toks.last() {
                    stmt.end = t.end;
                }
                first = false;
                if !continued || pos > text.len() {
                    break;
                }
                if lines >= MAX_STATEMENT_LINES {
                    self.err_stmt(
                        &stmt,
                        format!(
                            "statement continued over more than {MAX_STATEMENT_LINES} lines: expected a final line without '$'"
                        ),
                    );
                    break;
                }
            }
            if self.ended.is_some() || self.stop {
                continue;
            }
            if text_stmt {
                continue;
            }
            self.statement(&stmt);
        }
        if let Some(c) = self.circle {
            let s = Stmt { start: c.stmt.0, end: c.stmt.1, line_no: c.line_no, line_start: c.line_start };
            self.err_stmt(&s, "MOVARC without a following GOTO: expected the GOTO to the arc's end point".into());
        }
    }

    fn statement(&mut self, stmt: &Stmt) {
        let first = self.toks.first().copied();
        let Some(first) = first.filter(|t| t.kind == Kind::Word && t.start == stmt.start) else {
            if first.is_some() || !self.lex_errors.is_empty() {
                self.err_stmt(stmt, "expected a major word (GOTO, FEDRAT, RAPID, ...) at the start of the statement".into());
            }
            return;
        };
        // The major word in upper case, without allocating (longer words are not interpreted).
        let mut buf = [0u8; 8];
        let raw = self.text.as_bytes().get(first.start..first.end).unwrap_or(&[]);
        let len = if raw.len() <= buf.len() { raw.len() } else { 0 };
        for (d, c) in buf.iter_mut().zip(raw.iter().take(len)) {
            *d = c.to_ascii_uppercase();
        }
        let word = std::str::from_utf8(&buf[..len]).unwrap_or("");
        if INTERPRETED.contains(&word) && !self.lex_errors.is_empty() {
            for (line_no, line_start, offset, msg) in std::mem::take(&mut self.lex_errors) {
                self.diag(Severity::Error, line_no, line_start, offset, msg);
            }
            // The statement is not used; a pending RAPID or MOVARC would apply to the wrong motion.
            if matches!(word, "GOTO" | "FROM" | "GODLTA") {
                self.rapid_next = false;
                self.circle = None;
            }
            return;
        }
        match word {
            "GOTO" | "FROM" | "GODLTA" => self.motion_statement(stmt, word),
            "RAPID" => self.rapid_next = true,
            "FEDRAT" => self.fedrat_statement(stmt),
            "SPINDL" => self.spindle_statement(stmt),
            "UNITS" => {
                let Some(p) = self.params(stmt) else { return };
                match p.first() {
                    Some(t) if self.word_is(t, "MM") => self.inch = false,
                    Some(t) if self.word_is(t, "INCHES") || self.word_is(t, "INCH") => self.inch = true,
                    _ => {
                        self.err_stmt(stmt, "UNITS: expected MM or INCHES".into());
                        return;
                    }
                }
                self.units_seen = true;
            }
            "MULTAX" => {
                let Some(p) = self.params(stmt) else { return };
                self.multax = !p.first().is_some_and(|t| self.word_is(t, "OFF"));
            }
            "LOADTL" => {
                let Some(p) = self.params(stmt) else { return };
                match p.first().map(|t| t.kind) {
                    Some(Kind::Num(n)) if (0.0..1e9).contains(&n) && n.fract() == 0.0 => self.tool = Some(n as u32),
                    _ => self.err_stmt(stmt, "LOADTL: expected the tool number first".into()),
                }
            }
            "MOVARC" | "CIRCLE" => self.circle_statement(stmt, word),
            "TLAXIS" => {
                let Some(p) = self.params(stmt) else { return };
                let Some(v) = self.numbers(stmt, p.get(..3.min(p.len())).unwrap_or(&[]), "TLAXIS", &[3]) else { return };
                let a = Vector3::new(v[0].0, v[1].0, v[2].0);
                if !above(a.norm(), 1e-9) {
                    self.err_stmt(stmt, "TLAXIS of zero length: expected a direction".into());
                    return;
                }
                self.axis = a.normalize();
                self.axis_given = true;
                let nums = [v[0].1, v[1].1, v[2].1];
                let axis = self.axis;
                self.sink.tlaxis(&nums, &axis, stmt.line_no);
            }
            "FINI" | "END" => self.ended = Some(stmt.line_no),
            "CYCLE" => {
                let Some(p) = self.params(stmt) else { return };
                if !p.first().is_some_and(|t| self.word_is(t, "OFF")) {
                    self.err_stmt(
                        stmt,
                        "CYCLE is not supported: its GOTOs would be hole positions; expected the cycle expanded into GOTOs"
                            .into(),
                    );
                }
            }
            "CUTCOM" => self.warn_once(
                "CUTCOM",
                stmt,
                "CUTCOM cutter compensation is not applied: the toolpath is the cutter location data".into(),
            ),
            w if SOURCE_MOTIONS.contains(&w) => {
                self.err_stmt(
                    stmt,
                    format!("{w} is an APT source motion statement, not cutter location data: expected GOTO statements"),
                );
            }
            _ => {}
        }
    }

    fn fedrat_statement(&mut self, stmt: &Stmt) {
        let Some(p) = self.params(stmt) else { return };
        let mut value = None;
        let (mut per_rev, mut unit) = (false, self.unit());
        for t in &p {
            match t.kind {
                Kind::Num(v) if value.is_none() => value = Some((v, (t.start, t.end))),
                Kind::Word if self.word_is(t, "MMPM") => (per_rev, unit) = (false, MM),
                Kind::Word if self.word_is(t, "IPM") => (per_rev, unit) = (false, INCH),
                Kind::Word if self.word_is(t, "MMPR") => (per_rev, unit) = (true, MM),
                Kind::Word if self.word_is(t, "IPR") => (per_rev, unit) = (true, INCH),
                _ => {
                    let w = self.text.get(t.start..t.end).unwrap_or("").to_owned();
                    self.err_tok(t, format!("FEDRAT: unexpected '{w}': expected a feed and MMPM, MMPR, IPM or IPR"));
                    return;
                }
            }
        }
        let Some((v, num)) = value else {
            self.err_stmt(stmt, "FEDRAT without a feed: expected FEDRAT/f[,MMPM|MMPR]".into());
            return;
        };
        if v < 0.0 {
            self.err_stmt(stmt, format!("negative feed {v}: expected a positive feed"));
            return;
        }
        let f =
            Fedrat { index: self.fed_count, value: v, per_rev, unit, num, stmt: (stmt.start, stmt.end), line_no: stmt.line_no };
        self.fed_count += 1;
        self.fedrat = Some(f);
        self.sink.fedrat(&f);
    }

    fn spindle_statement(&mut self, stmt: &Stmt) {
        let Some(p) = self.params(stmt) else { return };
        let mut speed = None;
        let mut note = None;
        for t in &p {
            match t.kind {
                Kind::Num(v) if speed.is_none() => speed = Some(v),
                Kind::Word if self.word_is(t, "OFF") => note = Some("SPINDL/OFF"),
                Kind::Word if self.word_is(t, "SMM") || self.word_is(t, "SFM") => note = Some("a surface speed (SMM/SFM)"),
                Kind::Word => {}
                _ => {}
            }
        }
        match (speed, note) {
            (_, Some(n)) => {
                self.spindle = None;
                self.spindle_note = Some(n);
            }
            (Some(v), None) if v >= 0.0 => {
                self.spindle = Some(v);
                self.spindle_note = None;
            }
            (Some(v), None) => self.err_stmt(stmt, format!("negative spindle speed {v}: expected rpm >= 0")),
            (None, None) => {}
        }
    }

    fn circle_statement(&mut self, stmt: &Stmt, word: &str) {
        let Some(p) = self.params(stmt) else { return };
        if p.len() < 7 {
            self.err_stmt(stmt, format!("{word} has {} values: expected centre x, y, z, axis i, j, k and radius", p.len()));
            return;
        }
        let Some(v) = self.numbers(stmt, &p[..7], word, &[7]) else { return };
        let unit = self.unit();
        let centre = Vector3::new(v[0].0, v[1].0, v[2].0) * unit;
        let axis = Vector3::new(v[3].0, v[4].0, v[5].0);
        let radius = v[6].0 * unit;
        if !above(axis.norm(), 1e-9) {
            self.err_tok(&p[3], format!("{word} axis of zero length: expected a direction"));
            return;
        }
        if !above(radius, 0.0) {
            self.err_tok(&p[6], format!("{word} radius {}: expected a positive radius", v[6].0));
            return;
        }
        let mut nums = [(0, 0); 7];
        for (n, x) in nums.iter_mut().zip(&v) {
            *n = x.1;
        }
        self.circle = Some(Circle {
            centre,
            axis: axis.normalize(),
            radius,
            stmt: (stmt.start, stmt.end),
            line_start: stmt.line_start,
            line_no: stmt.line_no,
            nums,
        });
    }

    fn motion_statement(&mut self, stmt: &Stmt, word: &str) {
        let Some(p) = self.params(stmt) else { return };
        let w = match word {
            "GOTO" => Word::Goto,
            "FROM" => Word::From,
            _ => Word::Godlta,
        };
        let counts: &[usize] = if w == Word::Godlta { &[1, 3] } else { &[3, 6] };
        let Some(v) = self.numbers(stmt, &p, word, counts) else {
            self.rapid_next = false;
            self.circle = None;
            return;
        };
        let unit = self.unit();
        let start = self.pos;
        let axis_start = self.axis;
        let mut axis_end = axis_start;
        let end = match (w, v.len()) {
            (Word::Godlta, 1) => start + axis_start * v[0].0 * unit,
            (Word::Godlta, _) => start + Vector3::new(v[0].0, v[1].0, v[2].0) * unit,
            (_, n) => {
                if n == 6 {
                    let a = Vector3::new(v[3].0, v[4].0, v[5].0);
                    if !above(a.norm(), 1e-9) {
                        self.err_tok(&p[3], format!("{word} tool axis i, j, k of zero length: expected a direction"));
                        return;
                    }
                    axis_end = a.normalize();
                }
                Vector3::new(v[0].0, v[1].0, v[2].0) * unit
            }
        };
        if !end.iter().all(|c| c.is_finite()) {
            self.err_stmt(stmt, "position out of range: expected finite coordinates".into());
            return;
        }
        let axis_default = !self.axis_given && v.len() != 6;
        if v.len() == 6 {
            self.axis_given = true;
        }
        let rapid = std::mem::take(&mut self.rapid_next) || w == Word::From;
        let circle = self.circle.take();
        if circle.is_some() && w != Word::Goto {
            self.err_stmt(stmt, format!("MOVARC followed by {word}: expected the GOTO to the arc's end point"));
            return;
        }
        self.pos = end;
        self.axis = axis_end;
        // Arc geometry.
        let mut sweep = 0.0;
        let mut helical = false;
        let mut length = (end - start).norm();
        if let Some(c) = &circle {
            let a = c.axis;
            let radial = |q: &Vector3<f64>| {
                let d = q - c.centre;
                d - a * d.dot(&a)
            };
            let (us, ue) = (radial(&start), radial(&end));
            let tol = 1e-6 * c.radius + self.options.chord_tolerance;
            if (us.norm() - c.radius).abs() > tol || (ue.norm() - c.radius).abs() > tol {
                let msg = format!(
                    "arc start ({:.4}) and end ({:.4}) are not at the MOVARC radius {:.4}: expected both on the circle",
                    us.norm() / unit,
                    ue.norm() / unit,
                    c.radius / unit
                );
                self.err_stmt(stmt, msg);
                return;
            }
            let s = a.dot(&us.cross(&ue)).atan2(us.dot(&ue)).rem_euclid(std::f64::consts::TAU);
            sweep = if s < 1e-12 { std::f64::consts::TAU } else { s };
            helical = sweep >= std::f64::consts::TAU - 1e-9 || a.dot(&(end - start)).abs() > 0.1 * self.options.chord_tolerance;
            length = (0.5 * (us.norm() + ue.norm()) * sweep).hypot(a.dot(&(end - start)));
        }
        let (feed, fedrat) = if rapid {
            (Feed::Maximum, self.fedrat)
        } else {
            let Some(f) = self.fedrat else {
                self.err_stmt(
                    stmt,
                    format!("{word} feed motion without a feed rate: expected a FEDRAT statement before it (or RAPID)"),
                );
                return;
            };
            if !above(f.value, 0.0) {
                self.err_stmt(stmt, "feed rate is zero: expected a positive FEDRAT before this motion".into());
                return;
            }
            let v = if f.per_rev {
                match (self.spindle, self.spindle_note) {
                    (Some(s), None) if s > 0.0 => f.value * f.unit * s / 60.0,
                    (_, note) => {
                        let why = note.unwrap_or("no spindle speed");
                        self.err_stmt(
                            stmt,
                            format!("FEDRAT per revolution (MMPR/IPR) with {why}: expected SPINDL/rpm,RPM before this motion"),
                        );
                        return;
                    }
                }
            } else {
                f.value * f.unit / 60.0
            };
            (Feed::Tcp(v), Some(f))
        };
        if self.motions >= MAX_MOTIONS {
            self.err_stmt(stmt, format!("more than {MAX_MOTIONS} motions: expected a shorter file"));
            self.stop = true;
            return;
        }
        if !self.units_seen && self.motions == 0 {
            let unit = if self.inch { "inch" } else { "mm" };
            let msg = format!(
                "no UNITS statement before the first motion: lengths are taken in {unit} (the default_units_inch option)"
            );
            self.diag(Severity::Warning, stmt.line_no, stmt.line_start, stmt.start, msg);
        }
        let insert_at = circle.as_ref().map_or(stmt.line_start, |c| c.line_start);
        let b = self.text.as_bytes();
        let mut ws = insert_at;
        while ws < b.len() && (b[ws] == b' ' || b[ws] == b'\t') {
            ws += 1;
        }
        let mut nums = [(0, 0); 6];
        for (n, x) in nums.iter_mut().zip(&v) {
            *n = x.1;
        }
        let m = AptMotion {
            index: self.motions,
            word: w,
            rapid,
            stmt: (stmt.start, stmt.end),
            line_no: stmt.line_no,
            insert_at,
            indent: (insert_at, ws),
            start,
            end,
            axis_start,
            axis_end,
            axis_default,
            circle,
            sweep,
            helical,
            nums,
            count: v.len(),
            feed,
            fedrat,
            inch: self.inch,
            tool: self.tool,
            length,
        };
        self.motions += 1;
        self.sink.motion(&m);
    }
}

fn read(files: &[SourceFile], options: &NcOptions, sink: &mut dyn AptSink) -> Result<Vec<Diagnostic>, Diagnostics> {
    let Some(file) = files.first() else {
        return Err(Diagnostics(vec![Diagnostic::error("(no file)", 0, 0, "", "no CLDATA file given")]));
    };
    if files.len() > 1 {
        let msg = "a CLDATA program is one file: expected exactly one file";
        return Err(Diagnostics(vec![Diagnostic::error(&files[1].name, 0, 0, "", msg)]));
    }
    if !(options.chord_tolerance.is_finite() && options.chord_tolerance > 0.0) {
        let msg = format!("invalid option chord_tolerance = {}: expected a positive length in metres", options.chord_tolerance);
        return Err(Diagnostics(vec![Diagnostic::error(&file.name, 0, 0, "", msg)]));
    }
    let mut r = Reader {
        file,
        text: &file.text,
        options,
        sink,
        errors: Vec::new(),
        warnings: Vec::new(),
        dropped: 0,
        warned: Vec::new(),
        inch: options.default_units_inch,
        units_seen: false,
        multax: false,
        pos: Vector3::zeros(),
        axis: Vector3::z(),
        axis_given: false,
        rapid_next: false,
        circle: None,
        fedrat: None,
        fed_count: 0,
        spindle: None,
        spindle_note: None,
        tool: None,
        motions: 0,
        ended: None,
        stop: false,
        toks: Vec::new(),
        lex_errors: Vec::new(),
    };
    r.run();
    if !r.errors.is_empty() {
        return Err(Diagnostics(r.errors));
    }
    if r.dropped > 0 {
        let msg = format!("{} further warnings not shown", r.dropped);
        r.warnings.push(Diagnostic::warning(&file.name, 0, 0, "", msg));
    }
    Ok(r.warnings)
}

// ---------------------------------------------------------------------------------------------
// Motions
// ---------------------------------------------------------------------------------------------

#[derive(Default)]
struct ParseSink {
    motions: Vec<Motion>,
}

fn unit_axis(v: &Vector3<f64>) -> Unit<Vector3<f64>> {
    Unit::try_new(*v, 1e-12).unwrap_or(Vector3::z_axis())
}

/// Point of a circular motion at fraction `t` of its sweep (radius and height linear).
fn circle_point(start: &Vector3<f64>, end: &Vector3<f64>, c: &Circle, sweep: f64, t: f64) -> Vector3<f64> {
    let a = c.axis;
    let radial = |q: &Vector3<f64>| {
        let d = q - c.centre;
        d - a * d.dot(&a)
    };
    let (us, ue) = (radial(start), radial(end));
    let (rs, re) = (us.norm(), ue.norm());
    let (hs, he) = ((start - c.centre).dot(&a), (end - c.centre).dot(&a));
    let rot = Rotation3::from_axis_angle(&unit_axis(&a), sweep * t);
    let u = if rs > 0.0 { us / rs } else { us };
    c.centre + a * (hs + (he - hs) * t) + rot * (u * (rs + (re - rs) * t))
}

impl AptSink for ParseSink {
    fn motion(&mut self, m: &AptMotion) {
        let axis = unit_axis(&m.axis_end);
        let interpolation = match (&m.circle, m.rapid) {
            (Some(c), _) if m.helical => Interpolation::Helical { centre: c.centre, axis: unit_axis(&c.axis), sweep: m.sweep },
            (Some(c), _) => Interpolation::Circular {
                via: Box::new(Target::ToolAxis { position: circle_point(&m.start, &m.end, c, m.sweep, 0.5), axis }),
            },
            (None, true) => Interpolation::Rapid,
            (None, false) => Interpolation::Linear,
        };
        let feed_span = match m.feed {
            Feed::Maximum => None,
            _ => m.fedrat.map(|f| SourceSpan { file: 0, start: f.num.0, end: f.num.1, line: f.line_no }),
        };
        let target_span =
            (m.count > 0).then(|| SourceSpan { file: 0, start: m.nums[0].0, end: m.nums[m.count - 1].1, line: m.line_no });
        self.motions.push(Motion {
            interpolation,
            target: Target::ToolAxis { position: m.end, axis },
            feed: m.feed,
            frame: FrameId::Number(0),
            tool: m.tool.map(FrameId::Number),
            statement: SourceSpan { file: 0, start: m.stmt.0, end: m.stmt.1, line: m.line_no },
            feed_span,
            target_span,
        });
    }
}

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

/// New texts for byte ranges.
type Replacements = Vec<((usize, usize), String)>;

/// The feed in force in the output: number text, per revolution, length unit bits.
type Key = (FText, bool, u64);

struct Writer<'p> {
    file: &'p SourceFile,
    files: &'p [SourceFile],
    edits: &'p ProgramEdits,
    eol: &'static str,
    out: Vec<TextEdit>,
    errors: Vec<Diagnostic>,
    cur: Option<Key>,
    /// `cur` before the last FEDRAT read.
    cur_before: Option<Key>,
    pending: Option<Fedrat>,
    transform: Option<Isometry3<f64>>,
    /// The last motion was corrected (its end moved): a `GODLTA` after it would carry that.
    moved: bool,
}

fn span(start: usize, end: usize) -> SourceSpan {
    SourceSpan { file: 0, start, end, line: 0 }
}

impl Writer<'_> {
    fn text(&self, a: usize, b: usize) -> &str {
        self.file.text.get(a..b).unwrap_or("")
    }

    fn key(&self, f: &Fedrat, text: Option<&str>) -> Key {
        (text.map_or(FText::Orig(0, f.num.0, f.num.1), |t| FText::New(t.to_owned())), f.per_rev, f.unit.to_bits())
    }

    /// Whether the output's feed in force is `want`.
    fn cur_is(&self, want: &Key) -> bool {
        self.cur.as_ref().is_some_and(|c| (c.1, c.2) == (want.1, want.2) && ftext(self.files, &c.0) == ftext(self.files, &want.0))
    }

    /// `v` formatted like the number at `at` (at least `min` decimals).
    fn like(&self, at: (usize, usize), v: f64, min: usize) -> String {
        NumberStyle::detect([self.text(at.0, at.1)]).unwrap_or_default().format(v, min)
    }

    /// The text `a..b` with the given number ranges replaced.
    fn replaced(&self, a: usize, b: usize, mut repl: Replacements) -> String {
        repl.sort_by_key(|r| r.0.0);
        let mut s = String::new();
        let mut pos = a;
        for ((x, y), t) in repl {
            if x < pos || y > b {
                continue;
            }
            s.push_str(self.text(pos, x));
            s.push_str(&t);
            pos = y;
        }
        s.push_str(self.text(pos, b));
        s
    }

    fn fedrat_number(&self, m: &AptMotion, f: &Fedrat, v: f64) -> Result<String, String> {
        let value = if f.per_rev {
            // The spindle speed of the motion: its feed is value * unit * rpm / 60.
            let Feed::Tcp(tcp) = m.feed else { return Err("the motion has no feed".into()) };
            let rpm = tcp * 60.0 / (f.value * f.unit);
            v * 60.0 / (rpm * f.unit)
        } else {
            v * 60.0 / f.unit
        };
        if !(value.is_finite() && value > 0.0) {
            return Err(format!("feed {v} m/s: expected a positive finite feed"));
        }
        let old = self.text(f.num.0, f.num.1);
        let text = NumberStyle::detect([old]).unwrap_or_default().format_feed(value);
        // `FEDRAT+600` (no '/') reads the sign as the separator: keep it, or the word and the
        // number would run together (`FEDRAT600`, an unknown word). Found by the fuzzer.
        Ok(if old.starts_with('+') { format!("+{text}") } else { text })
    }

    /// Statements inserted before a motion: make the feed in force `want` (a new number or the
    /// original FEDRAT `f`).
    fn feed_to(&mut self, f: &Fedrat, new: Option<&str>, indent: &str, insert: &mut String) {
        let want = self.key(f, new);
        if self.cur_is(&want) {
            return;
        }
        insert.push_str(indent);
        match new {
            Some(t) => {
                let s = self.replaced(f.stmt.0, f.stmt.1, vec![(f.num, t.to_owned())]);
                insert.push_str(&s);
            }
            None => insert.push_str(self.text(f.stmt.0, f.stmt.1)),
        }
        insert.push_str(self.eol);
        self.cur = Some(want);
    }

    /// The pending FEDRAT is `f` and this motion its first user: take `text` in place (only if
    /// it stands before `before`, unless `anywhere`).
    fn take_pending(&mut self, f: &Fedrat, text: Option<&str>, before: usize, anywhere: bool) -> bool {
        let Some(p) = self.pending else { return false };
        let Some(t) = text else { return false };
        if p.index != f.index || (p.stmt.0 >= before && !anywhere) {
            return false;
        }
        self.pending = None;
        self.out.push(TextEdit { span: span(p.num.0, p.num.1), text: t.to_owned() });
        self.cur = Some(self.key(f, Some(t)));
        true
    }

    fn transformed(&mut self, m: &AptMotion) -> Result<(AptMotion, Replacements), String> {
        let Some(t) = self.transform else { return Ok((m.clone(), Vec::new())) };
        let r = t.rotation;
        if m.axis_default && (r * Vector3::z() - Vector3::z()).norm() > 1e-9 {
            return Err("the new placement tilts the tool axis, which a motion without i, j, k cannot follow: expected a rotation about Z only, or GOTOs with tool axes".into());
        }
        let unit = if m.inch { INCH } else { MM };
        let prec = if m.inch { 4 } else { 3 };
        let p = |v: &Vector3<f64>| t.transform_point(&Point3::from(*v)).coords;
        let mut n = m.clone();
        n.start = p(&m.start);
        n.end = p(&m.end);
        n.axis_start = r * m.axis_start;
        n.axis_end = r * m.axis_end;
        let mut repl = Vec::new();
        match (m.word, m.count) {
            (Word::Godlta, 1) => {}
            (Word::Godlta, _) => {
                let d = r * (m.end - m.start);
                for k in 0..3 {
                    repl.push((m.nums[k], self.like(m.nums[k], d[k] / unit, prec)));
                }
            }
            _ => {
                for k in 0..3 {
                    repl.push((m.nums[k], self.like(m.nums[k], n.end[k] / unit, prec)));
                }
                if m.count == 6 {
                    for k in 0..3 {
                        repl.push((m.nums[3 + k], self.like(m.nums[3 + k], n.axis_end[k], 6)));
                    }
                }
            }
        }
        if let Some(c) = &m.circle {
            let mut c2 = *c;
            c2.centre = p(&c.centre);
            c2.axis = r * c.axis;
            for k in 0..3 {
                let (cs, ce) = (c.nums[k], c.nums[3 + k]);
                let centre = self.like(cs, c2.centre[k] / unit, prec);
                let axis = self.like(ce, c2.axis[k], 6);
                self.out.push(TextEdit { span: span(cs.0, cs.1), text: centre });
                self.out.push(TextEdit { span: span(ce.0, ce.1), text: axis });
            }
            n.circle = Some(c2);
        }
        Ok((n, repl))
    }

    fn motion_edit(&mut self, m: &AptMotion) -> Result<(), String> {
        let moved = std::mem::take(&mut self.moved);
        if moved && m.word == Word::Godlta {
            return Err("a GODLTA after a corrected motion would carry the correction: expected GOTO".into());
        }
        let (g, mut repl) = self.transformed(m)?;
        if let Some(FeedEdit::Corrected(segments)) = self.edits.feeds.get(&m.index) {
            self.corrected(m, &g, segments, &mut repl)?;
        }
        for (s, t) in &repl {
            self.out.push(TextEdit { span: span(s.0, s.1), text: t.clone() });
        }
        let indent = self.text(m.indent.0, m.indent.1).to_owned();
        let mut insert = String::new();
        match self.edits.feeds.get(&m.index) {
            _ if m.rapid && !self.edits.feeds.contains_key(&m.index) => {}
            None => {
                if let Some(f) = m.fedrat {
                    self.pending = self.pending.filter(|p| p.index != f.index);
                    self.feed_to(&f, None, &indent, &mut insert);
                }
            }
            Some(_) if m.rapid => return Err("a rapid motion (RAPID, FROM) has no feed to set: expected a feed motion".into()),
            Some(FeedEdit::Set(v)) => {
                let Some(f) = m.fedrat else { return Err("the motion has no FEDRAT".into()) };
                let t = self.fedrat_number(m, &f, *v)?;
                // A FEDRAT between the MOVARC and its GOTO is replaced wherever it stands.
                if !self.take_pending(&f, Some(&t), m.insert_at, true) {
                    self.feed_to(&f, Some(&t), &indent, &mut insert);
                }
            }
            Some(FeedEdit::Corrected(segments)) => {
                let Some(f) = m.fedrat else { return Err("the motion has no FEDRAT".into()) };
                let unit = if m.inch { INCH } else { MM };
                let prec = if m.inch { 4 } else { 3 };
                let r = self.transform.map_or_else(nalgebra::UnitQuaternion::identity, |t| t.rotation);
                let n = segments.len();
                let inside = f.stmt.0 > m.insert_at;
                if inside {
                    self.cur = self.cur_before.clone();
                }
                for (j, s) in segments.iter().enumerate() {
                    let t = self.fedrat_number(m, &f, s.feed)?;
                    if j == n - 1 && inside {
                        self.take_pending(&f, Some(&t), m.insert_at, true);
                        break;
                    }
                    if !(j == 0 && !inside && self.take_pending(&f, Some(&t), m.insert_at, false)) {
                        self.feed_to(&f, Some(&t), &indent, &mut insert);
                    }
                    if j == n - 1 {
                        break;
                    }
                    let (p, a) = corrected_point(m, &g, &r, s);
                    let mut gr = Vec::new();
                    for k in 0..3 {
                        gr.push((m.nums[k], self.like(m.nums[k], p[k] / unit, prec)));
                    }
                    if m.count == 6 {
                        for k in 0..3 {
                            gr.push((m.nums[3 + k], self.like(m.nums[3 + k], a[k], 6)));
                        }
                    }
                    insert.push_str(&indent);
                    let text = self.replaced(m.stmt.0, m.stmt.1, gr);
                    insert.push_str(&text);
                    insert.push_str(self.eol);
                }
            }
            Some(FeedEdit::Split(segments)) => {
                check_segments(segments)?;
                let Some(f) = m.fedrat else { return Err("the motion has no FEDRAT".into()) };
                if m.word != Word::Goto {
                    return Err("only GOTO motions can be split (not FROM or GODLTA)".into());
                }
                if m.circle.is_some() && m.sweep >= std::f64::consts::TAU - 1e-9 {
                    return Err("a full circle cannot be split: expected an arc below 360 degrees".into());
                }
                if m.length <= 1e-12 {
                    return Err("a motion of zero length cannot be split".into());
                }
                let unit = if m.inch { INCH } else { MM };
                let prec = if m.inch { 4 } else { 3 };
                let n = segments.len();
                // The FEDRAT in force stands between the MOVARC and the GOTO: it applies to the
                // last piece and takes its feed; the pieces before get FEDRATs of their own.
                let inside = f.stmt.0 > m.insert_at;
                if inside {
                    // At the insertion point that FEDRAT is not read yet.
                    self.cur = self.cur_before.clone();
                }
                for (j, s) in segments.iter().enumerate() {
                    let fr = s.end_fraction.min(1.0);
                    let t = self.fedrat_number(m, &f, s.feed)?;
                    if j == n - 1 && inside {
                        self.take_pending(&f, Some(&t), m.insert_at, true);
                        break;
                    }
                    if !(j == 0 && !inside && self.take_pending(&f, Some(&t), m.insert_at, false)) {
                        self.feed_to(&f, Some(&t), &indent, &mut insert);
                    }
                    if j == n - 1 {
                        break;
                    }
                    let p = match &g.circle {
                        Some(c) => circle_point(&g.start, &g.end, c, m.sweep, fr),
                        None => g.start + (g.end - g.start) * fr,
                    };
                    if let Some(c) = &g.circle {
                        insert.push_str(&indent);
                        let mut cr = Vec::new();
                        for k in 0..3 {
                            cr.push((c.nums[k], self.like(c.nums[k], c.centre[k] / unit, prec)));
                            cr.push((c.nums[3 + k], self.like(c.nums[3 + k], c.axis[k], 6)));
                        }
                        let text = if self.transform.is_some() {
                            self.replaced(c.stmt.0, c.stmt.1, cr)
                        } else {
                            self.text(c.stmt.0, c.stmt.1).to_owned()
                        };
                        insert.push_str(&text);
                        insert.push_str(self.eol);
                    }
                    let mut gr = Vec::new();
                    for k in 0..3 {
                        gr.push((m.nums[k], self.like(m.nums[k], p[k] / unit, prec)));
                    }
                    if m.count == 6 {
                        let a = slerp_axis(&g.axis_start, &g.axis_end, fr);
                        for k in 0..3 {
                            gr.push((m.nums[3 + k], self.like(m.nums[3 + k], a[k], 6)));
                        }
                    }
                    insert.push_str(&indent);
                    let text = self.replaced(m.stmt.0, m.stmt.1, gr);
                    insert.push_str(&text);
                    insert.push_str(self.eol);
                }
            }
        }
        if !insert.is_empty() {
            self.out.push(TextEdit { span: span(m.insert_at, m.insert_at), text: insert });
        }
        Ok(())
    }
}

impl Writer<'_> {
    /// `FeedEdit::Corrected`: the checks, the motion's own GOTO to the corrected end (in
    /// `repl`), and the MOVARC of a circular motion turned into a comment (the motion becomes
    /// straight GOTOs).
    fn corrected(
        &mut self,
        m: &AptMotion,
        g: &AptMotion,
        segments: &[super::CorrectedSegment],
        repl: &mut Replacements,
    ) -> Result<(), String> {
        super::check_corrected_segments(segments)?;
        if m.rapid {
            return Err("a rapid motion (RAPID, FROM) cannot be corrected: expected a feed motion".into());
        }
        if m.word != Word::Goto {
            return Err("only GOTO motions can be corrected (not FROM or GODLTA)".into());
        }
        let unit = if m.inch { INCH } else { MM };
        let prec = if m.inch { 4 } else { 3 };
        let r = self.transform.map_or_else(nalgebra::UnitQuaternion::identity, |t| t.rotation);
        let Some(last) = segments.last() else { return Ok(()) };
        let (p, a) = corrected_point(m, g, &r, last);
        repl.retain(|(s, _)| !m.nums.contains(s));
        for k in 0..3 {
            repl.push((m.nums[k], self.like(m.nums[k], p[k] / unit, prec)));
        }
        if m.count == 6 {
            for k in 0..3 {
                repl.push((m.nums[3 + k], self.like(m.nums[3 + k], a[k], 6)));
            }
        } else if (a - g.axis_end).norm() > 1e-9 {
            return Err("a rotation correction of a GOTO without i, j, k: expected a six-value GOTO".into());
        }
        if let Some(c) = &m.circle {
            let (a0, a1) = c.stmt;
            self.out.retain(|e| e.span.end <= a0 || e.span.start >= a1);
            self.out.push(TextEdit { span: span(a0, a1), text: "$$ robomach: arc compensated as straight GOTOs".into() });
        }
        self.moved = true;
        Ok(())
    }
}

/// The corrected point and tool axis of a segment end of motion `m` (`g`: its geometry as
/// written, after the placement transform of rotation `r`).
fn corrected_point(
    m: &AptMotion,
    g: &AptMotion,
    r: &nalgebra::UnitQuaternion<f64>,
    s: &super::CorrectedSegment,
) -> (Vector3<f64>, Vector3<f64>) {
    let fr = s.end_fraction.min(1.0);
    let p = match &g.circle {
        Some(c) => circle_point(&g.start, &g.end, c, m.sweep, fr),
        None => g.start + (g.end - g.start) * fr,
    };
    let a = if g.circle.is_some() { g.axis_end } else { slerp_axis(&g.axis_start, &g.axis_end, fr) };
    (p + r * s.correction.translation, r * s.correction.rotation * r.inverse() * a)
}

impl AptSink for Writer<'_> {
    fn fedrat(&mut self, f: &Fedrat) {
        self.pending = Some(*f);
        self.cur_before = self.cur.take();
        self.cur = Some(self.key(f, None));
    }

    fn motion(&mut self, m: &AptMotion) {
        if let Err(msg) = self.motion_edit(m)
            && self.errors.len() < MAX_ERRORS
        {
            self.errors.push(error_at(self.files, 0, m.stmt.0, format!("motion {}: {msg}", m.index)));
        }
    }

    fn tlaxis(&mut self, nums: &[(usize, usize); 3], v: &Vector3<f64>, _line_no: usize) {
        if let Some(t) = self.transform {
            let a = t.rotation * v;
            for k in 0..3 {
                let text = self.like(nums[k], a[k], 6);
                self.out.push(TextEdit { span: span(nums[k].0, nums[k].1), text });
            }
        }
    }
}

/// The text edits for `edits` (feeds and placement).
fn text_edits(program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<TextEdit>, Diagnostics> {
    let Some(file) = program.files.first() else { return Ok(Vec::new()) };
    let mut w = Writer {
        file,
        files: &program.files,
        edits,
        eol: line_end_of(&file.text),
        out: Vec::new(),
        errors: Vec::new(),
        cur: None,
        cur_before: None,
        pending: None,
        transform: edits.placement.map(|p| p.old_frame.inverse() * p.new_frame),
        moved: false,
    };
    read(&program.files, options, &mut w)?;
    let count = program.motions.len();
    if let Some((&k, _)) = edits.feeds.range(count..).next() {
        w.errors.push(error_at(&program.files, 0, 0, format!("feed edit for motion {k}: the program has {count} motions")));
    }
    if w.errors.is_empty() { Ok(w.out) } else { Err(Diagnostics(w.errors)) }
}

fn rewrite(program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    let files = &program.files;
    let out = if edits.feeds.is_empty() && edits.placement.is_none() {
        files.clone()
    } else {
        let e = text_edits(program, edits, options)?;
        apply_edits(files, &e)
            .map_err(|e| Diagnostics(vec![error_at(files, 0, 0, format!("internal error writing the file: {e}"))]))?
    };
    if let Some(n) = edits.max_lines_per_file
        && let Some(f) = out.iter().find(|f| f.text.split_inclusive('\n').count() > n)
    {
        let lines = f.text.split_inclusive('\n').count();
        let msg = format!(
            "the CLDATA file has {lines} lines, more than max_lines_per_file = {n}: CLDATA files are not paged (CLDATA has no subprogram call); expected no line limit for APT"
        );
        return Err(Diagnostics(vec![Diagnostic::error(&f.name, 0, 0, "", msg)]));
    }
    Ok(out)
}
