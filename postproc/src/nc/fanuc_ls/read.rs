//! Fanuc TP ASCII programs (`.LS`): lossless reader and format-preserving writer.
//!
//! # Layout read
//! `/PROG name [type]`, `/ATTR` (header fields; `LINE_COUNT = n;` is kept up to date by the
//! writer), optional `/APPL`, `/MN` with the statements, `/POS` with the positions, `/END`.
//! A statement starts with `n:` (or a bare `:`) and ends with `;` at the end of a physical line;
//! a circular move continues on the next physical line (`C P[2]` / `    :  P[3] 25mm/sec CNT100 ;`).
//!
//! # Statements
//! - Motions `J`, `L`, `C` with targets `P[n]` / `P[n:label]` (the values come from `/POS`),
//!   speeds `n%` (J only), `mm/sec`, `cm/min`, `inch/min`, `deg/sec`, `sec`, `msec`, `max_speed`,
//!   termination (`FINE`, `CNTn`, `CDn`, ...) and motion options kept verbatim.
//! - `UFRAME_NUM=n`, `UTOOL_NUM=n`: modal (and global to the controller, so they carry into and
//!   out of called programs). Motions take `FrameId::Number(n)` (`n = 0`, the world frame, is
//!   `FrameId::Base`) and `tool = Some(Number(n))`. Before any `UFRAME_NUM`/`UTOOL_NUM` a motion
//!   takes the `UF`/`UT` of its position. A position whose `UF` differs from the `UFRAME_NUM` in
//!   force gives a warning (its values are taken in the frame in force, as the controller does).
//! - `UFRAME[n]=PR[k]`: a frame definition (`NcProgram::frames`) when all six elements of `PR[k]`
//!   are set by constants earlier in the same file (`PR[k,i]=value`, after an optional
//!   `PR[k]=LPOS-LPOS`); otherwise kept verbatim with a warning (the values are the controller's).
//! - `CALL NAME`: when `NAME` is the `/PROG` of one of the files, its motions are inlined in call
//!   order (the programs that no other file calls are the main programs, run in file order);
//!   other calls give a warning. `END` ends the program (or returns from a called one).
//! - Everything else (comments `!...`, disabled lines `//...`, I/O, `WAIT`, registers, ...) is
//!   kept verbatim without effect; `JMP`/`IF`/`SELECT`/`FOR` give a warning: motions are taken
//!   in the order written.
//!
//! # Targets and conventions
//! - Cartesian positions `X, Y, Z` [mm] and `W, P, R` [deg], rotations about the fixed X, Y and Z
//!   axes of the user frame, applied in that order: `R = Rz(r) * Ry(p) * Rx(w)` (Fanuc
//!   operator manual, "XYZWPR" position data), i.e. `UnitQuaternion::from_euler_angles(w, p, r)`.
//! - `CONFIG : 'N U T, 0, 0, 0'` is kept verbatim in [`ArmConfiguration::raw`] and decoded by the
//!   letters' documented meaning: `F`/`N` wrist flip / no flip -> `flip`, `U`/`D` elbow up / down
//!   -> `elbow_down`, `T`/`B` arm toward (front) / back -> `back`. The turn numbers stay in `raw`.
//!   Fanuc's no-flip is the natural tool-down pose of a milling robot, as robomach's `noflip`.
//! - Joint positions `J1..J6` [deg] become controller joint values [rad] as written (Fanuc's J2/J3
//!   coupling is the robot model's business). Extended axes (`E1..`, groups `GP2..`) are ignored
//!   with a warning.
//! - Speeds in SI: `mm/sec` x 1e-3, `cm/min` / 6000, `inch/min` x 0.0254 / 60 -> `Feed::Tcp`; `%` ->
//!   `Feed::JointFraction`; `sec`/`msec` -> `Feed::Duration`; `deg/sec` -> `Feed::Duration` of the
//!   rotation angle from the previous Cartesian target at that speed (a warning when the
//!   orientation does not change; an error when the start is not a Cartesian target);
//!   `max_speed` -> `Feed::Maximum`; register speeds (`R[n]`, named speeds) of a J motion ->
//!   `JointFraction(1)` with a warning, of an L/C motion an error.
//! - Position register targets `PR[n]` and indirect `P[R[n]]`: their values are not in the
//!   program, the motion is left out of the model with a warning.
//! - Not supported (errors): `A` (circular arc) motions, motion options that move the target by
//!   values not in the program (`INC`, `Offset`, `Tool_Offset`, `VOFFSET`).
//!
//! # Writer
//! - Feed edits replace the speed value in the line's unit: `mm/sec`, `cm/min`, `inch/min` are
//!   written with the decimals the file uses for that unit (integers unless the file itself writes
//!   decimals, e.g. `12.5mm/sec`), rounded to nearest and at least one unit of the last digit.
//!   Integers are what the teach pendant writes and every controller reads, so they are the safe
//!   default (a 1 mm/s resolution); a file that already writes decimals shows that its controller
//!   reads them. Lines in `deg/sec`, `sec`, `msec` or `max_speed` get a TCP speed `v mm/sec` (the
//!   whole speed is replaced). J motions cannot take a TCP feed (error).
//! - Splits insert `L` (or `C`) lines before the motion with new `P[]` numbers above the largest
//!   in the file, appended at the end of `/POS` (each a copy of the end point's entry with new
//!   values, same `UF`/`UT`/`CONFIG`); the motion's own line stays last with the last feed.
//!   Intermediate lines end with `CNT100` (the points are on the path) and keep only the options
//!   `ACC`, `Wjnt`, `RTCP`, `COORD`, `PTH`. Statements after an insertion are renumbered and
//!   `LINE_COUNT` is updated; existing `P[]` numbers are never changed. Circular splits are exact:
//!   each sub-arc gets a via at its middle; the original via entry takes the last sub-arc's via
//!   when no other statement uses it.
//! - Corrected motions (compensation, `FeedEdit::Corrected`): a new `P[]` (like a split's) at
//!   every corrected segment end; `L` lines to all but the last are inserted before the motion,
//!   whose own line goes to the last one with the last feed (its own termination kept). A `C`
//!   statement becomes one `L` line (the corrected points are not on a circle). J motions, joint
//!   positions and `PR[]` targets are errors.
//! - Placement: a user frame `n` is written as `PR[k]=LPOS-LPOS`, `PR[k,1..6]=x,y,z,w,p,r` and
//!   `UFRAME[n]=PR[k]` inserted before the first statement that uses frame `n`, with `k` from
//!   [`NcOptions::fanuc_frame_register`] (required: position registers are global); a frame the
//!   program already defines that way is edited in place. This keeps the program
//!   self-contained: no operator step can be forgotten, and re-reading it gives the new frame.
//!   Targets in the world frame (`UFRAME_NUM=0`) are transformed by `new * old^-1`; joint targets
//!   there are an error. Joint targets of user-frame programs are not moved (joint moves do not
//!   follow frames on the controller either).
//! - Pages: a file with more than `max_lines_per_file` statements becomes the main program of the
//!   same name calling `NAME_1`, `NAME_2`, ... (`CALL NAME_1 ;`), each a complete program with
//!   its `/ATTR` (copied, `LINE_COUNT` set), the statements and the `/POS` entries it uses (same
//!   numbers). Pages after the first restate the `UFRAME_NUM`/`UTOOL_NUM` in force. Programs with
//!   jumps, labels or an `END` before the last statement cannot be paged (error).
//!
//! Every diagnostic names file:line:col; parsing goes on after a bad statement and reports all
//! errors (at most [`MAX_ERRORS`]).

use super::text_edit::{TextEdit, apply_edits, line_end_of};
use super::{
    ArmConfiguration, CorrectedSegment, DialectKind, Feed, FeedEdit, FeedSegment, FrameDefinition, FrameId, Interpolation,
    Motion, NcDialect, NcOptions, NcProgram, PlacementEdit, ProgramEdits, SourceFile, SourceSpan, Target,
};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use robomach::deviation::Configuration;
use robomach::robot::Joints;
use std::collections::{BTreeMap, HashMap, HashSet};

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

