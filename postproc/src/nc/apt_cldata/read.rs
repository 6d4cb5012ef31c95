//! APT CLDATA reader: statements (continuation lines, text statements) -> modal state (units,
//! feed, spindle, tool axis, pending circle) -> motions, handed to a sink (the motion model, or
//! the writer).

use super::lex::{Kind, Stmt, Tok, is_blank, word_at};
use super::{INCH, MAX_ERRORS, MAX_MOTIONS, MAX_STATEMENT_LINES, MAX_WARNINGS, MM};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use crate::nc::{Feed, FrameId, Interpolation, Motion, NcOptions, SourceFile, SourceSpan, Target};
use nalgebra::{Rotation3, Unit, Vector3};

// ---------------------------------------------------------------------------------------------
// Statements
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
pub(super) struct Fedrat {
    pub(super) index: usize,
    pub(super) value: f64,
    pub(super) per_rev: bool,
    /// Length unit of the value [m].
    pub(super) unit: f64,
    pub(super) num: (usize, usize),
    pub(super) stmt: (usize, usize),
    pub(super) line_no: usize,
}

/// A pending MOVARC / CIRCLE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Circle {
    pub(super) centre: Vector3<f64>,
    pub(super) axis: Vector3<f64>,
    pub(super) radius: f64,
    pub(super) stmt: (usize, usize),
    pub(super) line_start: usize,
    pub(super) line_no: usize,
    pub(super) nums: [(usize, usize); 7],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Word {
    Goto,
    From,
    Godlta,
}

/// A motion as read, with what the writer needs (offsets are bytes of the file).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct AptMotion {
    pub(super) index: usize,
    pub(super) word: Word,
    pub(super) rapid: bool,
    pub(super) stmt: (usize, usize),
    pub(super) line_no: usize,
    /// Where statements for this motion are inserted: the start of its first line (the MOVARC's
    /// for circular motions).
    pub(super) insert_at: usize,
    /// Leading blanks of that line.
    pub(super) indent: (usize, usize),
    pub(super) start: Vector3<f64>,
    pub(super) end: Vector3<f64>,
    pub(super) axis_start: Vector3<f64>,
    pub(super) axis_end: Vector3<f64>,
    pub(super) axis_default: bool,
    pub(super) circle: Option<Circle>,
    pub(super) sweep: f64,
    /// A full circle or a height change along the axis above a tenth of the chord tolerance.
    pub(super) helical: bool,
    pub(super) nums: [(usize, usize); 6],
    pub(super) count: usize,
    pub(super) feed: Feed,
    pub(super) fedrat: Option<Fedrat>,
    pub(super) inch: bool,
    pub(super) tool: Option<u32>,
    pub(super) length: f64,
}

pub(super) trait AptSink {
    fn fedrat(&mut self, _f: &Fedrat) {}
    fn motion(&mut self, m: &AptMotion);
    fn tlaxis(&mut self, _nums: &[(usize, usize); 3], _v: &Vector3<f64>, _line_no: usize) {}
}

pub(super) struct Reader<'a, 's> {
    file: &'a SourceFile,
    pub(super) text: &'a str,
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
    pub(super) stop: bool,
    pub(super) toks: Vec<Tok>,
    /// Lexing problems of the current statement, reported only if it is interpreted.
    pub(super) lex_errors: Vec<(usize, usize, usize, String)>,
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

    pub(super) fn err_tok(&mut self, t: &Tok, message: String) {
        self.diag(Severity::Error, t.line_no, t.line_start, t.start, message);
    }

    pub(super) fn err_stmt(&mut self, s: &Stmt, message: String) {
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

pub(super) fn read(files: &[SourceFile], options: &NcOptions, sink: &mut dyn AptSink) -> Result<Vec<Diagnostic>, Diagnostics> {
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
pub(super) struct ParseSink {
    pub(super) motions: Vec<Motion>,
}

fn unit_axis(v: &Vector3<f64>) -> Unit<Vector3<f64>> {
    Unit::try_new(*v, 1e-12).unwrap_or(Vector3::z_axis())
}

/// Point of a circular motion at fraction `t` of its sweep (radius and height linear).
pub(super) fn circle_point(start: &Vector3<f64>, end: &Vector3<f64>, c: &Circle, sweep: f64, t: f64) -> Vector3<f64> {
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
