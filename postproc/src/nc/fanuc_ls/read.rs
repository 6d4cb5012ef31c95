//! Fanuc LS reader: files -> [`LsFile`]s (statements over physical lines, `/POS` entries) ->
//! execution with calls inlined -> motions and frames. The [`Analysis`] keeps what the writer and
//! the paging need.

use super::lex::{
    Tok, byte, decimals_of, digits_end, eq_ic, ident_end, is_blank, is_ident, next_tok, number_end, parse_f64, parse_u32,
    skip_blanks, skip_ws, starts_ic,
};
use super::{INCH, MAX_CALL_DEPTH, MAX_ERRORS, MAX_MOTIONS, MAX_PHYSICAL_LINES, MAX_STEPS, MAX_WARNINGS, MM};
use crate::diagnostics::{Diagnostic, Severity};
use crate::nc::text_edit::line_end_of;
use crate::nc::{ArmConfiguration, Feed, FrameDefinition, FrameId, Interpolation, Motion, SourceFile, SourceSpan, Target};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use robomach::deviation::Configuration;
use robomach::robot::Joints;
use std::collections::{BTreeMap, HashMap, HashSet};

// =============================================================================================
// Diagnostics
// =============================================================================================

#[derive(Debug, Default)]
pub(crate) struct Diags {
    pub errors: Vec<Diagnostic>,
    warnings: Vec<Diagnostic>,
    more_errors: usize,
    more_warnings: usize,
    /// Line starts of the texts diagnosed so far (keyed by address and length), so that each
    /// diagnostic costs a binary search, not a scan of the file.
    line_starts: HashMap<(usize, usize), Vec<usize>>,
}

impl Diags {
    fn push(&mut self, severity: Severity, file: &str, text: &str, at: usize, message: String) {
        let full = match severity {
            Severity::Error => self.errors.len() >= MAX_ERRORS,
            Severity::Warning => self.warnings.len() >= MAX_WARNINGS,
        };
        if full {
            match severity {
                Severity::Error => self.more_errors += 1,
                Severity::Warning => self.more_warnings += 1,
            }
            return;
        }
        let key = (text.as_ptr() as usize, text.len());
        let starts = self.line_starts.entry(key).or_insert_with(|| {
            std::iter::once(0).chain(text.bytes().enumerate().filter(|&(_, c)| c == b'\n').map(|(i, _)| i + 1)).collect()
        });
        let d = diagnostic_at(severity, file, text, starts, at, message);
        match severity {
            Severity::Error => self.errors.push(d),
            Severity::Warning => self.warnings.push(d),
        }
    }
    pub fn error(&mut self, file: &str, text: &str, at: usize, message: impl Into<String>) {
        self.push(Severity::Error, file, text, at, message.into());
    }
    fn warn(&mut self, file: &str, text: &str, at: usize, message: impl Into<String>) {
        self.push(Severity::Warning, file, text, at, message.into());
    }
    pub fn general_error(&mut self, file: &str, message: impl Into<String>) {
        if self.errors.len() < MAX_ERRORS {
            self.errors.push(Diagnostic::error(file, 0, 0, "", message));
        } else {
            self.more_errors += 1;
        }
    }
    pub fn finish(mut self) -> (Vec<Diagnostic>, Vec<Diagnostic>) {
        if self.more_errors > 0 {
            let file = self.errors.last().map(|d| d.file.clone()).unwrap_or_default();
            self.errors.push(Diagnostic::error(&file, 0, 0, "", format!("{} more errors not shown", self.more_errors)));
        }
        if self.more_warnings > 0 {
            let file = self.warnings.last().map(|d| d.file.clone()).unwrap_or_default();
            self.warnings.push(Diagnostic::warning(&file, 0, 0, "", format!("{} more warnings not shown", self.more_warnings)));
        }
        (self.errors, self.warnings)
    }
}

/// A diagnostic at byte `at` of `text` with the line starts `starts` of `text`.
fn diagnostic_at(severity: Severity, file: &str, text: &str, starts: &[usize], at: usize, message: String) -> Diagnostic {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let line = starts.partition_point(|&s| s <= at).max(1);
    let start = starts.get(line - 1).copied().unwrap_or(0).min(at);
    let end = text[at..].find('\n').map_or(text.len(), |p| at + p);
    let column = text[start..at].chars().count() + 1;
    Diagnostic::new(severity, file, line, column, &text[start..end], message)
}

// =============================================================================================
// File model
// =============================================================================================

/// Hasher for small integer keys (position numbers): a multiply, no SipHash.
#[derive(Debug, Default, Clone, Copy)]
struct IntHasher(u64);

impl std::hash::Hasher for IntHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn write_u32(&mut self, n: u32) {
        self.0 = u64::from(n).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

type IntMap<V> = HashMap<u32, V, std::hash::BuildHasherDefault<IntHasher>>;

/// Position number -> entry index: a table while the numbers are dense (the usual 1, 2, 3, ...:
/// lookups in program order then touch memory in order), a hash map for the rest.
#[derive(Debug, Clone, Default)]
struct PosIndex {
    dense: Vec<u32>,
    sparse: IntMap<usize>,
}

impl PosIndex {
    fn get(&self, n: u32) -> Option<usize> {
        match self.dense.get(n as usize) {
            Some(&i) if i != u32::MAX => Some(i as usize),
            Some(_) => None,
            None => self.sparse.get(&n).copied(),
        }
    }
    fn contains(&self, n: u32) -> bool {
        self.get(n).is_some()
    }
    /// Insert `n -> i` (`n` not yet present).
    fn insert(&mut self, n: u32, i: usize, entries: usize) {
        let k = n as usize;
        // Dense up to a few times the number of entries: no huge table from one big number.
        if k < self.dense.len() || (k < 4 * entries + 4096 && self.sparse.is_empty()) {
            if k >= self.dense.len() {
                self.dense.resize(k + 1, u32::MAX);
            }
            self.dense[k] = u32::try_from(i).unwrap_or(u32::MAX);
        } else {
            self.sparse.insert(n, i);
        }
    }
}

/// Speed units of motion statements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SpeedUnit {
    Percent,
    MmPerSec,
    CmPerMin,
    InchPerMin,
    DegPerSec,
    Sec,
    Msec,
}

const UNITS: [(SpeedUnit, &str); 7] = [
    (SpeedUnit::Percent, "%"),
    (SpeedUnit::MmPerSec, "mm/sec"),
    (SpeedUnit::CmPerMin, "cm/min"),
    (SpeedUnit::InchPerMin, "inch/min"),
    (SpeedUnit::DegPerSec, "deg/sec"),
    (SpeedUnit::Sec, "sec"),
    (SpeedUnit::Msec, "msec"),
];