/// The reader stops collecting errors after this many.
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept; the rest are counted in a last warning.
pub const MAX_WARNINGS: usize = 200;
/// Deepest nesting of `CALL`s followed.
pub const MAX_CALL_DEPTH: usize = 32;
/// Most motions of a program (calls inlined); more is an error.
pub const MAX_MOTIONS: usize = 20_000_000;
/// Most statements executed while inlining calls; more is an error.
const MAX_STEPS: usize = 100_000_000;
/// Most physical lines of one statement or one position entry.
const MAX_PHYSICAL_LINES: usize = 64;
/// Most segments of one split motion.
const MAX_SEGMENTS: usize = 10_000;

const MM: f64 = 1e-3;
const INCH: f64 = 25.4e-3;

/// Fanuc TP ASCII programs (`.LS`).
#[derive(Debug, Clone, Copy, Default)]
pub struct FanucLs;

impl NcDialect for FanucLs {
    fn kind(&self) -> DialectKind {
        DialectKind::FanucLs
    }

    fn parse(&self, files: Vec<SourceFile>, _options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        let a = analyse(&files);
        if !a.errors.is_empty() {
            return Err(Diagnostics(a.errors));
        }
        Ok(NcProgram { dialect: DialectKind::FanucLs, files, motions: a.motions, frames: a.frames, warnings: a.warnings })
    }

    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        rewrite_program(program, edits, options)
    }
}

/// Fuzz entry: parse the bytes (lossy UTF-8) and, when they parse, check that a rewrite without
/// edits gives them back byte for byte.
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data).into_owned();
    let files = vec![SourceFile { name: "fuzz.LS".into(), path: None, text }];
    let opts = NcOptions::default();
    if let Ok(p) = FanucLs.parse(files.clone(), &opts) {
        let out = FanucLs.rewrite(&p, &ProgramEdits::default(), &opts);
        assert_eq!(out.ok(), Some(files), "rewrite without edits must give the input back");
    }
}

// =============================================================================================
// Diagnostics
// =============================================================================================

#[derive(Debug, Default)]
struct Diags {
    errors: Vec<Diagnostic>,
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
    fn error(&mut self, file: &str, text: &str, at: usize, message: impl Into<String>) {
        self.push(Severity::Error, file, text, at, message.into());
    }
    fn warn(&mut self, file: &str, text: &str, at: usize, message: impl Into<String>) {
        self.push(Severity::Warning, file, text, at, message.into());
    }
    fn general_error(&mut self, file: &str, message: impl Into<String>) {
        if self.errors.len() < MAX_ERRORS {
            self.errors.push(Diagnostic::error(file, 0, 0, "", message));
        } else {
            self.more_errors += 1;
        }
    }
    fn finish(mut self) -> (Vec<Diagnostic>, Vec<Diagnostic>) {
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
// Byte scanning helpers
// =============================================================================================

fn byte(b: &[u8], i: usize) -> u8 {
    b.get(i).copied().unwrap_or(0)
}

fn is_blank(c: u8) -> bool {
    c == b' ' || c == b'\t' || c == b'\r'
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_' || c == b'$'
}

/// Skip blanks and line breaks, and the continuation `:` that starts a physical line.
fn skip_ws(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end {
        let c = b[i];
        if is_blank(c) {
            i += 1;
        } else if c == b'\n' {
            i += 1;
            while i < end && is_blank(b[i]) {
                i += 1;
            }
            if i < end && b[i] == b':' {
                i += 1;
            }
        } else {
            break;
        }
    }
    i
}

fn skip_blanks(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end && is_blank(b[i]) {
        i += 1;
    }
    i
}

fn ident_end(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end && is_ident(b[i]) {
        i += 1;
    }
    i
}

fn digits_end(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end && b[i].is_ascii_digit() {
        i += 1;
    }
    i
}

/// A decimal number `[+-]digits[.digits]` or `[+-].digits` at `i`: its end.
fn number_end(b: &[u8], i: usize, end: usize) -> Option<usize> {
    let mut j = i;
    if j < end && (b[j] == b'-' || b[j] == b'+') {
        j += 1;
    }
    let d0 = j;
    j = digits_end(b, j, end);
    let mut nd = j - d0;
    if j < end && b[j] == b'.' {
        let k = digits_end(b, j + 1, end);
        nd += k - j - 1;
        j = k;
    }
    (nd > 0).then_some(j)
}

fn parse_f64(text: &str, start: usize, end: usize) -> Option<f64> {
    text.get(start..end)?.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn parse_u32(text: &str, start: usize, end: usize) -> Option<u32> {
    text.get(start..end)?.parse::<u32>().ok()
}

/// Digits after the decimal point of the number `s`.
fn decimals_of(s: &str) -> usize {
    s.find('.').map_or(0, |p| s.len() - p - 1)
}

fn eq_ic(a: &[u8], b: &str) -> bool {
    a.eq_ignore_ascii_case(b.as_bytes())
}

fn starts_ic(a: &[u8], b: &str) -> bool {
    a.len() >= b.len() && a[..b.len()].eq_ignore_ascii_case(b.as_bytes())
}

// =============================================================================================
// File model
// =============================================================================================

/// Speed units of motion statements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SpeedUnit {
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
    fn index(self) -> usize {
        self as usize
    }
    /// Metres per second of one unit, for TCP speeds.
    fn tcp_factor(self) -> Option<f64> {
        match self {
            SpeedUnit::MmPerSec => Some(MM),
            SpeedUnit::CmPerMin => Some(10.0 * MM / 60.0),
            SpeedUnit::InchPerMin => Some(INCH / 60.0),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Speed {
    /// A constant: `num` is the number's bytes, `end` the end of the unit.
    Value { unit: SpeedUnit, value: f64, num: (usize, usize), end: usize },
    /// `max_speed`.
    Max { span: (usize, usize) },
    /// `R[n]` (+ unit) or a named speed.
    Register { span: (usize, usize) },
}

impl Speed {
    fn span(&self) -> (usize, usize) {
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
enum PosRefKind {
    /// `P[n]`.
    P(u32),
    /// `PR[n]` (number if constant).
    Pr(Option<u32>),
    /// `P[R[n]]`.
    Indirect,
}

#[derive(Debug, Clone, Copy)]
struct PosRef {
    kind: PosRefKind,
    span: (usize, usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MoveKind {
    J,
    L,
    C,
}

#[derive(Debug, Clone, Copy)]
struct MotionStmt {
    kind: MoveKind,
    via: Option<PosRef>,
    target: PosRef,
    speed: Speed,
    term: (usize, usize),
    /// Options after the termination (trimmed; empty range if none).
    options: (usize, usize),
}

#[derive(Debug, Clone, Copy)]
enum Stmt {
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
struct TpLine {
    /// First byte of its first physical line.
    start: usize,
    /// End of its last physical line, line end excluded.
    end: usize,
    /// Start of the next physical line.
    next: usize,
    /// 1-based file line of `start`.
    line_no: usize,
    /// The `:` after the number.
    colon: usize,
    /// The number, if written.
    number: Option<u32>,
    /// The final `;`.
    semicolon: usize,
    stmt: Stmt,
}

/// A `/POS` value: end of its `=`, start and end of the number.
type Field = (usize, usize, usize);

/// A known element of a position register: value and the span of the constant that set it
/// (`None`: zero from `PR[k]=LPOS-LPOS`).
type PrElement = (f64, Option<(usize, usize)>);

#[derive(Debug, Clone, Copy)]
enum PosData {
    /// X, Y, Z [mm], W, P, R [deg] and where each value is written.
    Cart { v: [f64; 6], fields: [Field; 6] },
    /// J1..J6 [deg].
    Joint { v: [f64; 6] },
}

#[derive(Debug, Clone, Copy)]
struct PosEntry {
    n: u32,
    start: usize,
    /// End of `};`.
    end: usize,
    /// Start of the next line.
    next: usize,
    line_no: usize,
    /// Number (and label) inside `P[...]`.
    header: (usize, usize),
    uf: Option<u32>,
    ut: Option<u32>,
    /// Inside the quotes of `CONFIG : '...'`.
    config: Option<(usize, usize)>,
    data: PosData,
    /// Extended axes or further motion groups (not modelled).
    extra: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Numbering {
    /// `1:`, `2:`, ... in order.
    Sequential,
    /// Bare `:` everywhere.
    Unnumbered,
    /// Anything else (inline blocks, gaps).
    Irregular,
}

#[derive(Debug, Clone)]
struct LsFile {
    name: String,
    /// `/PROG` name bytes.
    prog_name: (usize, usize),
    /// `/PROG` line (start, next line start).
    prog_line: (usize, usize),
    /// `/MN` line (start, next line start).
    mn_line: Option<(usize, usize)>,
    line_count: Option<(usize, usize)>,
    lines: Vec<TpLine>,
    /// `/POS` line (start, next line start).
    pos_line: Option<(usize, usize)>,
    entries: Vec<PosEntry>,
    index: PosIndex,
    /// `/END` line (start, next line start).
    end_line: Option<(usize, usize)>,
    max_p: u32,
    speed_decimals: [usize; 7],
    omit_leading_zero: bool,
    numbering: Numbering,
    line_end: &'static str,
}

impl LsFile {
    fn name_upper(&self, text: &str) -> String {
        text.get(self.prog_name.0..self.prog_name.1).unwrap_or("").to_ascii_uppercase()
    }
    fn entry(&self, n: u32) -> Option<&PosEntry> {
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
fn p_refs(b: &[u8]) -> impl Iterator<Item = u32> + '_ {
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

/// Tokens of a position entry body.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok {
    Ident,
    Num,
    Str,
    Punct(u8),
}

fn next_tok(b: &[u8], mut i: usize, end: usize) -> Option<(Tok, usize, usize)> {
    while i < end && (is_blank(b[i]) || b[i] == b'\n') {
        i += 1;
    }
    if i >= end {
        return None;
    }
    let c = b[i];
    if c.is_ascii_alphabetic() || c == b'_' {
        return Some((Tok::Ident, i, ident_end(b, i, end)));
    }
    if c == b'\'' || c == b'"' {
        let close = b[i + 1..end].iter().position(|&x| x == c || x == b'\n').map_or(end, |p| i + 1 + p);
        return Some((Tok::Str, i, (close + 1).min(end)));
    }
    if let Some(e) = number_end(b, i, end) {
        return Some((Tok::Num, i, e));
    }
    let mut e = i + 1;
    // Whole UTF-8 chars: skip continuation bytes.
    while e < end && (b[e] & 0xC0) == 0x80 {
        e += 1;
    }
    Some((Tok::Punct(c), i, e))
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
struct ExecMotion {
    file: usize,
    line: usize,
    /// Index of the previous motion when the start of this one is known.
    prev: Option<usize>,
}

/// A `UFRAME[n]=PR[k]` statement and, when all six values are constants of the file, the lines
/// that set them.
#[derive(Debug, Clone, Copy)]
struct UframeSet {
    file: usize,
    line: usize,
    frame: u32,
    pr: u32,
    /// Value spans of `PR[k,1..6]=` when every element is a constant assignment.
    editable: Option<[(usize, usize); 6]>,
}

#[derive(Debug, Default)]
struct Analysis {
    ls: Vec<LsFile>,
    motions: Vec<Motion>,
    exec: Vec<ExecMotion>,
    frames: Vec<FrameDefinition>,
    uframe_sets: Vec<UframeSet>,
    /// First statement (file, line) in execution order that uses each user frame.
    first_use: BTreeMap<u32, (usize, usize)>,
    /// Position registers referenced anywhere.
    prs_used: HashSet<u32>,
    /// Executions of each statement, per file.
    exec_counts: Vec<Vec<u32>>,
    /// Motion statements left out of the model (register targets): file, line, frame in force.
    omitted: Vec<(usize, usize, FrameId)>,
    errors: Vec<Diagnostic>,
    warnings: Vec<Diagnostic>,
}

fn analyse(files: &[SourceFile]) -> Analysis {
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
fn pose_from_xyzwpr(v: &[f64; 6]) -> Isometry3<f64> {
    let rot = UnitQuaternion::from_euler_angles(v[3].to_radians(), v[4].to_radians(), v[5].to_radians());
    Isometry3::from_parts(Translation3::new(v[0] * MM, v[1] * MM, v[2] * MM), rot)
}

/// X, Y, Z [mm], W, P, R [deg] of a pose; angles within 180 deg of `near` (the values written
/// before) so that an edit does not jump between equivalent angles.
fn xyzwpr_from_pose(pose: &Isometry3<f64>, near: Option<&[f64; 6]>) -> [f64; 6] {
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

fn decode_config(raw: &str) -> Option<Configuration> {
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

// =============================================================================================
// Writer
// =============================================================================================

/// A statement to insert before an existing one (numbers are assigned at the end).
#[derive(Debug, Clone)]
enum NewLine {
    /// One physical line: the text after `n:` up to and including `;`.
    Single(String),
    /// A circular motion: first physical line after `n:`, then the whole continuation line.
    Double(String, String),
}

#[derive(Debug, Default)]
struct FilePlan {
    edits: Vec<TextEdit>,
    inserts: BTreeMap<usize, Vec<NewLine>>,
    new_entries: String,
    next_p: u32,
}

struct Writer<'a> {
    files: &'a [SourceFile],
    a: &'a Analysis,
    plans: Vec<FilePlan>,
    errors: Diags,
    /// Statements of each file that name each `P[n]` (built when first needed).
    p_uses: Vec<Option<HashMap<u32, usize>>>,
}

fn rewrite_program(program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    let files = &program.files;
    let a = analyse(files);
    if !a.errors.is_empty() {
        return Err(Diagnostics(a.errors));
    }
    if a.motions.len() != program.motions.len() {
        return Err(Diagnostics(vec![Diagnostic::error(
            files.first().map_or("", |f| f.name.as_str()),
            0,
            0,
            "",
            format!(
                "the program has {} motions but its files give {}: expected the program as parsed",
                program.motions.len(),
                a.motions.len()
            ),
        )]));
    }
    let mut w = Writer {
        files,
        a: &a,
        plans: a.ls.iter().map(|f| FilePlan { next_p: f.max_p.saturating_add(1), ..FilePlan::default() }).collect(),
        errors: Diags::default(),
        p_uses: vec![None; a.ls.len()],
    };

    w.feeds(&edits.feeds);
    if let Some(p) = &edits.placement {
        w.placement(p, options);
    }
    let edits_list = w.finish();
    if !w.errors.errors.is_empty() {
        return Err(Diagnostics(w.errors.finish().0));
    }
    let out = apply_edits(files, &edits_list)
        .map_err(|e| Diagnostics(vec![Diagnostic::error("", 0, 0, "", format!("internal writer error: {e}"))]))?;
    match edits.max_lines_per_file {
        Some(n) => page(out, n),
        None => Ok(out),
    }
}

/// `v` with `decimals` digits; no sign on zero; `.5` instead of `0.5` if `omit_leading_zero`.
fn fmt_fixed(v: f64, decimals: usize, omit_leading_zero: bool) -> String {
    let mut s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].bytes().all(|c| c == b'0' || c == b'.') {
        s.remove(0);
    }
    if omit_leading_zero && decimals > 0 {
        if let Some(rest) = s.strip_prefix("0.") {
            s = format!(".{rest}");
        } else if let Some(rest) = s.strip_prefix("-0.") {
            s = format!("-.{rest}");
        }
    }
    s
}

/// Speed value in a unit with `decimals` digits: rounded to nearest, at least one last digit.
fn fmt_speed(v: f64, decimals: usize) -> String {
    let scale = 10f64.powi(decimals as i32);
    let x = ((v * scale).round() / scale).max(1.0 / scale);
    fmt_fixed(x, decimals, false)
}

/// Number field `   12` (spaces then digits up to the `:`): the same width for `k` when the field
/// is padded with spaces, else its blanks and the digits.
fn number_field(field: &str, k: usize) -> String {
    let digits = field.trim_start();
    let pad = &field[..field.len() - digits.len()];
    if pad.bytes().all(|c| c == b' ') { format!("{k:>w$}", w = field.len()) } else { format!("{pad}{k}") }
}

impl Writer<'_> {
    fn text(&self, fi: usize) -> &str {
        &self.files[fi].text
    }

    fn err_at(&mut self, fi: usize, at: usize, msg: impl Into<String>) {
        let (name, text) = (&self.files[fi].name, &self.files[fi].text);
        self.errors.error(name, text, at, msg);
    }

    fn motion_stmt(&self, e: usize) -> Option<(usize, &TpLine, MotionStmt)> {
        let x = self.a.exec.get(e)?;
        let l = self.a.ls.get(x.file)?.lines.get(x.line)?;
        match l.stmt {
            Stmt::Motion(m) => Some((x.file, l, m)),
            _ => None,
        }
    }

    fn feeds(&mut self, feeds: &BTreeMap<usize, FeedEdit>) {
        // A statement executed more than once (a called program) must get one edit for all:
        // the motions of such statements, collected when first needed.
        let mut multi: Option<HashMap<(usize, usize), Vec<usize>>> = None;
        let mut done: HashSet<(usize, usize)> = HashSet::new();
        for (&e, edit) in feeds {
            let Some(x) = self.a.exec.get(e).copied() else {
                self.errors.general_error(
                    self.files.first().map_or("", |f| f.name.as_str()),
                    format!("feed edit for motion {e}: the program has {} motions", self.a.exec.len()),
                );
                continue;
            };
            let key = (x.file, x.line);
            if !done.insert(key) {
                continue;
            }
            let uses = if self.executions(x.file, x.line) > 1 {
                let a = self.a;
                let map = multi.get_or_insert_with(|| {
                    let mut m: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
                    for (i, y) in a.exec.iter().enumerate() {
                        if a.exec_counts[y.file][y.line] > 1 {
                            m.entry((y.file, y.line)).or_default().push(i);
                        }
                    }
                    m
                });
                map.get(&key).cloned().unwrap_or_default()
            } else {
                Vec::new()
            };
            if uses.len() > 1 && uses.iter().any(|u| feeds.get(u) != Some(edit)) {
                let l = self.a.ls[x.file].lines[x.line];
                let list: Vec<String> = uses.iter().map(|u| u.to_string()).collect();
                self.err_at(
                    x.file,
                    l.start,
                    format!("motions {} are this one statement of a program called several times: expected the same feed edit for all of them", list.join(", ")),
                );
                continue;
            }
            if matches!(edit, FeedEdit::Split(_) | FeedEdit::Corrected(_)) && uses.len() > 1 {
                let a = self.a;
                let start_of = |u: usize| a.exec[u].prev.map(|p| (&a.motions[p].target, &a.motions[p].frame));
                if uses.iter().any(|&u| start_of(u) != start_of(uses[0])) {
                    let at = a.ls[x.file].lines[x.line].start;
                    self.err_at(
                        x.file,
                        at,
                        "this statement of a program called several times starts from different points: it cannot be split",
                    );
                    continue;
                }
            }
            match edit {
                FeedEdit::Set(v) => self.set_feed(e, *v),
                FeedEdit::Split(segs) => self.split(e, segs),
                FeedEdit::Corrected(segs) => self.corrected(e, segs),
            }
        }
    }

    fn check_feed(&mut self, fi: usize, at: usize, v: f64) -> bool {
        if v.is_finite() && v > 0.0 {
            true
        } else {
            self.err_at(fi, at, format!("feed {v} m/s: expected a positive finite TCP speed"));
            false
        }
    }

    /// Text replacing the speed of `m` by the TCP speed `v` [m/s], and the span it replaces.
    fn speed_text(&self, fi: usize, m: &MotionStmt, v: f64) -> ((usize, usize), String) {
        let f = &self.a.ls[fi];
        match m.speed {
            Speed::Value { unit, num, .. } if unit.tcp_factor().is_some() => {
                let factor = unit.tcp_factor().unwrap_or(MM);
                (num, fmt_speed(v / factor, f.speed_decimals[unit.index()]))
            }
            _ => {
                let span = m.speed.span();
                (span, format!("{}mm/sec", fmt_speed(v / MM, f.speed_decimals[SpeedUnit::MmPerSec.index()])))
            }
        }
    }

    fn joint_feed_error(&mut self, fi: usize, m: &MotionStmt) -> bool {
        let tcp = matches!(m.speed, Speed::Value { unit, .. } if unit.tcp_factor().is_some());
        if m.kind == MoveKind::J && !tcp {
            self.err_at(
                fi,
                m.speed.span().0,
                "a joint motion's speed is a joint speed: a TCP feed cannot be set (expected an L or C motion)",
            );
            return true;
        }
        false
    }

    fn set_feed(&mut self, e: usize, v: f64) {
        let Some((fi, l, m)) = self.motion_stmt(e) else { return };
        let l = *l;
        if !self.check_feed(fi, l.start, v) || self.joint_feed_error(fi, &m) {
            return;
        }
        let (span, text) = self.speed_text(fi, &m, v);
        self.plans[fi].edits.push(TextEdit { span: SourceSpan { file: fi, start: span.0, end: span.1, line: l.line_no }, text });
    }

    /// How often statement `li` of file `fi` is executed.
    fn executions(&self, fi: usize, li: usize) -> u32 {
        self.a.exec_counts.get(fi).and_then(|v| v.get(li)).copied().unwrap_or(0)
    }

    /// Number of statements of file `fi` that name `P[n]`.
    fn p_use_count(&mut self, fi: usize, n: u32) -> usize {
        let a = self.a;
        let text = self.files[fi].text.as_bytes();
        let map = self.p_uses[fi].get_or_insert_with(|| {
            let mut m = HashMap::new();
            for l in &a.ls[fi].lines {
                let mut seen: Vec<u32> = p_refs(&text[l.start..l.end]).collect();
                seen.sort_unstable();
                seen.dedup();
                for k in seen {
                    *m.entry(k).or_insert(0) += 1;
                }
            }
            m
        });
        map.get(&n).copied().unwrap_or(0)
    }

    fn new_p(&mut self, fi: usize) -> u32 {
        let p = self.plans[fi].next_p;
        self.plans[fi].next_p = p.saturating_add(1);
        p
    }

    /// A copy of entry `e` as `P[n]` with Cartesian values `v`.
    fn entry_copy(&self, fi: usize, e: &PosEntry, n: u32, v: &[f64; 6]) -> String {
        let text = self.text(fi);
        let mut reps: Vec<((usize, usize), String)> = vec![(e.header, n.to_string())];
        if let PosData::Cart { fields, .. } = e.data {
            for (k, fld) in fields.iter().enumerate() {
                reps.push(self.field_edit(fi, *fld, v[k]));
            }
        }
        reps.sort_by_key(|r| r.0.0);
        let mut s = String::with_capacity(e.end - e.start + 16);
        let mut pos = e.start;
        for ((a, b), t) in reps {
            s.push_str(&text[pos..a]);
            s.push_str(&t);
            pos = b;
        }
        s.push_str(&text[pos..e.end]);
        s.push_str(self.a.ls[fi].line_end);
        s
    }

    /// Replacement of a `/POS` value keeping its column alignment.
    fn field_edit(&self, fi: usize, (eq_end, ns, ne): Field, v: f64) -> ((usize, usize), String) {
        let text = self.text(fi);
        let f = &self.a.ls[fi];
        let decimals = decimals_of(&text[ns..ne]);
        let s = fmt_fixed(v, decimals, f.omit_leading_zero);
        let pad = &text[eq_end..ns];
        if !pad.is_empty() && pad.bytes().all(|c| c == b' ') {
            let w = (ne - eq_end).max(s.len() + 1);
            ((eq_end, ne), format!("{s:>w$}"))
        } else {
            ((ns, ne), s)
        }
    }

    fn cart_values(&self, fi: usize, n: u32) -> Option<[f64; 6]> {
        match self.a.ls[fi].entry(n)?.data {
            PosData::Cart { v, .. } => Some(v),
            PosData::Joint { .. } => None,
        }
    }

    fn split(&mut self, e: usize, segs: &[FeedSegment]) {
        let Some((fi, l, m)) = self.motion_stmt(e) else { return };
        let l = *l;
        if segs.is_empty() || segs.len() > MAX_SEGMENTS {
            self.err_at(fi, l.start, format!("split of motion {e} into {} segments: expected 1 to {MAX_SEGMENTS}", segs.len()));
            return;
        }
        let mut last = 0.0;
        for s in segs {
            if !(s.end_fraction > last && s.end_fraction <= 1.0 + 1e-12) {
                self.err_at(
                    fi,
                    l.start,
                    format!("split of motion {e}: fractions must increase within (0, 1], got {}", s.end_fraction),
                );
                return;
            }
            if !self.check_feed(fi, l.start, s.feed) {
                return;
            }
            last = s.end_fraction;
        }
        if (last - 1.0).abs() > 1e-9 {
            self.err_at(fi, l.start, format!("split of motion {e}: the last segment must end at fraction 1, got {last}"));
            return;
        }
        let last_feed = segs[segs.len() - 1].feed;
        if segs.len() == 1 {
            self.set_feed(e, last_feed);
            return;
        }
        if m.kind == MoveKind::J {
            self.err_at(fi, l.start, "a joint motion cannot be split along a path: expected an L or C motion");
            return;
        }
        let Some((start_pose, end_pose)) = self.path_end_poses(e, fi, l.start, m.target.span.0, "split along the path", "split")
        else {
            return;
        };
        let motion = &self.a.motions[e];
        let PosRefKind::P(end_n) = m.target.kind else { return };
        let Some(end_entry) = self.a.ls[fi].entry(end_n).copied() else { return };
        if end_entry.extra {
            self.err_at(fi, end_entry.start, "positions with extended axes cannot be split: not supported");
            return;
        }
        let end_vals = self.cart_values(fi, end_n).unwrap_or([0.0; 6]);
        match (m.kind, &motion.interpolation) {
            (MoveKind::C, Interpolation::Circular { via }) => {
                let Target::Pose { pose: via_pose, .. } = **via else {
                    self.err_at(fi, l.start, "the via point is a joint position: a circular motion with it cannot be split");
                    return;
                };
                self.split_circular(
                    fi,
                    self.a.exec[e].line,
                    &l,
                    &m,
                    &end_entry,
                    &end_vals,
                    &start_pose,
                    &via_pose,
                    &end_pose,
                    segs,
                );
            }
            _ => {
                let mut lines = Vec::new();
                for s in &segs[..segs.len() - 1] {
                    let pose = interpolate_line(&start_pose, &end_pose, s.end_fraction);
                    let n = self.new_p(fi);
                    let vals = xyzwpr_from_pose(&pose, Some(&end_vals));
                    let entry = self.entry_copy(fi, &end_entry, n, &vals);
                    self.plans[fi].new_entries.push_str(&entry);
                    lines.push(NewLine::Single(self.motion_body(fi, &l, &m, n, s.feed)));
                }
                let li = self.a.exec[e].line;
                self.plans[fi].inserts.entry(li).or_default().extend(lines);
                self.set_feed(e, last_feed);
            }
        }
    }

    /// The Cartesian start and end poses of motion `e` (both in its frame), to split or correct it
    /// along its path; else an error at the target (`target_at`) or the statement (`line_start`):
    /// "... expected a Cartesian position to {to_what}", "... it cannot be {verb}".
    fn path_end_poses(
        &mut self,
        e: usize,
        fi: usize,
        line_start: usize,
        target_at: usize,
        to_what: &str,
        verb: &str,
    ) -> Option<(Isometry3<f64>, Isometry3<f64>)> {
        let motion = &self.a.motions[e];
        let Target::Pose { pose: end_pose, .. } = motion.target else {
            self.err_at(
                fi,
                target_at,
                format!("the motion's target is a joint position: expected a Cartesian position to {to_what}"),
            );
            return None;
        };
        let start = self.a.exec[e].prev.and_then(|p| self.a.motions.get(p)).and_then(|pm| match pm.target {
            Target::Pose { pose, .. } if pm.frame == motion.frame => Some(pose),
            _ => None,
        });
        let Some(start_pose) = start else {
            self.err_at(
                fi,
                line_start,
                format!("the start of this motion is not a known Cartesian position in the same frame: it cannot be {verb}"),
            );
            return None;
        };
        Some((start_pose, end_pose))
    }

    /// [`FeedEdit::Corrected`]: new `P[]` at the corrected segment ends, `L` lines to them
    /// before the statement, which goes to the last one (a `C` statement becomes one `L` line).
    fn corrected(&mut self, e: usize, segs: &[CorrectedSegment]) {
        let Some((fi, l, m)) = self.motion_stmt(e) else { return };
        let l = *l;
        if let Err(msg) = super::check_corrected_segments(segs) {
            self.err_at(fi, l.start, format!("corrected motion {e}: {msg}"));
            return;
        }
        if segs.len() > MAX_SEGMENTS {
            self.err_at(
                fi,
                l.start,
                format!("corrected motion {e} has {} segments: expected at most {MAX_SEGMENTS}", segs.len()),
            );
            return;
        }
        if m.kind == MoveKind::J {
            self.err_at(fi, l.start, "a joint motion cannot be corrected along a path: expected an L or C motion");
            return;
        }
        if segs.iter().any(|s| !self.check_feed(fi, l.start, s.feed)) {
            return;
        }
        let Some((start_pose, end_pose)) = self.path_end_poses(
            e,
            fi,
            l.start,
            m.target.span.0,
            "correct (joint positions need inverse kinematics)",
            "corrected",
        ) else {
            return;
        };
        let motion = &self.a.motions[e];
        let PosRefKind::P(end_n) = m.target.kind else {
            self.err_at(fi, m.target.span.0, "the target is a position register: expected a P[] position to correct");
            return;
        };
        let Some(end_entry) = self.a.ls[fi].entry(end_n).copied() else { return };
        if end_entry.extra {
            self.err_at(fi, end_entry.start, "positions with extended axes cannot be corrected: not supported");
            return;
        }
        let end_vals = self.cart_values(fi, end_n).unwrap_or([0.0; 6]);
        let arc = match (m.kind, &motion.interpolation) {
            (MoveKind::C, Interpolation::Circular { via }) => {
                let Target::Pose { pose: via_pose, .. } = **via else {
                    self.err_at(fi, l.start, "the via point is a joint position: a circular motion with it cannot be corrected");
                    return;
                };
                let Some(arc) = Arc3::through(&start_pose, &via_pose, &end_pose) else {
                    self.err_at(fi, l.start, "circular motion through three collinear points: it cannot be corrected");
                    return;
                };
                Some(arc)
            }
            _ => None,
        };
        let mut numbers = Vec::with_capacity(segs.len());
        for s in segs {
            let f = s.end_fraction.min(1.0);
            let pose = match &arc {
                Some(arc) => arc.pose_at(&start_pose, &end_pose, f),
                None => interpolate_line(&start_pose, &end_pose, f),
            };
            let n = self.new_p(fi);
            let vals = xyzwpr_from_pose(&s.correction.apply(&pose), Some(&end_vals));
            let entry = self.entry_copy(fi, &end_entry, n, &vals);
            self.plans[fi].new_entries.push_str(&entry);
            numbers.push(n);
        }
        let text = self.text(fi).to_owned();
        let mut lines = Vec::new();
        for (s, &n) in segs.iter().zip(&numbers).take(segs.len() - 1) {
            let body = if m.kind == MoveKind::C {
                let (sp, st) = self.speed_text(fi, &m, s.feed);
                format!("L P[{n}] {st}{}", self.tail_after_speed(fi, &l, &m, sp.1))
            } else {
                self.motion_body(fi, &l, &m, n, s.feed)
            };
            lines.push(NewLine::Single(body));
        }
        let li = self.a.exec[e].line;
        self.plans[fi].inserts.entry(li).or_default().extend(lines);
        let last = numbers[numbers.len() - 1];
        let last_feed = segs[segs.len() - 1].feed;
        if m.kind == MoveKind::C {
            let (sp, st) = self.speed_text(fi, &m, last_feed);
            let body = format!("L P[{last}] {st}{}", &text[sp.1..=l.semicolon]);
            self.plans[fi].edits.push(TextEdit {
                span: SourceSpan { file: fi, start: l.colon + 1, end: l.semicolon + 1, line: l.line_no },
                text: body,
            });
        } else {
            self.plans[fi].edits.push(TextEdit {
                span: SourceSpan { file: fi, start: m.target.span.0, end: m.target.span.1, line: l.line_no },
                text: format!("P[{last}]"),
            });
            self.set_feed(e, last_feed);
        }
    }

    /// Body (after `n:`) of an intermediate L line to `P[n]` at feed `v`.
    fn motion_body(&self, fi: usize, l: &TpLine, m: &MotionStmt, n: u32, v: f64) -> String {
        let text = self.text(fi);
        let (sp, st) = self.speed_text(fi, m, v);
        let mut s = String::with_capacity(64);
        s.push_str(&text[l.colon + 1..m.target.span.0]);
        s.push_str(&format!("P[{n}]"));
        s.push_str(&text[m.target.span.1..sp.0]);
        s.push_str(&st);
        s.push_str(&self.tail_after_speed(fi, l, m, sp.1));
        s
    }

    /// From the end of the speed to `;`: `CNT100` and the options kept on intermediate points.
    fn tail_after_speed(&self, fi: usize, l: &TpLine, m: &MotionStmt, speed_end: usize) -> String {
        let text = self.text(fi);
        let keep = ["ACC", "WJNT", "RTCP", "COORD", "PTH"];
        let kept: Vec<&str> = text[m.options.0..m.options.1]
            .split_whitespace()
            .filter(|t| keep.iter().any(|k| starts_ic(t.as_bytes(), k)))
            .collect();
        let mut s = String::with_capacity(32);
        s.push_str(&text[speed_end..m.term.0]);
        s.push_str("CNT100");
        if kept.is_empty() {
            // Options dropped (if any): keep the blanks before the `;`.
            let tail = if m.options.1 > m.options.0 { m.options.1 } else { m.term.1 };
            s.push_str(&text[tail..=l.semicolon]);
        } else {
            s.push_str(&text[m.term.1..m.options.0]);
            s.push_str(&kept.join(" "));
            s.push_str(&text[m.options.1..=l.semicolon]);
        }
        s
    }

    #[allow(clippy::too_many_arguments)]
    fn split_circular(
        &mut self,
        fi: usize,
        li: usize,
        l: &TpLine,
        m: &MotionStmt,
        end_entry: &PosEntry,
        end_vals: &[f64; 6],
        start: &Isometry3<f64>,
        via: &Isometry3<f64>,
        end: &Isometry3<f64>,
        segs: &[FeedSegment],
    ) {
        let Some(arc) = Arc3::through(start, via, end) else {
            self.err_at(fi, l.start, "circular motion through three collinear points: it cannot be split");
            return;
        };
        let Some(via_ref) = m.via else { return };
        let PosRefKind::P(via_n) = via_ref.kind else { return };
        let Some(via_entry) = self.a.ls[fi].entry(via_n).copied() else { return };
        let via_vals = self.cart_values(fi, via_n).unwrap_or(*end_vals);
        let text = self.text(fi).to_owned();
        // Physical line split of the original C statement.
        let first_end = text[via_ref.span.1..l.end].find('\n').map(|p| via_ref.span.1 + p);
        let Some(first_nl) = first_end else {
            self.err_at(fi, l.start, "circular motion written on one line: expected the end point on a continuation line");
            return;
        };
        let first_line_end = if text.as_bytes().get(first_nl.wrapping_sub(1)) == Some(&b'\r') { first_nl - 1 } else { first_nl };
        let cont_start = first_nl + 1;
        if m.target.span.0 < cont_start {
            self.err_at(
                fi,
                l.start,
                "circular motion with its end point on the first line: expected the end point on the continuation line",
            );
            return;
        }
        let mut lines = Vec::new();
        let mut f0 = 0.0;
        for s in &segs[..segs.len() - 1] {
            let mid = arc.pose_at(start, end, (f0 + s.end_fraction) / 2.0);
            let stop = arc.pose_at(start, end, s.end_fraction);
            let vn = self.new_p(fi);
            let en = self.new_p(fi);
            let ve = self.entry_copy(fi, &via_entry, vn, &xyzwpr_from_pose(&mid, Some(&via_vals)));
            let ee = self.entry_copy(fi, end_entry, en, &xyzwpr_from_pose(&stop, Some(end_vals)));
            self.plans[fi].new_entries.push_str(&ve);
            self.plans[fi].new_entries.push_str(&ee);
            let first = format!("{}P[{vn}]{}", &text[l.colon + 1..via_ref.span.0], &text[via_ref.span.1..first_line_end]);
            let (sp, st) = self.speed_text(fi, m, s.feed);
            let cont = format!(
                "{}P[{en}]{}{}{}",
                &text[cont_start..m.target.span.0],
                &text[m.target.span.1..sp.0],
                st,
                self.tail_after_speed(fi, l, m, sp.1)
            );
            lines.push(NewLine::Double(first, cont));
            f0 = s.end_fraction;
        }
        // Last sub-arc: its via in the original entry if only this statement uses it.
        let mid = arc.pose_at(start, end, (f0 + 1.0) / 2.0);
        let vals = xyzwpr_from_pose(&mid, Some(&via_vals));
        let uses = self.p_use_count(fi, via_n);
        let executions = self.executions(fi, li);
        if uses == 1 && executions <= 1 {
            if let PosData::Cart { fields, .. } = via_entry.data {
                for (k, fld) in fields.iter().enumerate() {
                    let (span, t) = self.field_edit(fi, *fld, vals[k]);
                    self.plans[fi].edits.push(TextEdit {
                        span: SourceSpan { file: fi, start: span.0, end: span.1, line: via_entry.line_no },
                        text: t,
                    });
                }
            }
        } else {
            let vn = self.new_p(fi);
            let ve = self.entry_copy(fi, &via_entry, vn, &vals);
            self.plans[fi].new_entries.push_str(&ve);
            self.plans[fi].edits.push(TextEdit {
                span: SourceSpan { file: fi, start: via_ref.span.0, end: via_ref.span.1, line: l.line_no },
                text: format!("P[{vn}]"),
            });
        }
        self.plans[fi].inserts.entry(li).or_default().extend(lines);
        let (sp, st) = self.speed_text(fi, m, segs[segs.len() - 1].feed);
        self.plans[fi].edits.push(TextEdit { span: SourceSpan { file: fi, start: sp.0, end: sp.1, line: l.line_no }, text: st });
    }

    fn placement(&mut self, p: &PlacementEdit, options: &NcOptions) {
        let fname = self.files.first().map_or(String::new(), |f| f.name.clone());
        let finite = |i: &Isometry3<f64>| {
            i.translation.vector.iter().all(|x| x.is_finite()) && i.rotation.coords.iter().all(|x| x.is_finite())
        };
        if !finite(&p.old_frame) || !finite(&p.new_frame) {
            self.errors.general_error(&fname, "placement with non-finite frames: expected finite poses");
            return;
        }
        let user: BTreeMap<u32, usize> = self
            .a
            .motions
            .iter()
            .enumerate()
            .filter_map(|(i, m)| match m.frame {
                FrameId::Number(n) => Some((n, i)),
                _ => None,
            })
            .rev()
            .collect();
        if user.len() > 1 {
            let list: Vec<String> = user.keys().map(|n| n.to_string()).collect();
            self.errors.general_error(
                &fname,
                format!("the program uses user frames {}: a placement edit expects one workpiece frame", list.join(", ")),
            );
            return;
        }
        // World-frame targets: transform.
        let t = p.new_frame * p.old_frame.inverse();
        let mut done: HashSet<(usize, u32)> = HashSet::new();
        for (e, mo) in self.a.motions.iter().enumerate() {
            if mo.frame != FrameId::Base {
                continue;
            }
            let Some((fi, _, m)) = self.motion_stmt(e) else { continue };
            for r in m.via.iter().chain(std::iter::once(&m.target)) {
                let PosRefKind::P(n) = r.kind else { continue };
                if !done.insert((fi, n)) {
                    continue;
                }
                let Some(entry) = self.a.ls[fi].entry(n).copied() else { continue };
                match entry.data {
                    PosData::Joint { .. } => {
                        self.err_at(
                            fi,
                            r.span.0,
                            format!("P[{n}] is a joint position in the world frame: it cannot follow a new placement without inverse kinematics"),
                        );
                    }
                    PosData::Cart { v, fields } => {
                        let pose = t * pose_from_xyzwpr(&v);
                        let nv = xyzwpr_from_pose(&pose, Some(&v));
                        for k in 0..6 {
                            let (span, tx) = self.field_edit(fi, fields[k], nv[k]);
                            self.plans[fi].edits.push(TextEdit {
                                span: SourceSpan { file: fi, start: span.0, end: span.1, line: entry.line_no },
                                text: tx,
                            });
                        }
                    }
                }
            }
        }
        let a = self.a;
        for (fi, li, fr) in &a.omitted {
            if *fr == FrameId::Base {
                let at = a.ls[*fi].lines[*li].start;
                self.err_at(*fi, at, "target from a position register in the world frame: its values are not in the program, it cannot follow the new placement");
            }
        }
        let Some((&n, _)) = user.iter().next() else { return };
        let vals = xyzwpr_from_pose(&p.new_frame, None);
        let sets: Vec<UframeSet> = self.a.uframe_sets.iter().filter(|s| s.frame == n).copied().collect();
        if !sets.is_empty() {
            for s in sets {
                match s.editable {
                    Some(spans) => {
                        // A frame the program defines moves with the workpiece: t * frame (equal
                        // to the new frame when the program's frame is the old one).
                        let text = &self.files[s.file].text;
                        let mut defined = [0.0; 6];
                        for (k, sp) in spans.iter().enumerate() {
                            defined[k] = text.get(sp.0..sp.1).and_then(|v| v.trim().parse::<f64>().ok()).unwrap_or(0.0);
                        }
                        let moved = xyzwpr_from_pose(&(t * pose_from_xyzwpr(&defined)), Some(&defined));
                        for (k, sp) in spans.iter().enumerate() {
                            let dec = if k < 3 { 3 } else { 4 };
                            self.plans[s.file].edits.push(TextEdit {
                                span: SourceSpan { file: s.file, start: sp.0, end: sp.1, line: 0 },
                                text: fmt_fixed(moved[k], dec, false),
                            });
                        }
                    }
                    None => {
                        let l = self.a.ls[s.file].lines[s.line];
                        self.err_at(
                            s.file,
                            l.colon + 1,
                            format!("UFRAME[{n}] is set from PR[{}] whose values are not in the program: expected constant PR[{},1..6] assignments to re-place it", s.pr, s.pr),
                        );
                    }
                }
            }
            return;
        }
        let Some(k) = options.fanuc_frame_register else {
            self.errors.general_error(
                &fname,
                format!("the new placement is written as UFRAME[{n}]=PR[k]: set the Fanuc frame register option (a position register no other program uses)"),
            );
            return;
        };
        if self.a.prs_used.contains(&k) {
            self.errors.general_error(
                &fname,
                format!("PR[{k}] is used by the program: expected a free position register for the frame"),
            );
            return;
        }
        let Some(&(fi, li)) = self.a.first_use.get(&n) else { return };
        let mut lines = vec![NewLine::Single(format!("  !robomach: UFRAME[{n}] placement ;"))];
        lines.push(NewLine::Single(format!("  PR[{k}]=LPOS-LPOS ;")));
        for (i, v) in vals.iter().enumerate() {
            lines.push(NewLine::Single(format!("  PR[{k},{}]={} ;", i + 1, fmt_fixed(*v, if i < 3 { 3 } else { 4 }, false))));
        }
        lines.push(NewLine::Single(format!("  UFRAME[{n}]=PR[{k}] ;")));
        // Frame lines go before any split lines inserted at the same statement.
        let list = self.plans[fi].inserts.entry(li).or_default();
        let tail = std::mem::take(list);
        list.extend(lines);
        list.extend(tail);
    }

    /// All text edits: the collected ones, inserted statements, renumbering, new entries and
    /// `LINE_COUNT`.
    fn finish(&mut self) -> Vec<TextEdit> {
        let mut out = Vec::new();
        for fi in 0..self.plans.len() {
            let plan = std::mem::take(&mut self.plans[fi]);
            out.extend(plan.edits);
            let f = &self.a.ls[fi];
            let text = &self.files[fi].text;
            let inserted: usize = plan.inserts.values().map(Vec::len).sum();
            if inserted == 0 {
                continue;
            }
            if f.numbering == Numbering::Irregular {
                let at = f.lines.first().map_or(0, |l| l.start);
                self.errors.error(&f.name, text, at, "the statement numbers are not 1, 2, 3, ...: lines cannot be inserted");
                continue;
            }
            let numbered = f.numbering == Numbering::Sequential;
            let le = f.line_end;
            let mut k = 0usize;
            for (i, l) in f.lines.iter().enumerate() {
                let field = &text[l.start..l.colon];
                if let Some(ins) = plan.inserts.get(&i) {
                    let mut s = String::new();
                    for nl in ins {
                        k += 1;
                        let prefix = if numbered { number_field(field, k) } else { field.to_owned() };
                        match nl {
                            NewLine::Single(body) => s.push_str(&format!("{prefix}:{body}{le}")),
                            NewLine::Double(first, cont) => s.push_str(&format!("{prefix}:{first}{le}{cont}{le}")),
                        }
                    }
                    out.push(TextEdit { span: SourceSpan { file: fi, start: l.start, end: l.start, line: l.line_no }, text: s });
                }
                k += 1;
                if numbered && l.number != u32::try_from(k).ok() {
                    out.push(TextEdit {
                        span: SourceSpan { file: fi, start: l.start, end: l.colon, line: l.line_no },
                        text: number_field(field, k),
                    });
                }
            }
            if let Some((s, e)) = f.line_count {
                out.push(TextEdit { span: SourceSpan { file: fi, start: s, end: e, line: 0 }, text: k.to_string() });
            }
            if !plan.new_entries.is_empty() {
                let at = f.end_line.map_or(text.len(), |x| x.0);
                out.push(TextEdit { span: SourceSpan { file: fi, start: at, end: at, line: 0 }, text: plan.new_entries });
            }
        }
        out
    }
}

fn interpolate_line(a: &Isometry3<f64>, b: &Isometry3<f64>, t: f64) -> Isometry3<f64> {
    let p = a.translation.vector.lerp(&b.translation.vector, t);
    let q = a.rotation.try_slerp(&b.rotation, t, 1e-12).unwrap_or(a.rotation);
    Isometry3::from_parts(Translation3::from(p), q)
}

/// The circle through a start, via and end point.
#[derive(Debug, Clone, Copy)]
struct Arc3 {
    centre: Vector3<f64>,
    normal: Vector3<f64>,
    sweep: f64,
}

impl Arc3 {
    fn through(a: &Isometry3<f64>, b: &Isometry3<f64>, c: &Isometry3<f64>) -> Option<Arc3> {
        let (pa, pb, pc) = (a.translation.vector, b.translation.vector, c.translation.vector);
        let (u, v) = (pb - pa, pc - pa);
        let n = u.cross(&v);
        let nn = n.norm_squared();
        if nn < 1e-24 {
            return None;
        }
        let centre = pa + (v.cross(&n) * u.norm_squared() + n.cross(&u) * v.norm_squared()) / (2.0 * nn);
        let normal = n / nn.sqrt();
        let x = (pa - centre).normalize();
        let y = normal.cross(&x);
        let d = pc - centre;
        let mut sweep = d.dot(&y).atan2(d.dot(&x)).rem_euclid(std::f64::consts::TAU);
        if sweep < 1e-12 {
            sweep = std::f64::consts::TAU;
        }
        Some(Arc3 { centre, normal, sweep })
    }

    /// Pose at path fraction `t`: on the arc, orientation slerped from start to end.
    fn pose_at(&self, a: &Isometry3<f64>, c: &Isometry3<f64>, t: f64) -> Isometry3<f64> {
        let rot = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(self.normal), self.sweep * t);
        let p = self.centre + rot * (a.translation.vector - self.centre);
        let q = a.rotation.try_slerp(&c.rotation, t, 1e-12).unwrap_or(a.rotation);
        Isometry3::from_parts(Translation3::from(p), q)
    }
}

// =============================================================================================
// Pages
// =============================================================================================

fn page(files: Vec<SourceFile>, max: usize) -> Result<Vec<SourceFile>, Diagnostics> {
    let a = analyse(&files);
    if !a.errors.is_empty() {
        return Err(Diagnostics(a.errors));
    }
    let mut d = Diags::default();
    if max < 3 {
        d.general_error(
            files.first().map_or("", |f| f.name.as_str()),
            format!("max_lines_per_file = {max}: expected at least 3"),
        );
        return Err(Diagnostics(d.finish().0));
    }
    let names: HashSet<String> = a.ls.iter().zip(&files).map(|(f, sf)| f.name_upper(&sf.text)).collect();
    let mut out = Vec::with_capacity(files.len());
    for (fi, sf) in files.iter().enumerate() {
        let f = &a.ls[fi];
        if f.lines.len() <= max {
            out.push(sf.clone());
            continue;
        }
        match page_file(sf, f, max, &names) {
            Ok(pages) => out.extend(pages),
            Err((at, msg)) => match at {
                Some(at) => d.error(&sf.name, &sf.text, at, msg),
                None => d.general_error(&sf.name, msg),
            },
        }
    }
    if d.errors.is_empty() { Ok(out) } else { Err(Diagnostics(d.finish().0)) }
}

fn page_file(
    sf: &SourceFile,
    f: &LsFile,
    max: usize,
    names: &HashSet<String>,
) -> Result<Vec<SourceFile>, (Option<usize>, String)> {
    let text = &sf.text;
    let b = text.as_bytes();
    let le = f.line_end;
    for (i, l) in f.lines.iter().enumerate() {
        match l.stmt {
            Stmt::Flow | Stmt::Label => {
                return Err((Some(l.start), "a program with jumps or labels cannot be split into pages".into()));
            }
            Stmt::End if i + 1 != f.lines.len() => {
                return Err((Some(l.start), "END before the last statement: the program cannot be split into pages".into()));
            }
            _ => {}
        }
    }
    if f.numbering == Numbering::Irregular {
        return Err((
            f.lines.first().map(|l| l.start),
            "the statement numbers are not 1, 2, 3, ...: the program cannot be split into pages".into(),
        ));
    }
    let name = &text[f.prog_name.0..f.prog_name.1];
    let prog_rest = &text[f.prog_name.1..f.prog_line.1];
    let (mn_start, mn_next) = f.mn_line.ok_or_else(|| (None, "no /MN section".to_string()))?;
    let header = |count: usize| -> String {
        // /ATTR and /APPL as written, LINE_COUNT set.
        let (hs, he) = (f.prog_line.1, mn_start);
        match f.line_count {
            Some((s, e)) if s >= hs && e <= he => format!("{}{count}{}", &text[hs..s], &text[e..he]),
            _ => text[hs..he].to_owned(),
        }
    };
    let mn_header = &text[mn_start..mn_next];
    let pos_header = f.pos_line.map_or(format!("/POS{le}"), |(s, e)| text[s..e].to_owned());
    let end_part = f.end_line.map_or(format!("/END{le}"), |(s, _)| text[s..].to_owned());
    // Split statements into pages.
    let mut pages: Vec<(Vec<String>, std::ops::Range<usize>)> = Vec::new();
    let mut uframe: Option<String> = None;
    let mut utool: Option<String> = None;
    let mut i = 0;
    while i < f.lines.len() {
        let restate: Vec<String> =
            if pages.is_empty() { Vec::new() } else { uframe.iter().chain(utool.iter()).cloned().collect() };
        let room = max - restate.len();
        let j = (i + room).min(f.lines.len());
        for l in &f.lines[i..j] {
            let body = text[l.colon + 1..=l.semicolon].to_owned();
            match l.stmt {
                Stmt::UframeNum(_) => uframe = Some(body),
                Stmt::UtoolNum(_) => utool = Some(body),
                _ => {}
            }
        }
        pages.push((restate, i..j));
        i = j;
    }
    let count = pages.len();
    if count > max {
        return Err((
            None,
            format!("{count} pages need {count} CALL lines in the main program, more than {max}: raise max_lines_per_file"),
        ));
    }
    let (dir, ext) = split_file_name(&sf.name);
    let mut out = Vec::with_capacity(count + 1);
    // Main program.
    let mut main = String::with_capacity(1024 + 32 * count);
    main.push_str(&text[..f.prog_line.1]);
    main.push_str(&header(count));
    main.push_str(mn_header);
    let field = f.lines.first().map_or("   1", |l| &text[l.start..l.colon]);
    let mut page_names = Vec::with_capacity(count);
    for k in 1..=count {
        let pname = format!("{name}_{k}");
        if names.contains(&pname.to_ascii_uppercase()) {
            return Err((Some(f.prog_name.0), format!("page name {pname} is already a program of the set")));
        }
        let prefix = if f.numbering == Numbering::Sequential { number_field(field, k) } else { field.to_owned() };
        main.push_str(&format!("{prefix}:  CALL {pname} ;{le}"));
        page_names.push(pname);
    }
    main.push_str(&pos_header);
    main.push_str(&end_part);
    out.push(SourceFile { name: sf.name.clone(), path: sf.path.clone(), text: main });
    for (k, (restate, range)) in pages.iter().enumerate() {
        let pname = &page_names[k];
        let mut s = String::with_capacity(text.len() / count + 1024);
        s.push_str(&text[..f.prog_name.0]);
        s.push_str(pname);
        s.push_str(prog_rest);
        s.push_str(&header(restate.len() + range.len()));
        s.push_str(mn_header);
        let mut n = 0;
        for body in restate {
            n += 1;
            let prefix = if f.numbering == Numbering::Sequential { number_field(field, n) } else { field.to_owned() };
            s.push_str(&format!("{prefix}:{body}{le}"));
        }
        let mut used: HashSet<u32> = HashSet::new();
        for l in &f.lines[range.clone()] {
            n += 1;
            let fld = &text[l.start..l.colon];
            if f.numbering == Numbering::Sequential {
                s.push_str(&number_field(fld, n));
            } else {
                s.push_str(fld);
            }
            s.push_str(&text[l.colon..l.next]);
            if !text[l.colon..l.next].ends_with('\n') {
                s.push_str(le);
            }
            used.extend(p_refs(&b[l.start..l.end]));
        }
        s.push_str(&pos_header);
        for e in &f.entries {
            if used.contains(&e.n) {
                s.push_str(&text[e.start..e.next]);
                if !text[e.start..e.next].ends_with('\n') {
                    s.push_str(le);
                }
            }
        }
        s.push_str(&end_part);
        out.push(SourceFile { name: format!("{dir}{pname}{ext}"), path: None, text: s });
    }
    Ok(out)
}

/// Directory part (with its separator) and extension (with its dot) of a file name.
fn split_file_name(name: &str) -> (&str, &str) {
    let base_start = name.rfind(['/', '\\']).map_or(0, |p| p + 1);
    let base = &name[base_start..];
    let ext = base.rfind('.').map_or("", |p| &base[p..]);
    (&name[..base_start], ext)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