impl SpeedUnit {
    pub fn index(self) -> usize {
        self as usize
    }
    /// Metres per second of one unit, for TCP speeds.
    pub fn tcp_factor(self) -> Option<f64> {
        match self {
            SpeedUnit::MmPerSec => Some(MM),
            SpeedUnit::CmPerMin => Some(10.0 * MM / 60.0),
            SpeedUnit::InchPerMin => Some(INCH / 60.0),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(crate) enum Speed {
    /// A constant: `num` is the number's bytes, `end` the end of the unit.
    Value { unit: SpeedUnit, value: f64, num: (usize, usize), end: usize },
    /// `max_speed`.
    Max { span: (usize, usize) },
    /// `R[n]` (+ unit) or a named speed.
    Register { span: (usize, usize) },
}

impl Speed {
    pub fn span(&self) -> (usize, usize) {
        match *self {
            Speed::Value { num, end, .. } => (num.0, end),
            Speed::Max { span } | Speed::Register { span } => span,
        }
    }
    fn feed_span(&self) -> (usize, usize) {
        match *self {
            Speed::Value { num, .. } => num,
            Speed::Max { span } | Speed::Register { span } => span,
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(crate) enum PosRefKind {
    /// `P[n]`.
    P(u32),
    /// `PR[n]` (number if constant).
    Pr(Option<u32>),
    /// `P[R[n]]`.
    Indirect,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct PosRef {
    pub kind: PosRefKind,
    pub span: (usize, usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum MoveKind {
    J,
    L,
    C,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct MotionStmt {
    pub kind: MoveKind,
    pub via: Option<PosRef>,
    pub target: PosRef,
    pub speed: Speed,
    pub term: (usize, usize),
    /// Options after the termination (trimmed; empty range if none).
    pub options: (usize, usize),
}

#[derive(Debug, Clone, Copy)]
pub(crate) enum Stmt {
    Motion(MotionStmt),
    UframeNum(Option<u32>),
    UtoolNum(Option<u32>),
    UframeSet {
        frame: u32,
        pr: u32,
    },
    PrElem {
        pr: u32,
        elem: usize,
        value: Option<(f64, (usize, usize))>,
    },
    PrZero {
        pr: u32,
    },
    PrOther {
        pr: u32,
    },
    Call {
        name: (usize, usize),
    },
    Flow,
    Label,
    End,
    Other,
    /// A statement that did not parse (an error was reported).
    Bad,
}

/// One TP statement (one or more physical lines).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TpLine {
    /// First byte of its first physical line.
    pub start: usize,
    /// End of its last physical line, line end excluded.
    pub end: usize,
    /// Start of the next physical line.
    pub next: usize,
    /// 1-based file line of `start`.
    pub line_no: usize,
    /// The `:` after the number.
    pub colon: usize,
    /// The number, if written.
    pub number: Option<u32>,
    /// The final `;`.
    pub semicolon: usize,
    pub stmt: Stmt,
}

/// A `/POS` value: end of its `=`, start and end of the number.
pub(crate) type Field = (usize, usize, usize);

/// A known element of a position register: value and the span of the constant that set it
/// (`None`: zero from `PR[k]=LPOS-LPOS`).
type PrElement = (f64, Option<(usize, usize)>);

#[derive(Debug, Clone, Copy)]
pub(crate) enum PosData {
    /// X, Y, Z [mm], W, P, R [deg] and where each value is written.
    Cart { v: [f64; 6], fields: [Field; 6] },
    /// J1..J6 [deg].
    Joint { v: [f64; 6] },
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct PosEntry {
    pub n: u32,
    pub start: usize,
    /// End of `};`.
    pub end: usize,
    /// Start of the next line.
    pub next: usize,
    pub line_no: usize,
    /// Number (and label) inside `P[...]`.
    pub header: (usize, usize),
    uf: Option<u32>,
    ut: Option<u32>,
    /// Inside the quotes of `CONFIG : '...'`.
    config: Option<(usize, usize)>,
    pub data: PosData,
    /// Extended axes or further motion groups (not modelled).
    pub extra: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Numbering {
    /// `1:`, `2:`, ... in order.
    Sequential,
    /// Bare `:` everywhere.
    Unnumbered,
    /// Anything else (inline blocks, gaps).
    Irregular,
}

#[derive(Debug, Clone)]
pub(crate) struct LsFile {
    pub name: String,
    /// `/PROG` name bytes.
    pub prog_name: (usize, usize),
    /// `/PROG` line (start, next line start).
    pub prog_line: (usize, usize),
    /// `/MN` line (start, next line start).
    pub mn_line: Option<(usize, usize)>,
    pub line_count: Option<(usize, usize)>,
    pub lines: Vec<TpLine>,
    /// `/POS` line (start, next line start).
    pub pos_line: Option<(usize, usize)>,
    pub entries: Vec<PosEntry>,
    index: PosIndex,
    /// `/END` line (start, next line start).
    pub end_line: Option<(usize, usize)>,
    pub max_p: u32,
    pub speed_decimals: [usize; 7],
    pub omit_leading_zero: bool,
    pub numbering: Numbering,
    pub line_end: &'static str,
}

impl LsFile {
    pub fn name_upper(&self, text: &str) -> String {
        text.get(self.prog_name.0..self.prog_name.1).unwrap_or("").to_ascii_uppercase()
    }
    pub fn entry(&self, n: u32) -> Option<&PosEntry> {
        self.index.get(n).and_then(|i| self.entries.get(i))
    }
}

// =============================================================================================
// File parser
// =============================================================================================

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Section {
    None,
    Prog,
    Attr,
    Appl,
    Mn,
    Pos,
    End,
    Unknown,
}

/// A statement or entry being collected over physical lines.
#[derive(Debug, Clone, Copy)]
struct Pending {
    start: usize,
    line_no: usize,
    colon: usize,
    number: Option<u32>,
    lines: usize,
}

fn parse_file(name: &str, text: &str, d: &mut Diags) -> LsFile {
    // `name` is also `f.name`; helpers take it as `&str` to avoid clones per line.
    let b = text.as_bytes();
    let mut f = LsFile {
        name: name.to_owned(),
        prog_name: (0, 0),
        prog_line: (0, 0),
        mn_line: None,
        line_count: None,
        lines: Vec::new(),
        pos_line: None,
        entries: Vec::new(),
        index: PosIndex::default(),
        end_line: None,
        max_p: 0,
        speed_decimals: [0; 7],
        omit_leading_zero: false,
        numbering: Numbering::Sequential,
        line_end: line_end_of(text),
    };
    // A typical motion is a 30-byte statement and a 200-byte position entry.
    f.lines.reserve(text.len() / 256);
    f.entries.reserve(text.len() / 256);
    let mut section = Section::None;
    let mut pending: Option<Pending> = None;
    let mut entry: Option<Pending> = None;
    let mut seen_prog = false;
    let mut pos = if text.starts_with('\u{feff}') { 3 } else { 0 };
    let mut line_no = 0;
    while pos < b.len() {
        if d.errors.len() >= MAX_ERRORS {
            break;
        }
        line_no += 1;
        let lf = text[pos..].find('\n').map_or(b.len(), |p| pos + p);
        let next = if lf < b.len() { lf + 1 } else { b.len() };
        let end = if lf > pos && b[lf - 1] == b'\r' { lf - 1 } else { lf };
        let start = pos;
        pos = next;
        let i = skip_blanks(b, start, end);
        // Section headers.
        if i < end && b[i] == b'/' && byte(b, i + 1).is_ascii_uppercase() {
            if let Some(p) = pending.take() {
                d.error(name, text, p.start, "statement without its closing ` ;`: expected the line to end with ';'");
            }
            if let Some(e) = entry.take() {
                d.error(name, text, e.start, "position entry without its closing `};`");
            }
            let kw_end = ident_end(b, i + 1, end);
            let kw = &b[i + 1..kw_end];
            let new = match kw {
                b"PROG" => Section::Prog,
                b"ATTR" => Section::Attr,
                b"APPL" => Section::Appl,
                b"MN" => Section::Mn,
                b"POS" => Section::Pos,
                b"END" => Section::End,
                _ => Section::Unknown,
            };
            if !seen_prog && new != Section::Prog {
                d.error(name, text, i, "expected `/PROG name` as the first line of a Fanuc .LS program");
                seen_prog = true;
            }
            match new {
                Section::Prog => {
                    if seen_prog {
                        d.error(name, text, i, "a second /PROG: expected one program per file");
                    }
                    seen_prog = true;
                    let s = skip_blanks(b, kw_end, end);
                    let e = ident_end(b, s, end);
                    if e == s {
                        d.error(name, text, s, "expected the program name after /PROG");
                    }
                    f.prog_name = (s, e);
                    f.prog_line = (start, next);
                }
                Section::Mn => f.mn_line = Some((start, next)),
                Section::Pos => f.pos_line = Some((start, next)),
                Section::End => f.end_line = Some((start, next)),
                Section::Unknown => d.warn(name, text, i, "unknown section: kept as it is"),
                _ => {}
            }
            section = new;
            continue;
        }
        if !seen_prog && i < end {
            d.error(name, text, i, "expected `/PROG name` as the first line of a Fanuc .LS program");
            seen_prog = true;
        }
        match section {
            Section::Attr if starts_ic(&b[i..end], "LINE_COUNT") => {
                let j = skip_blanks(b, i + 10, end);
                let k = skip_blanks(b, j + 1, end);
                let e = digits_end(b, k, end);
                if byte(b, j) == b'=' && e > k {
                    f.line_count = Some((k, e));
                } else {
                    d.warn(name, text, i, "LINE_COUNT without a number: it is not updated");
                }
            }
            Section::Mn => {
                mn_physical_line(&mut f, name, text, d, start, end, next, line_no, &mut pending);
            }
            Section::Pos => {
                if i == end && entry.is_none() {
                    continue;
                }
                let mut e = match entry.take() {
                    Some(e) => e,
                    None => {
                        if !(byte(b, i) == b'P' && byte(b, i + 1) == b'[') {
                            d.error(name, text, i, "expected a position entry `P[n]{ ... };` in /POS");
                            continue;
                        }
                        Pending { start, line_no, colon: 0, number: None, lines: 0 }
                    }
                };
                e.lines += 1;
                let t = text[start..end].trim_end();
                if t.ends_with(';') && t[..t.len() - 1].trim_end().ends_with('}') {
                    let close = start + t.len();
                    pos_entry(&mut f, name, text, d, e.start, close, next, e.line_no);
                } else if e.lines >= MAX_PHYSICAL_LINES {
                    d.error(name, text, e.start, "position entry without its closing `};`");
                } else {
                    entry = Some(e);
                }
            }
            Section::End if i < end => {
                d.warn(name, text, i, "text after /END is ignored");
                section = Section::Unknown;
            }
            _ => {}
        }
    }
    if let Some(p) = pending {
        d.error(name, text, p.start, "statement without its closing ` ;`: expected the line to end with ';'");
    }
    if let Some(e) = entry {
        d.error(name, text, e.start, "position entry without its closing `};`");
    }
    if !seen_prog {
        d.general_error(name, "empty file: expected a Fanuc .LS program (/PROG, /ATTR, /MN, /POS, /END)");
    } else if f.mn_line.is_none() {
        d.error(name, text, text.len(), "expected a /MN section with the program's statements");
    } else if f.end_line.is_none() {
        d.error(name, text, text.len(), "expected /END at the end of the program");
    }
    // Numbering style.
    let all_none = f.lines.iter().all(|l| l.number.is_none());
    let seq = f.lines.iter().enumerate().all(|(k, l)| l.number == u32::try_from(k + 1).ok());
    f.numbering = if f.lines.is_empty() || seq {
        Numbering::Sequential
    } else if all_none {
        Numbering::Unnumbered
    } else {
        Numbering::Irregular
    };
    // Position references.
    for li in 0..f.lines.len() {
        let l = f.lines[li];
        if let Stmt::Motion(m) = l.stmt {
            for r in m.via.iter().chain(std::iter::once(&m.target)) {
                match r.kind {
                    PosRefKind::P(n) => {
                        f.max_p = f.max_p.max(n);
                        if !f.index.contains(n) {
                            d.error(
                                name,
                                text,
                                r.span.0,
                                format!("P[{n}] is not in /POS: expected a position entry `P[{n}]{{ ... }};`"),
                            );
                        }
                    }
                    PosRefKind::Pr(_) | PosRefKind::Indirect => d.warn(
                        name,
                        text,
                        r.span.0,
                        "target from a position register: its values are not in the program, the motion is left out of the model",
                    ),
                }
            }
        }
        if matches!(l.stmt, Stmt::Other | Stmt::Bad) {
            // Disabled lines (`//L P[4] ...`) keep their positions.
            for n in p_refs(&b[l.start..l.end]) {
                f.max_p = f.max_p.max(n);
            }
        }
    }
    f
}

/// `P[n` numbers written in a statement (positions of active and disabled lines).
pub(crate) fn p_refs(b: &[u8]) -> impl Iterator<Item = u32> + '_ {
    let mut i = 0;
    std::iter::from_fn(move || {
        while i + 2 < b.len() {
            let k = i;
            i += 1;
            if b[k] == b'P' && b[k + 1] == b'[' && (k == 0 || !is_ident(b[k - 1])) {
                let e = digits_end(b, k + 2, b.len());
                if e > k + 2 {
                    if let Some(n) = std::str::from_utf8(&b[k + 2..e]).ok().and_then(|s| s.parse::<u32>().ok()) {
                        return Some(n);
                    }
                }
            }
        }
        None
    })
}

#[allow(clippy::too_many_arguments)]
fn mn_physical_line(
    f: &mut LsFile,
    name: &str,
    text: &str,
    d: &mut Diags,
    start: usize,
    end: usize,
    next: usize,
    line_no: usize,
    pending: &mut Option<Pending>,
) {
    let b = text.as_bytes();
    let i = skip_blanks(b, start, end);
    if i == end {
        return;
    }
    let c = b[i];
    if c.is_ascii_digit() {
        let e = digits_end(b, i, end);
        let j = skip_blanks(b, e, end);
        if byte(b, j) != b':' || j >= end {
            d.error(name, text, j, "expected ':' after the line number (`n:  statement ;`)");
            return;
        }
        if let Some(p) = pending.take() {
            d.error(name, text, p.start, "statement without its closing ` ;`: expected the line to end with ';'");
        }
        let number = parse_u32(text, i, e);
        if number.is_none() {
            d.error(name, text, i, "line number out of range");
        }
        *pending = Some(Pending { start, line_no, colon: j, number: number.or(Some(0)), lines: 0 });
    } else if c == b':' {
        if pending.is_none() {
            *pending = Some(Pending { start, line_no, colon: i, number: None, lines: 0 });
        }
    } else {
        if let Some(p) = pending.take() {
            d.error(name, text, p.start, "statement without its closing ` ;`: expected the line to end with ';'");
        }
        d.error(name, text, i, "expected a numbered statement `n:  ... ;` in /MN");
        return;
    }
    let Some(mut p) = pending.take() else { return };
    p.lines += 1;
    let t = text[start..end].trim_end_matches([' ', '\t']);
    if t.ends_with(';') && start + t.len() > p.colon + 1 {
        let semicolon = start + t.len() - 1;
        let stmt = match parse_stmt(text, p.colon + 1, semicolon) {
            Ok(s) => s,
            Err((at, msg)) => {
                d.error(name, text, at, msg);
                Stmt::Bad
            }
        };
        if let Stmt::Motion(m) = stmt {
            check_motion(f, name, text, d, &m);
        }
        f.lines.push(TpLine { start: p.start, end, next, line_no: p.line_no, colon: p.colon, number: p.number, semicolon, stmt });
    } else if p.lines >= MAX_PHYSICAL_LINES {
        d.error(name, text, p.start, "statement without its closing ` ;`: expected the line to end with ';'");
    } else {
        *pending = Some(p);
    }
}

/// Checks of a motion that need only the statement; records the file's speed style.
fn check_motion(f: &mut LsFile, name: &str, text: &str, d: &mut Diags, m: &MotionStmt) {
    match m.speed {
        Speed::Value { unit, num, .. } => {
            if unit == SpeedUnit::Percent && m.kind != MoveKind::J {
                d.error(
                    name,
                    text,
                    num.0,
                    "'%' is a joint speed: expected mm/sec, cm/min, inch/min, deg/sec, sec or msec for L and C motions",
                );
            }
            if let Some(s) = text.get(num.0..num.1) {
                let k = unit.index();
                f.speed_decimals[k] = f.speed_decimals[k].max(decimals_of(s));
            }
        }
        Speed::Register { span } => {
            if m.kind == MoveKind::J {
                d.warn(name, text, span.0, "speed from a register: not in the program, taken as 100% (joint motions do not cut)");
            } else {
                d.error(
                    name,
                    text,
                    span.0,
                    "speed from a register: its value is not in the program; expected a constant speed such as 25mm/sec",
                );
            }
        }
        Speed::Max { .. } => {}
    }
}

type StmtResult = Result<Stmt, (usize, String)>;

/// Parse the statement body `text[s..semi]` (after the `n:`).
fn parse_stmt(text: &str, s: usize, semi: usize) -> StmtResult {
    let b = text.as_bytes();
    let i = skip_ws(b, s, semi);
    if i >= semi {
        return Ok(Stmt::Other);
    }
    let c = b[i];
    if c == b'!' || (c == b'/' && byte(b, i + 1) == b'/') || c == b'-' {
        return Ok(Stmt::Other);
    }
    if matches!(c, b'J' | b'L' | b'C' | b'A') && i + 1 < semi && (is_blank(b[i + 1]) || b[i + 1] == b'\n') {
        let k = skip_ws(b, i + 1, semi);
        if byte(b, k) == b'P' || byte(b, k) == b'@' {
            if c == b'A' {
                return Err((i, "A (circular arc) motions are not supported: expected J, L or C".into()));
            }
            return parse_motion(text, i, semi).map(Stmt::Motion);
        }
    }
    let e = ident_end(b, i, semi);
    let word = &b[i..e];
    let rest_start = skip_blanks(b, e, semi);
    let rest_empty = skip_ws(b, e, semi) >= semi;
    if eq_ic(word, "UFRAME_NUM") || eq_ic(word, "UTOOL_NUM") {
        let frame = eq_ic(word, "UFRAME_NUM");
        if byte(b, rest_start) != b'=' {
            return Err((rest_start, format!("expected '=' after {}", if frame { "UFRAME_NUM" } else { "UTOOL_NUM" })));
        }
        let v = skip_blanks(b, rest_start + 1, semi);
        let ve = digits_end(b, v, semi);
        let value = if ve > v && skip_ws(b, ve, semi) >= semi { parse_u32(text, v, ve) } else { None };
        return Ok(if frame { Stmt::UframeNum(value) } else { Stmt::UtoolNum(value) });
    }
    if eq_ic(word, "UFRAME") && byte(b, e) == b'[' {
        if let Some(st) = parse_uframe_set(text, e, semi) {
            return Ok(st);
        }
        return Ok(Stmt::Other);
    }
    if eq_ic(word, "PR") && byte(b, e) == b'[' {
        return Ok(parse_pr_assignment(text, e, semi));
    }
    if eq_ic(word, "CALL") {
        let n = skip_blanks(b, e, semi);
        let ne = ident_end(b, n, semi);
        if ne == n {
            return Err((n, "expected a program name after CALL".into()));
        }
        return Ok(Stmt::Call { name: (n, ne) });
    }
    if ["JMP", "IF", "SELECT", "FOR", "ENDFOR"].iter().any(|k| eq_ic(word, k)) {
        return Ok(Stmt::Flow);
    }
    if eq_ic(word, "LBL") {
        return Ok(Stmt::Label);
    }
    if eq_ic(word, "END") && rest_empty {
        return Ok(Stmt::End);
    }
    Ok(Stmt::Other)
}

/// `[n]=PR[k]` after `UFRAME`.
fn parse_uframe_set(text: &str, open: usize, semi: usize) -> Option<Stmt> {
    let b = text.as_bytes();
    let n0 = skip_blanks(b, open + 1, semi);
    let n1 = digits_end(b, n0, semi);
    let frame = parse_u32(text, n0, n1)?;
    let c = skip_blanks(b, n1, semi);
    if byte(b, c) != b']' {
        return None;
    }
    let eq = skip_blanks(b, c + 1, semi);
    if byte(b, eq) != b'=' {
        return None;
    }
    let p = skip_blanks(b, eq + 1, semi);
    if !(starts_ic(&b[p..semi], "PR[")) {
        return None;
    }
    let k0 = skip_blanks(b, p + 3, semi);
    let k1 = digits_end(b, k0, semi);
    let pr = parse_u32(text, k0, k1)?;
    let close = b[k1..semi].iter().position(|&x| x == b']')? + k1;
    (skip_ws(b, close + 1, semi) >= semi).then_some(Stmt::UframeSet { frame, pr })
}

/// `PR[k,i]=value`, `PR[k]=LPOS-LPOS` or another assignment of `PR[k]`.
fn parse_pr_assignment(text: &str, open: usize, semi: usize) -> Stmt {
    let b = text.as_bytes();
    let k0 = skip_blanks(b, open + 1, semi);
    let k1 = digits_end(b, k0, semi);
    let Some(pr) = parse_u32(text, k0, k1) else { return Stmt::Other };
    let mut j = skip_blanks(b, k1, semi);
    let mut elem = None;
    if byte(b, j) == b',' {
        let e0 = skip_blanks(b, j + 1, semi);
        let e1 = digits_end(b, e0, semi);
        elem = parse_u32(text, e0, e1);
        j = skip_blanks(b, e1, semi);
    }
    if byte(b, j) == b':' {
        match b[j..semi].iter().position(|&x| x == b']') {
            Some(p) => j += p,
            None => return Stmt::Other,
        }
    }
    if byte(b, j) != b']' {
        return Stmt::Other;
    }
    let eq = skip_blanks(b, j + 1, semi);
    if byte(b, eq) != b'=' {
        return Stmt::Other; // a comparison or something else: not an assignment
    }
    let v0 = skip_blanks(b, eq + 1, semi);
    match elem {
        Some(e) if (1..=6).contains(&e) => {
            let value = number_end(b, v0, semi)
                .filter(|&v1| skip_ws(b, v1, semi) >= semi)
                .and_then(|v1| parse_f64(text, v0, v1).map(|v| (v, (v0, v1))));
            Stmt::PrElem { pr, elem: e as usize - 1, value }
        }
        Some(_) => Stmt::PrOther { pr },
        None => {
            let rest: String = text[v0..semi].chars().filter(|c| !c.is_whitespace()).collect();
            if rest.eq_ignore_ascii_case("LPOS-LPOS") { Stmt::PrZero { pr } } else { Stmt::PrOther { pr } }
        }
    }
}

fn parse_motion(text: &str, i: usize, semi: usize) -> Result<MotionStmt, (usize, String)> {
    let b = text.as_bytes();
    let kind = match b[i] {
        b'J' => MoveKind::J,
        b'L' => MoveKind::L,
        _ => MoveKind::C,
    };
    let mut j = skip_ws(b, i + 1, semi);
    if byte(b, j) == b'@' {
        j = skip_ws(b, j + 1, semi);
    }
    let first = parse_pos_ref(text, j, semi)?;
    j = skip_ws(b, first.span.1, semi);
    let (via, target) = if kind == MoveKind::C {
        let t = parse_pos_ref(text, j, semi)
            .map_err(|(at, _)| (at, "expected the end point P[n] of the circular motion after its via point".to_string()))?;
        j = skip_ws(b, t.span.1, semi);
        (Some(first), t)
    } else {
        (None, first)
    };
    let speed = parse_speed(text, j, semi)?;
    j = skip_ws(b, speed.span().1, semi);
    // Termination.
    let t0 = j;
    let mut t1 = j;
    while t1 < semi && !is_blank(b[t1]) && b[t1] != b'\n' {
        t1 += 1;
    }
    let tok = &b[t0..t1];
    if eq_ic(tok, "CNT") || eq_ic(tok, "CD") {
        // `CNT R[1]` / `CNT 100`
        let k = skip_blanks(b, t1, semi);
        let mut e = k;
        while e < semi && !is_blank(b[e]) {
            e += 1;
        }
        if e > k {
            t1 = e;
        }
    } else if !(starts_ic(tok, "FINE") || starts_ic(tok, "CNT") || starts_ic(tok, "CD")) {
        return Err((t0, "expected the termination type: FINE or CNTn (e.g. CNT100)".into()));
    }
    let o0 = skip_ws(b, t1, semi);
    let mut o1 = semi;
    while o1 > o0 && (is_blank(b[o1 - 1]) || b[o1 - 1] == b'\n') {
        o1 -= 1;
    }
    for tok in text[o0..o1].split(|c: char| c.is_whitespace()) {
        let t = tok.as_bytes();
        if eq_ic(t, "INC")
            || starts_ic(t, "Offset")
            || starts_ic(t, "Tool_Offset")
            || starts_ic(t, "VOFFSET")
            || starts_ic(t, "VTOOL")
        {
            let at = tok.as_ptr() as usize - text.as_ptr() as usize;
            return Err((at, format!("motion option `{tok}` moves the target by values not in the program: not supported")));
        }
    }
    Ok(MotionStmt { kind, via, target, speed, term: (t0, t1), options: (o0, o1.max(o0)) })
}

fn parse_pos_ref(text: &str, i: usize, end: usize) -> Result<PosRef, (usize, String)> {
    let b = text.as_bytes();
    let expected = || (i, "expected a position P[n] or PR[n]".to_string());
    let (is_pr, open) = if starts_ic(&b[i.min(end)..end], "PR[") {
        (true, i + 2)
    } else if byte(b, i) == b'P' && byte(b, i + 1) == b'[' {
        (false, i + 1)
    } else {
        return Err(expected());
    };
    // Matching `]` (registers nest: `P[R[1]]`).
    let mut depth = 0usize;
    let mut close = None;
    for (k, &c) in b[open..end].iter().enumerate() {
        match c {
            b'[' => depth += 1,
            b']' => {
                depth -= 1;
                if depth == 0 {
                    close = Some(open + k);
                    break;
                }
            }
            b'\n' => break,
            _ => {}
        }
    }
    let Some(close) = close else { return Err((open, "expected ']' closing the position reference".into())) };
    let n0 = skip_blanks(b, open + 1, close);
    let n1 = digits_end(b, n0, close);
    let number =
        if n1 > n0 && matches!(byte(b, skip_blanks(b, n1, close)), b':' | b']') { parse_u32(text, n0, n1) } else { None };
    let kind = match (is_pr, number) {
        (true, n) => PosRefKind::Pr(n),
        (false, Some(n)) => PosRefKind::P(n),
        (false, None) => {
            if n1 > n0 {
                return Err((n0, "position number out of range".into()));
            }
            PosRefKind::Indirect
        }
    };
    Ok(PosRef { kind, span: (i, close + 1) })
}

fn parse_speed(text: &str, i: usize, end: usize) -> Result<Speed, (usize, String)> {
    let b = text.as_bytes();
    let unit_err = |at: usize| (at, "expected a speed unit: %, mm/sec, cm/min, inch/min, deg/sec, sec or msec".to_string());
    let read_unit = |k: usize| -> Option<(SpeedUnit, usize)> {
        let k = skip_blanks(b, k, end);
        if byte(b, k) == b'%' {
            return Some((SpeedUnit::Percent, k + 1));
        }
        let mut e = k;
        while e < end && (b[e].is_ascii_alphabetic() || b[e] == b'/') {
            e += 1;
        }
        let w = &b[k..e];
        UNITS.iter().find(|(_, t)| eq_ic(w, t)).map(|&(u, _)| (u, e))
    };
    if let Some(n1) = number_end(b, i, end) {
        if byte(b, i) == b'-' || byte(b, i) == b'+' {
            return Err((i, "expected a positive speed".into()));
        }
        let Some((unit, e)) = read_unit(n1) else { return Err(unit_err(skip_blanks(b, n1, end))) };
        let value = parse_f64(text, i, n1).unwrap_or(0.0);
        if value <= 0.0 {
            return Err((i, "expected a positive speed".into()));
        }
        return Ok(Speed::Value { unit, value, num: (i, n1), end: e });
    }
    let e = ident_end(b, i, end);
    if e == i {
        return Err((i, "expected the speed (e.g. 25mm/sec or 100%)".into()));
    }
    let word = &b[i..e];
    if eq_ic(word, "max_speed") {
        return Ok(Speed::Max { span: (i, e) });
    }
    if eq_ic(word, "R") && byte(b, e) == b'[' {
        let Some(c) = b[e..end].iter().position(|&x| x == b']') else { return Err((e, "expected ']'".into())) };
        let after = e + c + 1;
        let stop = read_unit(after).map_or(after, |(_, u)| u);
        return Ok(Speed::Register { span: (i, stop) });
    }
    if byte(b, e) == b'[' || byte(b, e) == b'/' {
        return Err(unit_err(i));
    }
    Ok(Speed::Register { span: (i, e) })
}

#[allow(clippy::too_many_arguments)]
fn pos_entry(f: &mut LsFile, name: &str, text: &str, d: &mut Diags, start: usize, end: usize, next: usize, line_no: usize) {
    match parse_pos_entry(text, start, end) {
        Ok((e, warn)) => {
            if let Some((at, w)) = warn {
                d.warn(name, text, at, w);
            }
            if f.index.contains(e.n) {
                d.error(name, text, start, format!("P[{}] is defined twice: expected unique position numbers", e.n));
                return;
            }
            if !f.omit_leading_zero {
                if let PosData::Cart { fields, .. } = e.data {
                    let b = text.as_bytes();
                    f.omit_leading_zero =
                        fields.iter().any(|&(_, s, _)| byte(b, s) == b'.' || (byte(b, s) == b'-' && byte(b, s + 1) == b'.'));
                }
            }
            f.max_p = f.max_p.max(e.n);
            f.index.insert(e.n, f.entries.len(), f.entries.len());
            f.entries.push(PosEntry { next, line_no, ..e });
        }
        Err((at, msg)) => d.error(name, text, at, msg),
    }
}

type EntryResult = Result<(PosEntry, Option<(usize, String)>), (usize, String)>;

/// Parse `P[n(:label)]{ GP1: UF : u, UT : t, CONFIG : '...', X = .. mm, ... };` in `text[start..end]`.
fn parse_pos_entry(text: &str, start: usize, end: usize) -> EntryResult {
    let b = text.as_bytes();
    let i = skip_ws(b, start, end);
    if !(byte(b, i) == b'P' && byte(b, i + 1) == b'[') {
        return Err((i, "expected a position entry `P[n]{ ... };` in /POS".into()));
    }
    let n0 = skip_blanks(b, i + 2, end);
    let n1 = digits_end(b, n0, end);
    let Some(n) = parse_u32(text, n0, n1) else { return Err((n0, "expected the position number in P[n]".into())) };
    let Some(close) = b[n1..end].iter().position(|&x| x == b']').map(|p| n1 + p) else {
        return Err((n1, "expected ']' after the position number".into()));
    };
    let brace = skip_ws(b, close + 1, end);
    if byte(b, brace) != b'{' {
        return Err((brace, "expected '{' after P[n]".into()));
    }
    let body_end = b[..end].iter().rposition(|&x| x == b'}').unwrap_or(end);
    let mut uf = None;
    let mut ut = None;
    let mut config = None;
    let mut cart: [Option<(f64, Field)>; 6] = [None; 6];
    let mut joints: [Option<f64>; 6] = [None; 6];
    let mut extra = false;
    let mut warn = None;
    let mut group = 0u32;
    let mut k = brace + 1;
    let unexpected = |at: usize, what: &str| {
        (at, format!("unexpected `{what}` in the position: expected GP1:, UF, UT, CONFIG, X..R or J1..J6"))
    };
    while let Some((tok, s, e)) = next_tok(b, k, body_end) {
        k = e;
        let word = &text[s..e];
        match tok {
            Tok::Punct(b',') | Tok::Punct(b';') => continue,
            Tok::Ident if word.len() > 2 && starts_ic(word.as_bytes(), "GP") => {
                group = parse_u32(text, s + 2, e).unwrap_or(0);
                if let Some((Tok::Punct(b':'), _, ce)) = next_tok(b, k, body_end) {
                    k = ce;
                }
                if group != 1 {
                    extra = true;
                    if warn.is_none() {
                        warn = Some((s, format!("motion group {word} (extended axes) is ignored")));
                    }
                }
                continue;
            }
            _ => {}
        }
        if group != 1 {
            continue;
        }
        if tok != Tok::Ident {
            return Err(unexpected(s, word));
        }
        let (sep_tok, _, sep_end) = next_tok(b, k, body_end).ok_or_else(|| (e, format!("expected ':' or '=' after {word}")))?;
        k = sep_end;
        let (vt, vs, ve) = next_tok(b, k, body_end).ok_or_else(|| (sep_end, format!("expected a value after {word}")))?;
        k = ve;
        let key = match word.as_bytes() {
            w if eq_ic(w, "UF") => "UF",
            w if eq_ic(w, "UT") => "UT",
            w if eq_ic(w, "CONFIG") => "CONFIG",
            _ => "",
        };
        match (key, sep_tok) {
            ("UF", Tok::Punct(b':')) | ("UT", Tok::Punct(b':')) => {
                let v = if vt == Tok::Num { parse_u32(text, vs, ve) } else { None };
                if vt == Tok::Num && v.is_none() {
                    return Err((vs, format!("expected a frame number after {word} :")));
                }
                if key == "UF" {
                    uf = v;
                } else {
                    ut = v;
                }
            }
            ("CONFIG", Tok::Punct(b':')) => {
                if vt != Tok::Str || ve < vs + 2 {
                    return Err((vs, "expected the configuration in quotes, e.g. CONFIG : 'N U T, 0, 0, 0'".into()));
                }
                config = Some((vs + 1, ve - 1));
            }
            (_, Tok::Punct(b'=')) => {
                let w = word;
                if vt != Tok::Num {
                    return Err((vs, format!("expected a number after {word} =")));
                }
                let value = parse_f64(text, vs, ve).ok_or_else(|| (vs, "number out of range".to_string()))?;
                let (ut_tok, us, ue) =
                    next_tok(b, k, body_end).ok_or_else(|| (ve, format!("expected the unit (mm or deg) after {word}")))?;
                k = ue;
                let unit = &text[us..ue];
                let cart_index = ["X", "Y", "Z", "W", "P", "R"].iter().position(|&c| c.eq_ignore_ascii_case(w));
                if let Some(ci) = cart_index {
                    let want = if ci < 3 { "mm" } else { "deg" };
                    if ut_tok != Tok::Ident || !unit.eq_ignore_ascii_case(want) {
                        return Err((us, format!("expected the unit {want} after the value of {word}")));
                    }
                    cart[ci] = Some((value, (sep_end, vs, ve)));
                } else if let Some(ji) = w.strip_prefix(['J', 'j']).and_then(|r| r.parse::<usize>().ok()).filter(|&j| j >= 1) {
                    if ji > 6 {
                        extra = true;
                        continue;
                    }
                    if ut_tok != Tok::Ident || !unit.eq_ignore_ascii_case("deg") {
                        return Err((
                            us,
                            format!("expected the unit deg after the value of {word}: only rotary joints J1..J6 are supported"),
                        ));
                    }
                    joints[ji - 1] = Some(value);
                } else if w.starts_with(['E', 'e']) {
                    extra = true;
                    if warn.is_none() {
                        warn = Some((s, format!("extended axis {word} is ignored")));
                    }
                } else {
                    return Err(unexpected(s, word));
                }
            }
            _ => return Err(unexpected(s, word)),
        }
    }
    let data = if cart.iter().all(Option::is_some) && joints.iter().all(Option::is_none) {
        let mut v = [0.0; 6];
        let mut fields = [(0, 0, 0); 6];
        for (k, c) in cart.iter().enumerate() {
            if let Some((val, fld)) = c {
                v[k] = *val;
                fields[k] = *fld;
            }
        }
        PosData::Cart { v, fields }
    } else if joints.iter().all(Option::is_some) && cart.iter().all(Option::is_none) {
        PosData::Joint { v: joints.map(|j| j.unwrap_or(0.0)) }
    } else {
        return Err((i, format!("P[{n}] is incomplete: expected X, Y, Z, W, P, R (mm, deg) or J1..J6 (deg) in group GP1")));
    };
    let entry = PosEntry { n, start: i, end, next: end, line_no: 0, header: (n0, close), uf, ut, config, data, extra };
    Ok((entry, warn))
}

// =============================================================================================
// Execution: from statements to motions
// =============================================================================================

/// Where a motion of the model comes from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ExecMotion {
    pub file: usize,
    pub line: usize,
    /// Index of the previous motion when the start of this one is known.
    pub prev: Option<usize>,
}

/// A `UFRAME[n]=PR[k]` statement and, when all six values are constants of the file, the lines
/// that set them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct UframeSet {
    pub file: usize,
    pub line: usize,
    pub frame: u32,
    pub pr: u32,
    /// Value spans of `PR[k,1..6]=` when every element is a constant assignment.
    pub editable: Option<[(usize, usize); 6]>,
}

#[derive(Debug, Default)]
pub(crate) struct Analysis {
    pub ls: Vec<LsFile>,
    pub motions: Vec<Motion>,
    pub exec: Vec<ExecMotion>,
    pub frames: Vec<FrameDefinition>,
    pub uframe_sets: Vec<UframeSet>,
    /// First statement (file, line) in execution order that uses each user frame.
    pub first_use: BTreeMap<u32, (usize, usize)>,
    /// Position registers referenced anywhere.
    pub prs_used: HashSet<u32>,
    /// Executions of each statement, per file.
    pub exec_counts: Vec<Vec<u32>>,
    /// Motion statements left out of the model (register targets): file, line, frame in force.
    pub omitted: Vec<(usize, usize, FrameId)>,
    pub errors: Vec<Diagnostic>,
    pub warnings: Vec<Diagnostic>,
}

pub(crate) fn analyse(files: &[SourceFile]) -> Analysis {
    let mut d = Diags::default();
    let mut a = Analysis::default();
    if files.is_empty() {
        d.general_error("(none)", "no files: expected at least one Fanuc .LS program");
    }
    for sf in files {
        let f = parse_file(&sf.name, &sf.text, &mut d);
        a.ls.push(f);
    }
    if d.errors.is_empty() {
        frames_of_files(files, &mut a, &mut d);
    }
    if d.errors.is_empty() {
        execute(files, &mut a, &mut d);
    }
    let (errors, warnings) = d.finish();
    a.errors = errors;
    a.warnings = warnings;
    a
}

/// Pose from X, Y, Z [mm] and W, P, R [deg]: `R = Rz(r) Ry(p) Rx(w)`.
pub(crate) fn pose_from_xyzwpr(v: &[f64; 6]) -> Isometry3<f64> {
    let rot = UnitQuaternion::from_euler_angles(v[3].to_radians(), v[4].to_radians(), v[5].to_radians());
    Isometry3::from_parts(Translation3::new(v[0] * MM, v[1] * MM, v[2] * MM), rot)
}

/// X, Y, Z [mm], W, P, R [deg] of a pose; angles within 180 deg of `near` (the values written
/// before) so that an edit does not jump between equivalent angles.
pub(crate) fn xyzwpr_from_pose(pose: &Isometry3<f64>, near: Option<&[f64; 6]>) -> [f64; 6] {
    let t = pose.translation.vector / MM;
    let (w, p, r) = pose.rotation.euler_angles();
    let mut v = [t.x, t.y, t.z, w.to_degrees(), p.to_degrees(), r.to_degrees()];
    if let Some(n) = near {
        for k in 3..6 {
            v[k] += ((n[k] - v[k]) / 360.0).round() * 360.0;
        }
    }
    v
}

fn frames_of_files(files: &[SourceFile], a: &mut Analysis, d: &mut Diags) {
    let mut frames = Vec::new();
    let mut sets = Vec::new();
    let mut used = HashSet::new();
    for (fi, f) in a.ls.iter().enumerate() {
        let (name, text) = (&files[fi].name, &files[fi].text);
        // Per register: value and span of each element (`None` span: zero from LPOS-LPOS).
        let mut prs: HashMap<u32, [Option<PrElement>; 6]> = HashMap::new();
        for (li, l) in f.lines.iter().enumerate() {
            match l.stmt {
                Stmt::PrZero { pr } => {
                    used.insert(pr);
                    prs.insert(pr, [Some((0.0, None)); 6]);
                }
                Stmt::PrElem { pr, elem, value } => {
                    used.insert(pr);
                    let e = prs.entry(pr).or_insert([None; 6]);
                    e[elem] = value.map(|(v, s)| (v, Some(s)));
                }
                Stmt::PrOther { pr } => {
                    used.insert(pr);
                    prs.remove(&pr);
                }
                Stmt::Motion(m) => {
                    for r in m.via.iter().chain(std::iter::once(&m.target)) {
                        if let PosRefKind::Pr(Some(n)) = r.kind {
                            used.insert(n);
                        }
                    }
                }
                Stmt::UframeSet { frame, pr } => {
                    used.insert(pr);
                    let mut editable = None;
                    match prs.get(&pr).filter(|e| e.iter().all(Option::is_some)) {
                        Some(e) => {
                            let v = e.map(|x| x.map_or(0.0, |x| x.0));
                            let spans: Vec<(usize, usize)> = e.iter().filter_map(|x| x.and_then(|x| x.1)).collect();
                            editable = <[(usize, usize); 6]>::try_from(spans).ok();
                            frames.push(FrameDefinition {
                                id: frame_id(frame),
                                pose: pose_from_xyzwpr(&v),
                                span: SourceSpan { file: fi, start: l.start, end: l.end, line: l.line_no },
                            });
                        }
                        None => d.warn(
                            name,
                            text,
                            l.colon + 1,
                            format!("UFRAME[{frame}] is set from PR[{pr}] whose values are not in the program: frame {frame} is the controller's"),
                        ),
                    }
                    sets.push(UframeSet { file: fi, line: li, frame, pr, editable });
                }
                _ => {}
            }
        }
    }
    a.frames = frames;
    a.uframe_sets = sets;
    a.prs_used = used;
}

fn frame_id(n: u32) -> FrameId {
    if n == 0 { FrameId::Base } else { FrameId::Number(n) }
}

pub(crate) fn decode_config(raw: &str) -> Option<Configuration> {
    let letters = raw.split(',').next()?;
    let mut it = letters.split_whitespace();
    let (f, u, t) = (it.next()?, it.next()?, it.next()?);
    if it.next().is_some() {
        return None;
    }
    let flip = match f {
        "F" => true,
        "N" => false,
        _ => return None,
    };
    let elbow_down = match u {
        "D" => true,
        "U" => false,
        _ => return None,
    };
    let back = match t {
        "B" => true,
        "T" => false,
        _ => return None,
    };
    Some(Configuration { back, elbow_down, flip })
}

fn entry_target(text: &str, e: &PosEntry) -> Target {
    match e.data {
        PosData::Cart { v, .. } => {
            let configuration = e.config.map(|(s, t)| {
                let raw = text.get(s..t).unwrap_or("").to_owned();
                let decoded = decode_config(&raw);
                ArmConfiguration { raw, decoded }
            });
            Target::Pose { pose: pose_from_xyzwpr(&v), configuration }
        }
        PosData::Joint { v } => Target::Joints(Joints::from_fn(|i, _| v[i].to_radians())),
    }
}

#[derive(Debug, Default)]
struct ExecState {
    uframe: Option<u32>,
    utool: Option<u32>,
    /// Previous motion (index) and its Cartesian pose and frame.
    prev: Option<usize>,
    prev_pose: Option<(Isometry3<f64>, FrameId)>,
    steps: usize,
    warned_flow: Vec<bool>,
    warned_mismatch: Vec<bool>,
}

fn execute(files: &[SourceFile], a: &mut Analysis, d: &mut Diags) {
    let mut by_name: HashMap<String, usize> = HashMap::new();
    for (i, f) in a.ls.iter().enumerate() {
        by_name.entry(f.name_upper(&files[i].text)).or_insert(i);
    }
    let mut called = vec![false; a.ls.len()];
    for (i, f) in a.ls.iter().enumerate() {
        for l in &f.lines {
            if let Stmt::Call { name } = l.stmt {
                if let Some(&t) = by_name.get(&files[i].text[name.0..name.1].to_ascii_uppercase()) {
                    if t != i {
                        called[t] = true;
                    }
                }
            }
        }
    }
    let mut roots: Vec<usize> = (0..a.ls.len()).filter(|&i| !called[i]).collect();
    if roots.is_empty() && !a.ls.is_empty() {
        roots.push(0);
    }
    a.exec_counts = a.ls.iter().map(|f| vec![0; f.lines.len()]).collect();
    let statements: usize = a.ls.iter().map(|f| f.lines.iter().filter(|l| matches!(l.stmt, Stmt::Motion(_))).count()).sum();
    a.motions.reserve(statements.min(MAX_MOTIONS));
    a.exec.reserve(statements.min(MAX_MOTIONS));
    let mut st =
        ExecState { warned_flow: vec![false; a.ls.len()], warned_mismatch: vec![false; a.ls.len()], ..ExecState::default() };
    let mut warned_calls: HashSet<String> = HashSet::new();
    let mut warned_recursion = HashSet::new();
    for root in roots {
        let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
        while let Some(top) = stack.last_mut() {
            let (fi, li) = *top;
            let Some(l) = a.ls[fi].lines.get(li).copied() else {
                stack.pop();
                continue;
            };
            top.1 += 1;
            st.steps += 1;
            if let Some(c) = a.exec_counts.get_mut(fi).and_then(|v| v.get_mut(li)) {
                *c = c.saturating_add(1);
            }
            let (fname, text) = (&files[fi].name, &files[fi].text);
            if st.steps > MAX_STEPS || a.motions.len() >= MAX_MOTIONS {
                d.general_error(
                    fname,
                    "program too long (calls inlined): more than 20 million motions or 100 million statements",
                );
                return;
            }
            match l.stmt {
                Stmt::Call { name } => {
                    let upper = text[name.0..name.1].to_ascii_uppercase();
                    match by_name.get(&upper) {
                        Some(&t) => {
                            if stack.iter().any(|&(sf, _)| sf == t) {
                                if warned_recursion.insert((fi, li)) {
                                    d.error(
                                        fname,
                                        text,
                                        name.0,
                                        format!("recursive CALL of {upper}: expected calls without cycles"),
                                    );
                                }
                            } else if stack.len() >= MAX_CALL_DEPTH {
                                d.error(fname, text, name.0, format!("calls nested deeper than {MAX_CALL_DEPTH}"));
                                return;
                            } else {
                                stack.push((t, 0));
                            }
                        }
                        None => {
                            if warned_calls.insert(upper.clone()) {
                                d.warn(
                                    fname,
                                    text,
                                    name.0,
                                    format!("program {upper} is not among the files: its motions are not in the model"),
                                );
                            }
                        }
                    }
                }
                Stmt::End => {
                    stack.pop();
                }
                Stmt::Flow if !st.warned_flow[fi] => {
                    st.warned_flow[fi] = true;
                    d.warn(
                        fname,
                        text,
                        l.colon + 1,
                        "jumps and conditions are not followed: motions are taken in the order written",
                    );
                }
                Stmt::UframeNum(v) => {
                    st.uframe = v;
                    if v.is_none() {
                        d.warn(fname, text, l.colon + 1, "UFRAME_NUM from a register: motions take the UF of their positions");
                    }
                    if let Some(n) = v.filter(|&n| n > 0) {
                        a.first_use.entry(n).or_insert((fi, li));
                    }
                }
                Stmt::UtoolNum(v) => st.utool = v,
                Stmt::Motion(m) => motion(&files[fi], a, d, &mut st, fi, li, &l, &m),
                _ => {}
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn motion(
    sf: &SourceFile,
    a: &mut Analysis,
    d: &mut Diags,
    st: &mut ExecState,
    fi: usize,
    li: usize,
    l: &TpLine,
    m: &MotionStmt,
) {
    let (fname, text) = (&sf.name, &sf.text);
    let f = &a.ls[fi];
    let entry_of = |r: &PosRef| match r.kind {
        PosRefKind::P(n) => f.entry(n).copied(),
        _ => None,
    };
    let end = entry_of(&m.target);
    let via = m.via.map(|v| entry_of(&v));
    let (Some(end), None | Some(Some(_))) = (end, via) else {
        // PR / indirect target (warned) or missing position (error): no motion, start unknown.
        a.omitted.push((fi, li, frame_id(st.uframe.unwrap_or(0))));
        st.prev = None;
        st.prev_pose = None;
        return;
    };
    let via = via.flatten();
    let frame_n = st.uframe.or(end.uf);
    if let (Some(u), Some(puf)) = (st.uframe, end.uf) {
        if u != puf && matches!(end.data, PosData::Cart { .. }) && !st.warned_mismatch[fi] {
            st.warned_mismatch[fi] = true;
            d.warn(
                fname,
                text,
                m.target.span.0,
                format!(
                    "P[{}] was taught in UF {puf} but UFRAME_NUM={u} is in force: its values are taken in frame {u} (the controller expects them to match)",
                    end.n
                ),
            );
        }
    }
    let frame = frame_id(frame_n.unwrap_or(0));
    if let Some(n) = frame_n.filter(|&n| n > 0) {
        a.first_use.entry(n).or_insert((fi, li));
    }
    let tool = st.utool.or(end.ut).map(FrameId::Number);
    let target = entry_target(text, &end);
    let feed = match m.speed {
        Speed::Value { unit, value, num, .. } => match unit {
            SpeedUnit::Percent => Feed::JointFraction(value / 100.0),
            SpeedUnit::MmPerSec | SpeedUnit::CmPerMin | SpeedUnit::InchPerMin => {
                Feed::Tcp(value * unit.tcp_factor().unwrap_or(0.0))
            }
            SpeedUnit::Sec => Feed::Duration(value),
            SpeedUnit::Msec => Feed::Duration(value * 1e-3),
            SpeedUnit::DegPerSec => match (&target, &st.prev_pose) {
                (Target::Pose { pose, .. }, Some((p0, f0))) if *f0 == frame => {
                    let angle = (p0.rotation.inverse() * pose.rotation).angle();
                    if angle < 1e-9 {
                        d.warn(
                            fname,
                            text,
                            num.0,
                            "deg/sec speed without a change of orientation: the motion time is the controller's",
                        );
                    }
                    Feed::Duration(angle / value.to_radians())
                }
                _ => {
                    d.error(
                        fname,
                        text,
                        num.0,
                        "deg/sec speed needs a Cartesian start and end in the same frame: expected a TCP speed such as 25mm/sec",
                    );
                    Feed::Maximum
                }
            },
        },
        Speed::Max { .. } => Feed::Maximum,
        Speed::Register { .. } => Feed::JointFraction(1.0),
    };
    let interpolation = match (m.kind, via) {
        (MoveKind::J, _) => Interpolation::Joint,
        (MoveKind::C, Some(v)) => Interpolation::Circular { via: Box::new(entry_target(text, &v)) },
        _ => Interpolation::Linear,
    };
    let (fs, fe) = m.speed.feed_span();
    let index = a.motions.len();
    st.prev_pose = match &target {
        Target::Pose { pose, .. } => Some((*pose, frame.clone())),
        _ => None,
    };
    a.motions.push(Motion {
        interpolation,
        target,
        feed,
        frame,
        tool,
        statement: SourceSpan { file: fi, start: l.start, end: l.end, line: l.line_no },
        feed_span: Some(SourceSpan { file: fi, start: fs, end: fe, line: l.line_no + text[l.start..fs].matches('\n').count() }),
        target_span: Some(SourceSpan { file: fi, start: end.start, end: end.end, line: end.line_no }),
    });
    a.exec.push(ExecMotion { file: fi, line: li, prev: st.prev });
    st.prev = Some(index);
}
