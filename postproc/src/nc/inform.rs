//! Yaskawa INFORM jobs (`.JBI`, YRC1000 / DX200 / DX100 / NX100): lossless reader and
//! format-preserving writer for the common motion model ([`super`]).
//!
//! # Job layout read
//! ```text
//! /JOB
//! //NAME POCKET
//! //POS
//! ///NPOS 3,0,0,0,0,0            counts C, BC, EC, P, BP, EX
//! ///USER 1                      user frame of the following USER positions
//! ///TOOL 1                      tool of the following positions
//! ///POSTYPE USER                PULSE | BASE | ROBOT | USER
//! ///RECTAN                      or ///PULSE
//! ///RCONF 1,0,0,0,0,0,0,0       manipulator type (6 or more flags)
//! C00000=60.000,40.000,100.000,180.0000,0.0000,0.0000
//! //INST
//! ///DATE 2024/03/11 09:42      kept verbatim, like ///COMM, ///ATTR, ////FRAME, ///GROUP1, ///LVARS
//! NOP
//! MOVJ C00000 VJ=25.00
//! MOVL C00001 V=20.0 PL=3
//! END
//! ```
//! The pseudo-instructions of `//POS` are state: each holds for the position lines after it,
//! up to the next one of its kind (Yaskawa job data format, NX100 manual HW0481924 section 4.1.3).
//!
//! # Positions
//! - Cartesian (`///RECTAN`, `///POSTYPE BASE|ROBOT|USER`): `x,y,z` in mm and `Rx,Ry,Rz` in
//!   degrees; the orientation is the Yaskawa convention: fixed-axis rotations applied about X,
//!   then Y, then Z, `R = Rz(Rz) * Ry(Ry) * Rx(Rx)` (the "Yaskawa pose format" documented e.g. by
//!   the rc_visard / Basler robot-interface manuals; nalgebra's `from_euler_angles(roll, pitch,
//!   yaw)` is exactly this product). Targets become [`Target::Pose`] in metres.
//!   `BASE` and `ROBOT` positions are in [`FrameId::Base`] (`ROBOT` equals `BASE` on a cell
//!   without a base axis, a warning says so); `USER` positions are in `FrameId::Number(n)` of the
//!   `///USER n` in force. `TOOL` and `MTOOL` position types are errors.
//! - Pulses (`///PULSE`, `///POSTYPE PULSE`): six encoder counts `S,L,U,R,B,T`, converted to
//!   controller joint values `q_i = pulses_i / ppd_i` (degrees, then radians) with
//!   [`NcOptions::inform_pulses_per_degree`] (a robot parameter; a negative value counts against
//!   the axis direction). Without that option a job with PULSE positions is an error asking for it.
//! - `///RCONF`: the flags are kept verbatim in [`ArmConfiguration::raw`] (the text after
//!   `///RCONF`, e.g. `1,0,0,0,0,0,0,0`). The job-data format defines the first six:
//!   `<l>` 0 Flip / 1 No-flip, `<m>` 0 Upper arm / 1 Lower arm, `<n>` 0 Front / 1 Rear, then
//!   R >= 180, T >= 180, S >= 180 (DX100 and later write 8 or more). They are decoded into
//!   robomach's [`Configuration`] as
//!   `back = (n == 1)`, `elbow_down = (m == 1)`, `flip = (l == 0)`: robomach's `flip` is the
//!   wrist with B (q5) > 0, and the Yaskawa "Flip" form is the wrist bent to the positive B side
//!   (the natural tool-down pose of the GP225 with B < 0 is "No-flip", as in the Motoman
//!   knowledge-base job header whose tool-down point carries `RCONF 1,0,...`). The NX100
//!   operator's manual describes the Flip/No-flip type through the wrist (R-axis) position, so
//!   the `flip` mapping is the least certain of the three: check it on the teach pendant for a
//!   new robot. The R/T/S >= 180 flags have no counterpart and stay only in `raw`.
//!
//! # Motions
//! - `MOVJ C VJ=pct` -> [`Interpolation::Joint`], [`Feed::JointFraction`] (pct / 100).
//! - `MOVL C V=v` -> `Linear`; `MOVS C V=v` -> `Spline`; `V=` is a TCP speed in
//!   [`NcOptions::inform_speed_unit`] (default mm/s; cm/min the alternative) -> [`Feed::Tcp`] m/s.
//! - `MOVC`: consecutive MOVC instructions (no other move or CALL between them) form one arc run
//!   of at least three points `P1..Pk`. The motion to `P1` is a straight line (the controller
//!   moves linearly to the arc start); the motion to `Pj` (j >= 2) is [`Interpolation::Circular`]
//!   on the circle through `P(j-1), Pj, P(j+1)` (the last one through `P(k-2), P(k-1), Pk`), with
//!   `via` the point of that circle halfway (in angle) between `P(j-1)` and `Pj`, orientation
//!   slerped halfway. Runs of one or two points, PULSE points, points in different frames and
//!   collinear points are errors.
//! - Options `PL=0..8`, `CR=`, `ACC=`, `DEC=`, `UF#(n)`, `NWAIT`, `FPT`, `UNTIL ...` are read
//!   (and kept verbatim); `UF#(n)` naming another frame than the point's gives a warning.
//!   `BC`/`EC` base/station positions on a move are ignored with a warning.
//! - A move without its speed takes the speed in force: the last `V=` (`VJ=` for MOVJ) of an
//!   earlier move of the same job, or of a later `SPEED` instruction, whichever is last. A job
//!   starts with no speed in force (a called job does not inherit its caller's); a move with no
//!   speed in force is an error. [`Motion::feed_span`] points at the value in force.
//! - `CALL JOB:NAME`: the motions of job NAME (one of the further [`SourceFile`]s, found by its
//!   `//NAME`) are inlined in call order; a missing job is an error naming it, recursion is an
//!   error. An unconditional `RET` ends the job.
//! - Kept verbatim and ignored by the motion model: comments `'`, `TIMER`, `DOUT`, `WAIT`, `SET`,
//!   arithmetic, labels `*L`, ... Program flow (`JUMP`, labels, `IF`/`WHILE`/`FOR`/`SWITCH`,
//!   conditional `CALL`/`RET`) is read linearly (every instruction once, in order) with a
//!   warning; `MFRAME` and shift instructions (`SFTON`, `SFTOFF`, `MSHIFT`) give warnings (their
//!   data are position variables outside the job). `IMOV`, the `S`/`E` station and external-axis
//!   moves and position variables (`P`, `LP`, `BP`, `EX`) as targets are errors.
//!
//! # Writer ([`NcDialect::rewrite`])
//! - No edits: the files byte for byte.
//! - [`FeedEdit::Set`]: the `V=` value is replaced, written with as many decimals as the value in
//!   force has (`V=12.5` -> `V=8.3`). A motion whose speed is inherited gets its own `V=` after
//!   its target, and the next TCP move that inherited the same value gets that old value written
//!   out, so no other motion changes. MOVJ (joint speed) cannot take a TCP feed: error.
//! - [`FeedEdit::Split`]: new C points on the segment (MOVL and the straight approach to a MOVC
//!   arc: on the line, orientation slerped) or on the arc (MOVC segments: same fractions of the
//!   angle; only where every point of the run lies on one circle, else an error, since a new
//!   point would change the neighbouring arcs). Each new point gets a new move before the split
//!   one (`MOVL`, or `MOVC` on an arc) with its feed, the original move takes the last segment's
//!   feed. New moves copy the options of the original except `PL`, `CR`, `FPT` and write
//!   `PL=` of the original when it is 1..8, else `PL=1` (the split points lie on the programmed
//!   path, so rounding there keeps the path, while a fine stop would leave dwell marks).
//!   Every C index of the job is renumbered in `//POS` order so that the indices stay sequential
//!   (new points sit just before the point of the split move, under the same pseudo-instructions)
//!   and `///NPOS` gets the new C count. MOVS and MOVJ cannot be split (error).
//! - [`FeedEdit::Corrected`] (compensation): a new C point at every corrected segment end (the
//!   path point as for a split, moved by the correction in the job's frame); the segments but
//!   the last get new `MOVL` moves before the original one (options as for a split), and the
//!   original move goes to the last new point at the last feed (a `MOVC` becomes `MOVL`: the
//!   corrected points are not on a circle, so every move of a MOVC run must be corrected). The
//!   original C points stay in `//POS`. PULSE positions, MOVS and station axes are errors.
//! - [`PlacementEdit`]: user frames live in the controller (teaching them with `MFRAME` needs
//!   three taught points), so for a job whose positions are in a user frame (`///USER n` with
//!   `///POSTYPE USER`, or `UF#(n)` on a move) the writer leaves its targets unchanged and adds a
//!   file `UFRAME<n>.txt` holding the new frame as the operator enters it: origin X, Y, Z (mm)
//!   and Rx, Ry, Rz (degrees, the convention above) in the robot base, plus three teaching points
//!   ORG, XX, XY. A job without user frame has its Cartesian BASE/ROBOT targets transformed by
//!   `new_frame * old_frame^-1`; its PULSE positions are errors (they cannot follow without IK).
//!   A program using more than one user frame is an error.
//! - `max_lines_per_file`: a job longer than that becomes sub-jobs `NAME_1`, `NAME_2`, ... (each a
//!   complete job with its own `//POS` holding the points it uses, renumbered from C00000, the
//!   pseudo-instructions they need and a consistent `///NPOS`; the `//INST` header lines are
//!   copied) and a main job NAME that CALLs them in order. A MOVC run stays in one page; a move
//!   whose speed was inherited from an earlier page gets it written out. Jobs with program
//!   flow (JUMP, labels, IF, ...), a RET before the end or base/station positions cannot be
//!   paged (error), nor can a page name exceed 32 characters or collide with another job.
//!
//! INFORM jobs do not hold user-frame values (they live in the controller; `MFRAME` takes
//! position variables), so [`NcProgram::frames`] is always empty: a motion in `FrameId::Number(n)`
//! is in the job's workpiece frame (see [`super::motion_toolpath`]).
//!
//! # Robustness
//! Every diagnostic names file:line:col, shows the line and says what was expected; the reader
//! goes on after a bad line and reports all errors (at most [`MAX_ERRORS`]). No input panics;
//! C indices are at most 99999, call nesting at most [`MAX_CALL_DEPTH`], inlined motions at most
//! [`MAX_MOTIONS`], executed calls at most [`MAX_CALLS`].

use super::text_edit::{TextEdit, apply_edits, line_end_of};
use super::{
    ArmConfiguration, CorrectedSegment, DialectKind, Feed, FeedEdit, FeedSegment, FrameId, InformSpeedUnit, Interpolation,
    Motion, NcDialect, NcOptions, NcProgram, PlacementEdit, ProgramEdits, SourceFile, SourceSpan, Target,
};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use nalgebra::{Isometry3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use robomach::deviation::Configuration;
use robomach::robot::Joints;
use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::fmt::Write as _;

/// The Yaskawa INFORM dialect.
#[derive(Debug, Clone, Copy, Default)]
pub struct Inform;

/// The reader stops collecting after this many errors (one more says how many were dropped).
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept in [`NcProgram::warnings`].
pub const MAX_WARNINGS: usize = 200;
/// Deepest `CALL` nesting.
pub const MAX_CALL_DEPTH: usize = 64;
/// Most motions of a program after inlining the called jobs.
pub const MAX_MOTIONS: usize = 50_000_000;
/// Most `CALL`s executed while inlining.
pub const MAX_CALLS: usize = 10_000_000;
/// Largest C index (`C99999`).
const MAX_C_NUMBER: u32 = 99_999;
/// Longest job name of the YRC1000.
const MAX_NAME_CHARS: usize = 32;
/// Tolerance of the one-circle test of a MOVC run before splitting it [m].
const CIRCLE_TOL: f64 = 1e-6;

impl NcDialect for Inform {
    fn kind(&self) -> DialectKind {
        DialectKind::Inform
    }

    fn parse(&self, files: Vec<SourceFile>, options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        let model = analyse(&files, options, true)?;
        Ok(NcProgram {
            dialect: DialectKind::Inform,
            files,
            motions: model.motions,
            frames: Vec::new(),
            warnings: model.warnings,
        })
    }

    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        rewrite_program(program, edits, options)
    }
}

/// Fuzz entry: parse the bytes (lossy UTF-8) as one job, and on success rewrite with no edits
/// and check the output is the input.
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data).into_owned();
    let file = SourceFile { name: "fuzz.JBI".into(), path: None, text };
    let options = NcOptions { inform_pulses_per_degree: Some([100.0, -120.0, 130.0, 90.0, 95.0, 60.0]), ..NcOptions::default() };
    if let Ok(program) = Inform.parse(vec![file], &options) {
        let out = Inform.rewrite(&program, &ProgramEdits::default(), &options);
        assert!(matches!(&out, Ok(files) if *files == program.files), "rewrite without edits must give the input back");
    }
}

// ---------------------------------------------------------------------------------------------
// Lines, numbers, tokens
// ---------------------------------------------------------------------------------------------

/// A byte range `s..e` of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
struct Bytes {
    s: u32,
    e: u32,
}

impl Bytes {
    /// (Files are at most 4 GiB, see [`parse_job`].)
    fn new(s: usize, e: usize) -> Self {
        Bytes { s: s as u32, e: e as u32 }
    }
    fn s(&self) -> usize {
        self.s as usize
    }
    fn e(&self) -> usize {
        self.e as usize
    }
}

/// One line: `start..end` without the line end, `next` = start of the next line, `no` 1-based.
#[derive(Debug, Clone, Copy, Default)]
struct Line {
    start: u32,
    end: u32,
    next: u32,
    no: u32,
}

impl Line {
    fn start(&self) -> usize {
        self.start as usize
    }
    fn end(&self) -> usize {
        self.end as usize
    }
    fn next(&self) -> usize {
        self.next as usize
    }
    fn no(&self) -> usize {
        self.no as usize
    }
}

struct Lines<'a> {
    text: &'a str,
    pos: usize,
    no: usize,
}

fn lines(text: &str) -> Lines<'_> {
    Lines { text, pos: 0, no: 0 }
}

impl Iterator for Lines<'_> {
    type Item = Line;
    fn next(&mut self) -> Option<Line> {
        let len = self.text.len();
        if self.pos >= len {
            return None;
        }
        let rest = self.text.get(self.pos..).unwrap_or("");
        let (mut end, next) = match rest.find('\n') {
            Some(i) => (self.pos + i, self.pos + i + 1),
            None => (len, len),
        };
        if end > self.pos && self.text.as_bytes().get(end - 1) == Some(&b'\r') {
            end -= 1;
        }
        self.no += 1;
        let line = Line { start: self.pos as u32, end: end as u32, next: next as u32, no: self.no as u32 };
        self.pos = next;
        Some(line)
    }
}

fn count_lines(text: &str) -> usize {
    let n = text.bytes().filter(|&b| b == b'\n').count();
    if text.is_empty() || text.ends_with('\n') { n } else { n + 1 }
}

fn is_ws(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | 0x0b | 0x0c)
}

/// The line without leading and trailing blanks (and a byte-order mark at the file start).
fn trimmed(text: &str, line: &Line) -> Bytes {
    let b = text.as_bytes();
    let (mut s, mut e) = (line.start(), line.end());
    if s == 0 && text.starts_with('\u{feff}') {
        s = 3.min(e);
    }
    while s < e && b.get(s).is_some_and(|&c| is_ws(c)) {
        s += 1;
    }
    while e > s && b.get(e - 1).is_some_and(|&c| is_ws(c)) {
        e -= 1;
    }
    Bytes::new(s, e)
}

fn skip_ws(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end && b.get(i).is_some_and(|&c| is_ws(c)) {
        i += 1;
    }
    i
}

/// First word of `r` and the rest (trimmed).
fn split_word(text: &str, r: Bytes) -> (Bytes, Bytes) {
    let b = text.as_bytes();
    let mut i = r.s();
    while i < r.e() && b.get(i).is_some_and(|&c| !is_ws(c)) {
        i += 1;
    }
    (Bytes::new(r.s(), i), Bytes::new(skip_ws(b, i, r.e()), r.e()))
}

fn slice(text: &str, r: Bytes) -> &str {
    text.get(r.s()..r.e()).unwrap_or("")
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21,
    1e22,
];

/// A decimal as INFORM writes it: optional sign, digits, optional fraction, no exponent.
/// Short numbers are converted exactly (integer mantissa divided by an exact power of ten).
fn parse_decimal(s: &str) -> Option<f64> {
    let b = s.as_bytes();
    let (neg, mut i) = match b.first() {
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        _ => (false, 0),
    };
    let (mut mant, mut digits, mut frac, mut dot) = (0u64, 0usize, 0usize, false);
    while let Some(&c) = b.get(i) {
        match c {
            b'0'..=b'9' => {
                digits += 1;
                if dot {
                    frac += 1;
                }
                if digits <= 15 {
                    mant = mant * 10 + u64::from(c - b'0');
                }
            }
            b'.' if !dot => dot = true,
            _ => return None,
        }
        i += 1;
    }
    if digits == 0 {
        return None;
    }
    let v = match POW10.get(frac) {
        Some(p) if digits <= 15 => mant as f64 / p,
        _ => s.parse::<f64>().ok()?,
    };
    let v = if neg { -v } else { v };
    v.is_finite().then_some(v)
}

fn parse_uint(s: &str) -> Option<u64> {
    if s.is_empty() || s.len() > 15 || !s.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

fn decimals(s: &str) -> usize {
    s.find('.').map_or(0, |p| s.len() - p - 1)
}

/// A token of a statement: a word (`key`) or `key=value` (blanks around `=` allowed).
#[derive(Debug, Clone, Copy)]
struct Tok {
    key: Bytes,
    value: Option<Bytes>,
}

impl Tok {
    fn end(&self) -> usize {
        self.value.map_or(self.key.e(), |v| v.e())
    }
}

fn tokens(text: &str, r: Bytes, out: &mut Vec<Tok>) {
    out.clear();
    let b = text.as_bytes();
    let mut i = r.s();
    loop {
        i = skip_ws(b, i, r.e());
        if i >= r.e() {
            break;
        }
        let ks = i;
        while i < r.e() && b.get(i).is_some_and(|&c| !is_ws(c) && c != b'=') {
            i += 1;
        }
        let ke = i;
        let j = skip_ws(b, i, r.e());
        if j < r.e() && b.get(j) == Some(&b'=') {
            let vs = skip_ws(b, j + 1, r.e());
            let mut k = vs;
            while k < r.e() && b.get(k).is_some_and(|&c| !is_ws(c)) {
                k += 1;
            }
            out.push(Tok { key: Bytes::new(ks, ke), value: Some(Bytes::new(vs, k)) });
            i = k;
        } else {
            out.push(Tok { key: Bytes::new(ks, ke), value: None });
        }
    }
}

/// `C00012` -> 12 (1 to 5 digits after the letters `prefix`).
fn point_ref(t: &str, prefix: &str) -> Option<u32> {
    let digits = t.strip_prefix(prefix)?;
    if digits.is_empty() || digits.len() > 5 || !digits.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

// ---------------------------------------------------------------------------------------------
// Diagnostics sink
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Default)]
struct Sink {
    errors: Vec<Diagnostic>,
    warnings: Vec<Diagnostic>,
    lost_errors: usize,
    lost_warnings: usize,
    first_file: String,
}

impl Sink {
    fn push(&mut self, severity: Severity, file: &SourceFile, line: &Line, at: usize, msg: String) {
        let list_full = match severity {
            Severity::Error => self.errors.len() >= MAX_ERRORS,
            Severity::Warning => self.warnings.len() >= MAX_WARNINGS,
        };
        if list_full {
            match severity {
                Severity::Error => self.lost_errors += 1,
                Severity::Warning => self.lost_warnings += 1,
            }
            return;
        }
        let at = at.clamp(line.start(), line.end().max(line.start()));
        let column = file.text.get(line.start()..at).map_or(1, |s| s.chars().count() + 1);
        let text = file.text.get(line.start()..line.end()).unwrap_or("");
        let d = Diagnostic::new(severity, &file.name, line.no(), column, text, msg);
        match severity {
            Severity::Error => self.errors.push(d),
            Severity::Warning => self.warnings.push(d),
        }
    }

    fn general(&mut self, msg: String) {
        let d = Diagnostic::error(&self.first_file, 0, 0, "", msg);
        self.errors.push(d);
    }

    fn full(&self) -> bool {
        self.errors.len() >= MAX_ERRORS
    }

    fn has_errors(&self) -> bool {
        !self.errors.is_empty()
    }

    fn into_errors(mut self) -> Diagnostics {
        // In file order, then by line and column (some checks report when a run of lines ends).
        let mut start = 0;
        while start < self.errors.len() {
            let name = self.errors.get(start).map(|d| d.file.clone()).unwrap_or_default();
            let len = self.errors.iter().skip(start).take_while(|d| d.file == name).count();
            if let Some(group) = self.errors.get_mut(start..start + len) {
                group.sort_by_key(|d| (d.line, d.column));
            }
            start += len.max(1);
        }
        if self.lost_errors > 0 {
            let msg = format!("{} more errors not shown (the reader stops listing after {MAX_ERRORS})", self.lost_errors);
            self.errors.push(Diagnostic::error(&self.first_file, 0, 0, "", msg));
        }
        Diagnostics(self.errors)
    }

    fn into_warnings(mut self) -> Vec<Diagnostic> {
        if self.lost_warnings > 0 {
            let msg = format!("{} more warnings not shown", self.lost_warnings);
            self.warnings.push(Diagnostic::warning(&self.first_file, 0, 0, "", msg));
        }
        self.warnings
    }
}

// ---------------------------------------------------------------------------------------------
// Job model
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PosType {
    Pulse,
    Base,
    Robot,
    User,
    Tool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ValueKind {
    Pulse,
    Rectan,
}

/// The `//POS` pseudo-instructions in force (value, and the line that set it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct PosState {
    user: Option<(u32, Bytes)>,
    tool: Option<(u32, Bytes)>,
    postype: Option<(PosType, Bytes)>,
    kind: Option<(ValueKind, Bytes)>,
    rconf: Option<u32>,
}

#[derive(Debug, Clone)]
struct Rconf {
    raw: String,
    decoded: Option<Configuration>,
    line: Bytes,
}

/// What a position line is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PKind {
    Pulse,
    Base,
    User(u32),
    Bad,
}

#[derive(Debug, Clone)]
struct Point {
    number: u32,
    /// Line start (with indentation) and content end.
    line_start: usize,
    content: Bytes,
    line_no: usize,
    /// The digits of the label.
    label: Bytes,
    /// The text after `=`.
    values: Bytes,
    v: [f64; 6],
    state: u32,
    kind: PKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    J,
    L,
    C,
    S,
}

impl Op {
    fn word(self) -> &'static str {
        match self {
            Op::J => "MOVJ",
            Op::L => "MOVL",
            Op::C => "MOVC",
            Op::S => "MOVS",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SpeedKey {
    V,
    Vj,
}

impl SpeedKey {
    fn word(self) -> &'static str {
        match self {
            SpeedKey::V => "V",
            SpeedKey::Vj => "VJ",
        }
    }
}

/// A speed value written in the job.
#[derive(Debug, Clone, Copy)]
struct SpeedTok {
    key: SpeedKey,
    value: Bytes,
    v: f64,
    line_no: u32,
}

#[derive(Debug, Clone)]
struct Move {
    op: Op,
    stmt: u32,
    point: Option<u32>,
    /// Digits of the target (`00012` of `C00012`) and the end of the target token.
    digits: Bytes,
    target_end: usize,
    /// Index into `Job::speeds`: the move's own speed, and the speed in force.
    own: Option<u32>,
    speed: Option<u32>,
    pl: Option<u8>,
    uf: Option<u32>,
    /// MOVC run and position in it.
    run: Option<(u32, u32)>,
    via: Option<Box<Target>>,
    ext_axes: bool,
    ok: bool,
}

#[derive(Debug, Clone)]
enum StmtKind {
    Move(u32),
    /// Index into [`Job::calls`].
    Call(u32),
    Speed {
        v: bool,
        vj: bool,
    },
    Ret {
        conditional: bool,
    },
    Flow,
    Other,
}

/// A `CALL JOB:name` and the job it calls.
#[derive(Debug, Clone)]
struct CallRef {
    name: String,
    target: Option<u32>,
}

#[derive(Debug, Clone)]
struct Stmt {
    line: Line,
    content: Bytes,
    kind: StmtKind,
}

#[derive(Debug, Clone)]
struct Npos {
    counts: [u64; 6],
    first: Bytes,
}

#[derive(Debug, Default)]
struct Job {
    file: usize,
    name: String,
    name_line: Line,
    npos: Option<Npos>,
    points: Vec<Point>,
    by_number: Vec<u32>,
    states: Vec<PosState>,
    rconfs: Vec<Rconf>,
    speeds: Vec<SpeedTok>,
    other_points: usize,
    /// Whole lines between `//INST` and `NOP`.
    header: Bytes,
    header_lines: usize,
    stmts: Vec<Stmt>,
    calls: Vec<CallRef>,
    moves: Vec<Move>,
    runs: Vec<Vec<u32>>,
    has_flow: bool,
    early_ret: bool,
    line_count: usize,
}

impl Job {
    fn point_index(&self, number: u32) -> Option<u32> {
        self.by_number.get(number as usize).copied().filter(|&i| i != u32::MAX)
    }
    fn state_of(&self, p: &Point) -> PosState {
        self.states.get(p.state as usize).copied().unwrap_or_default()
    }
    fn speed(&self, i: Option<u32>) -> Option<SpeedTok> {
        i.and_then(|i| self.speeds.get(i as usize)).copied()
    }
}

// ---------------------------------------------------------------------------------------------
// Job parser
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sec {
    Start,
    Head,
    Pos,
    InstHeader,
    Body,
    Done,
}

struct JobParser<'a> {
    file: &'a SourceFile,
    text: &'a str,
    opts: &'a NcOptions,
    sink: &'a mut Sink,
    job: Job,
    sec: Sec,
    state: PosState,
    state_dirty: bool,
    kind_cache: Option<PKind>,
    robot_warned: bool,
    pulse_reported: bool,
    flow_warned: bool,
    modal_v: Option<u32>,
    modal_vj: Option<u32>,
    run: Vec<u32>,
    toks: Vec<Tok>,
    header_start: Option<usize>,
    last_line: Line,
    after_end_warned: bool,
}

fn parse_job(fi: usize, file: &SourceFile, opts: &NcOptions, sink: &mut Sink) -> Option<Job> {
    if file.text.len() >= u32::MAX as usize {
        let first = Line { start: 0, end: 0, next: 0, no: 1 };
        sink.push(Severity::Error, file, &first, 0, "file larger than 4 GiB: expected a job of a robot controller".into());
        return None;
    }
    let mut p = JobParser {
        file,
        text: &file.text,
        opts,
        sink,
        job: Job { file: fi, ..Job::default() },
        sec: Sec::Start,
        state: PosState::default(),
        state_dirty: true,
        kind_cache: None,
        robot_warned: false,
        pulse_reported: false,
        flow_warned: false,
        modal_v: None,
        modal_vj: None,
        run: Vec::new(),
        toks: Vec::with_capacity(16),
        header_start: None,
        last_line: Line::default(),
        after_end_warned: false,
    };
    for line in lines(&file.text) {
        p.last_line = line;
        p.job.line_count = line.no();
        if p.sink.full() {
            break;
        }
        if !p.line(&line) {
            return None;
        }
    }
    p.finish()
}

impl<'a> JobParser<'a> {
    fn err(&mut self, line: &Line, at: usize, msg: impl Into<String>) {
        self.sink.push(Severity::Error, self.file, line, at, msg.into());
    }
    fn warn(&mut self, line: &Line, at: usize, msg: impl Into<String>) {
        self.sink.push(Severity::Warning, self.file, line, at, msg.into());
    }

    /// One line; false = give up on this file.
    fn line(&mut self, line: &Line) -> bool {
        let c = trimmed(self.text, line);
        let t = slice(self.text, c);
        if t.is_empty() && self.sec != Sec::Body {
            return true;
        }
        match self.sec {
            Sec::Start => {
                if t != "/JOB" {
                    self.err(line, c.s(), "expected /JOB: an INFORM job file starts with the line /JOB");
                    return false;
                }
                self.sec = Sec::Head;
            }
            Sec::Head => self.head_line(line, c, t),
            Sec::Pos => self.pos_line(line, c, t),
            Sec::InstHeader => {
                if t == "NOP" {
                    self.end_header(line);
                    self.job.stmts.push(Stmt { line: *line, content: c, kind: StmtKind::Other });
                } else if !t.starts_with("///") {
                    self.err(
                        line,
                        c.s(),
                        "expected NOP: the //INST header (///DATE, ///ATTR, ...) is followed by NOP before the first instruction",
                    );
                    self.end_header(line);
                    self.body_line(line, c, t);
                }
            }
            Sec::Body => self.body_line(line, c, t),
            Sec::Done => {
                if !t.is_empty() && !self.after_end_warned {
                    self.after_end_warned = true;
                    self.warn(line, c.s(), "text after END is ignored");
                }
            }
        }
        true
    }

    fn head_line(&mut self, line: &Line, c: Bytes, t: &str) {
        let (w, rest) = split_word(self.text, c);
        match slice(self.text, w) {
            "//NAME" => {
                let name = slice(self.text, rest);
                if name.is_empty() || name.bytes().any(is_ws) {
                    self.err(line, rest.s(), "expected the job name after //NAME (one word, up to 32 characters)");
                } else if !self.job.name.is_empty() {
                    self.err(line, c.s(), "second //NAME: expected one //NAME line per job");
                } else {
                    if name.chars().count() > MAX_NAME_CHARS {
                        self.warn(line, rest.s(), "job name longer than 32 characters: the YRC1000 does not accept it");
                    }
                    self.job.name = name.to_owned();
                    self.job.name_line = *line;
                }
            }
            "//POS" => self.sec = Sec::Pos,
            "//INST" => self.start_inst(line),
            _ if t.starts_with("//") && !t.starts_with("///") => {
                self.warn(line, c.s(), format!("section {} is kept but not read", slice(self.text, w)));
            }
            _ => self.err(line, c.s(), "expected //NAME, //POS or //INST after /JOB"),
        }
    }

    fn end_header(&mut self, line: &Line) {
        let start = self.header_start.unwrap_or(line.start()).min(line.start());
        self.job.header = Bytes::new(start, line.start());
        self.job.header_lines = count_lines(slice(self.text, self.job.header));
        self.sec = Sec::Body;
    }

    fn start_inst(&mut self, line: &Line) {
        if self.job.name.is_empty() {
            self.err(line, line.start(), "expected //NAME <job name> before //INST");
        }
        self.sec = Sec::InstHeader;
        self.header_start = Some(line.next());
    }

    fn set_state(&mut self) {
        self.state_dirty = true;
        self.kind_cache = None;
    }

    fn pos_line(&mut self, line: &Line, c: Bytes, t: &str) {
        let first = t.as_bytes().first().copied().unwrap_or(0);
        if first == b'/' {
            let (w, rest) = split_word(self.text, c);
            let r = slice(self.text, rest);
            match slice(self.text, w) {
                "//INST" => self.start_inst(line),
                "///NPOS" => self.npos(line, rest),
                "///USER" => match parse_uint(r).filter(|&n| n <= 63) {
                    Some(n) => {
                        self.state.user = Some((n as u32, c));
                        self.set_state();
                    }
                    None => self.err(line, rest.s(), "expected the user frame number after ///USER (0 to 63)"),
                },
                "///TOOL" => match parse_uint(r).filter(|&n| n <= 63) {
                    Some(n) => {
                        self.state.tool = Some((n as u32, c));
                        self.set_state();
                    }
                    None => self.err(line, rest.s(), "expected the tool number after ///TOOL (0 to 63)"),
                },
                "///POSTYPE" => {
                    let pt = match r {
                        "PULSE" => Some(PosType::Pulse),
                        "BASE" => Some(PosType::Base),
                        "ROBOT" => Some(PosType::Robot),
                        "USER" => Some(PosType::User),
                        "TOOL" | "MTOOL" => {
                            self.err(
                                line,
                                rest.s(),
                                format!("///POSTYPE {r} (positions in the tool frame) is not supported: expected PULSE, BASE, ROBOT or USER"),
                            );
                            Some(PosType::Tool)
                        }
                        _ => {
                            self.err(line, rest.s(), "expected the position type after ///POSTYPE: PULSE, BASE, ROBOT or USER");
                            None
                        }
                    };
                    if let Some(pt) = pt {
                        self.state.postype = Some((pt, c));
                        self.set_state();
                    }
                }
                "///PULSE" | "///RECTAN" if r.is_empty() => {
                    let k = if slice(self.text, w) == "///PULSE" { ValueKind::Pulse } else { ValueKind::Rectan };
                    self.state.kind = Some((k, c));
                    self.set_state();
                }
                "///RCONF" => self.rconf(line, c, rest),
                word if word.starts_with("///") => {
                    self.warn(line, c.s(), format!("pseudo-instruction {word} is kept but not read"));
                }
                _ => self.err(line, c.s(), "expected a position line (C00000=...), a pseudo-instruction (///...) or //INST"),
            }
            return;
        }
        self.point_line(line, c, t);
    }

    fn npos(&mut self, line: &Line, rest: Bytes) {
        if self.job.npos.is_some() {
            self.err(line, rest.s(), "second ///NPOS: expected one per job");
            return;
        }
        let text = slice(self.text, rest);
        let mut counts = [0u64; 6];
        let mut first = Bytes::default();
        let mut n = 0;
        let mut at = rest.s();
        for part in text.split(',') {
            let lead = part.len() - part.trim_start().len();
            let p = part.trim();
            match (counts.get_mut(n), parse_uint(p)) {
                (Some(slot), Some(v)) => {
                    *slot = v;
                    if n == 0 {
                        first = Bytes::new(at + lead, at + lead + p.len());
                    }
                }
                _ => {
                    self.err(line, at + lead, "expected ///NPOS with six counts: C,BC,EC,P,BP,EX (e.g. ///NPOS 12,0,0,0,0,0)");
                    return;
                }
            }
            n += 1;
            at += part.len() + 1;
        }
        if n != 6 {
            self.err(line, rest.s(), "expected ///NPOS with six counts: C,BC,EC,P,BP,EX (e.g. ///NPOS 12,0,0,0,0,0)");
            return;
        }
        self.job.npos = Some(Npos { counts, first });
    }

    fn rconf(&mut self, line: &Line, c: Bytes, rest: Bytes) {
        let raw = slice(self.text, rest);
        let mut flags = [0u8; 3];
        let mut count = 0usize;
        let mut at = rest.s();
        for part in raw.split(',') {
            let lead = part.len() - part.trim_start().len();
            let f = part.trim();
            let value = match f {
                "0" => 0,
                "1" => 1,
                _ if count >= 6 && parse_uint(f).is_some() => 0,
                _ => {
                    self.err(line, at + lead, "expected the ///RCONF flags as 0 or 1 separated by commas (flip, lower arm, rear, R>=180, T>=180, S>=180, ...)");
                    return;
                }
            };
            if let Some(slot) = flags.get_mut(count) {
                *slot = value;
            }
            count += 1;
            at += part.len() + 1;
        }
        if count < 6 {
            self.err(line, rest.s(), format!("///RCONF has {count} flags: expected at least 6 (8 or more on DX100 and later)"));
            return;
        }
        let decoded = Configuration { flip: flags[0] == 0, elbow_down: flags[1] == 1, back: flags[2] == 1 };
        self.job.rconfs.push(Rconf { raw: raw.to_owned(), decoded: Some(decoded), line: c });
        self.state.rconf = Some((self.job.rconfs.len() - 1) as u32);
        self.set_state();
    }

    fn classify(&mut self, line: &Line, at: usize) -> PKind {
        if let Some(k) = self.kind_cache {
            return k;
        }
        let kind = match (self.state.postype.map(|p| p.0), self.state.kind.map(|k| k.0)) {
            (None, _) => {
                self.err(
                    line,
                    at,
                    "expected ///POSTYPE (PULSE, BASE, ROBOT or USER) and ///PULSE or ///RECTAN before the positions",
                );
                PKind::Bad
            }
            (Some(PosType::Tool), _) => PKind::Bad,
            (Some(PosType::Pulse), None | Some(ValueKind::Pulse)) => PKind::Pulse,
            (Some(PosType::Pulse), Some(ValueKind::Rectan)) => {
                self.err(line, at, "///POSTYPE PULSE does not match ///RECTAN: expected ///PULSE with pulse positions");
                PKind::Bad
            }
            (Some(_), Some(ValueKind::Pulse)) => {
                self.err(line, at, "///PULSE does not match the Cartesian ///POSTYPE: expected ///RECTAN (or ///POSTYPE PULSE)");
                PKind::Bad
            }
            (Some(PosType::Base), _) => PKind::Base,
            (Some(PosType::Robot), _) => {
                if !self.robot_warned {
                    self.robot_warned = true;
                    self.warn(line, at, "ROBOT coordinates are taken as BASE coordinates (the cell has no base axis)");
                }
                PKind::Base
            }
            (Some(PosType::User), _) => match self.state.user {
                Some((n, _)) => PKind::User(n),
                None => {
                    self.err(line, at, "///POSTYPE USER needs the user frame: expected ///USER n before the positions");
                    PKind::Bad
                }
            },
        };
        self.kind_cache = Some(kind);
        kind
    }

    fn point_line(&mut self, line: &Line, c: Bytes, t: &str) {
        let b = t.as_bytes();
        let letters = b.iter().take_while(|c| c.is_ascii_uppercase()).count();
        let digits = b.iter().skip(letters).take_while(|c| c.is_ascii_digit()).count();
        let eq = t.find('=');
        let expected =
            "expected a position line Cnnnnn=x,y,z,Rx,Ry,Rz (or six pulse counts), a pseudo-instruction (///...) or //INST";
        let Some(eq) =
            eq.filter(|&e| letters > 0 && digits > 0 && t.get(letters + digits..e).is_some_and(|s| s.trim().is_empty()))
        else {
            self.err(line, c.s(), expected);
            return;
        };
        let prefix = t.get(..letters).unwrap_or("");
        if prefix != "C" {
            self.job.other_points += 1;
            self.warn(line, c.s(), format!("{prefix} positions (base/station axes, variables) are kept but not read"));
            return;
        }
        let label = Bytes::new(c.s() + 1, c.s() + 1 + digits);
        let Some(number) = t.get(1..1 + digits).and_then(|d| if digits <= 5 { d.parse::<u32>().ok() } else { None }) else {
            self.err(line, label.s(), "expected a C index of at most 5 digits (C00000 to C99999)");
            return;
        };
        // values
        let vs = c.s() + eq + 1;
        let values = Bytes::new(skip_ws(self.text.as_bytes(), vs, c.e()), c.e());
        let mut v = [0.0; 6];
        let mut n = 0;
        let mut at = values.s();
        let mut bad = false;
        for part in slice(self.text, values).split(',') {
            let lead = part.len() - part.trim_start().len();
            match (v.get_mut(n), parse_decimal(part.trim())) {
                (Some(slot), Some(x)) => *slot = x,
                (Some(_), None) => {
                    self.err(line, at + lead, "expected a number (digits with an optional sign and decimal point)");
                    bad = true;
                    break;
                }
                (None, _) => {}
            }
            n += 1;
            at += part.len() + 1;
        }
        if !bad && n != 6 {
            self.err(
                line,
                values.s(),
                format!("expected 6 comma-separated values (x,y,z,Rx,Ry,Rz or six pulse counts), found {n}"),
            );
            bad = true;
        }
        let kind = self.classify(line, c.s());
        let kind = if bad { PKind::Bad } else { kind };
        if kind == PKind::Pulse && self.opts.inform_pulses_per_degree.is_none() && !self.pulse_reported {
            self.pulse_reported = true;
            self.err(
                line,
                values.s(),
                "PULSE positions need NcOptions::inform_pulses_per_degree (the robot's pulses per degree of S, L, U, R, B, T): none given",
            );
        }
        if self.state_dirty {
            self.job.states.push(self.state);
            self.state_dirty = false;
        }
        let idx = self.job.points.len() as u32;
        let slot = number as usize;
        if self.job.by_number.len() <= slot {
            self.job.by_number.resize(slot + 1, u32::MAX);
        }
        if let Some(prev) = self.job.by_number.get(slot).copied().filter(|&i| i != u32::MAX) {
            let prev_line = self.job.points.get(prev as usize).map_or(0, |p| p.line_no);
            self.err(
                line,
                c.s(),
                format!("C{number:05} is defined twice (first on line {prev_line}): expected each C index once"),
            );
            return;
        }
        if let Some(s) = self.job.by_number.get_mut(slot) {
            *s = idx;
        }
        self.job.points.push(Point {
            number,
            line_start: line.start(),
            content: c,
            line_no: line.no(),
            label,
            values,
            v,
            state: (self.job.states.len().max(1) - 1) as u32,
            kind,
        });
    }

    fn flow(&mut self, line: &Line, at: usize, what: &str) {
        self.job.has_flow = true;
        if !self.flow_warned {
            self.flow_warned = true;
            self.warn(
                line,
                at,
                format!("{what}: program flow is not followed, the job is read linearly (every instruction once, in order)"),
            );
        }
    }

    fn body_line(&mut self, line: &Line, c: Bytes, t: &str) {
        let mut kind = StmtKind::Other;
        let first = t.as_bytes().first().copied().unwrap_or(0);
        if first == b'\'' || t.is_empty() {
            // comment or blank line
        } else if first == b'*' {
            self.flow(line, c.s(), "label");
        } else {
            let (w, rest) = split_word(self.text, c);
            match slice(self.text, w) {
                "END" if slice(self.text, rest).is_empty() => {
                    self.close_run();
                    self.sec = Sec::Done;
                    return;
                }
                "MOVJ" => kind = self.move_stmt(line, c, Op::J),
                "MOVL" => kind = self.move_stmt(line, c, Op::L),
                "MOVC" => kind = self.move_stmt(line, c, Op::C),
                "MOVS" => kind = self.move_stmt(line, c, Op::S),
                "CALL" => {
                    self.close_run();
                    kind = self.call_stmt(line, rest);
                }
                "SPEED" => kind = self.speed_stmt(line, c),
                "RET" => {
                    self.close_run();
                    let conditional = !slice(self.text, rest).is_empty();
                    if conditional {
                        self.flow(line, c.s(), "conditional RET");
                    }
                    kind = StmtKind::Ret { conditional };
                }
                "JUMP" => {
                    self.flow(line, c.s(), "JUMP");
                    kind = StmtKind::Flow;
                }
                "IF" | "ELSEIF" | "ELSE" | "ENDIF" | "WHILE" | "ENDWHILE" | "FOR" | "NEXT" | "SWITCH" | "CASE" | "DEFAULT"
                | "ENDSWITCH" => {
                    self.flow(line, c.s(), "structured program flow");
                    kind = StmtKind::Flow;
                }
                "IMOV" | "SMOVJ" | "SMOVL" | "SMOVC" | "SMOVS" | "SIMOV" | "EMOVJ" | "EMOVL" | "EMOVC" | "EMOVS" | "EIMOVL"
                | "EIMOVC" | "EIMOVS" => {
                    let word = slice(self.text, w).to_owned();
                    self.err(line, c.s(), format!("{word} is not supported: expected MOVJ, MOVL, MOVC or MOVS with a C point"));
                }
                "MFRAME" => self.warn(
                    line,
                    c.s(),
                    "MFRAME teaches a user frame at run time from position variables that are not in the job: not applied",
                ),
                "SFTON" | "SFTOFF" | "MSHIFT" => {
                    self.warn(line, c.s(), "shift instructions are not applied: the motions are read unshifted");
                }
                word if word.bytes().any(|b| b.is_ascii_lowercase()) => {
                    let msg =
                        format!("instruction '{word}' is kept but not read: INFORM instructions are upper case (MOVL, not movl)");
                    self.warn(line, c.s(), msg);
                }
                _ => {}
            }
        }
        self.job.stmts.push(Stmt { line: *line, content: c, kind });
    }

    fn close_run(&mut self) {
        if self.run.is_empty() {
            return;
        }
        let run = std::mem::take(&mut self.run);
        if run.len() < 3 {
            if let Some(m) = run.first().and_then(|&m| self.job.moves.get(m as usize)) {
                let st = m.stmt as usize;
                if let Some(s) = self.job.stmts.get(st).cloned() {
                    self.err(
                        &s.line,
                        s.content.s(),
                        format!("MOVC needs at least 3 consecutive MOVC points (arc start, a point on the arc, arc end): this arc has {}", run.len()),
                    );
                }
            }
            for &m in &run {
                if let Some(mv) = self.job.moves.get_mut(m as usize) {
                    mv.ok = false;
                }
            }
            return;
        }
        let r = self.job.runs.len() as u32;
        for (k, &m) in run.iter().enumerate() {
            if let Some(mv) = self.job.moves.get_mut(m as usize) {
                mv.run = Some((r, k as u32));
            }
        }
        self.job.runs.push(run);
    }

    fn push_speed(&mut self, key: SpeedKey, value: Bytes, v: f64, line: &Line) -> u32 {
        self.job.speeds.push(SpeedTok { key, value, v, line_no: line.no });
        (self.job.speeds.len() - 1) as u32
    }

    fn move_stmt(&mut self, line: &Line, c: Bytes, op: Op) -> StmtKind {
        let mut toks = std::mem::take(&mut self.toks);
        tokens(self.text, c, &mut toks);
        let kind = self.move_tokens(line, c, op, &toks);
        self.toks = toks;
        kind
    }

    fn move_tokens(&mut self, line: &Line, c: Bytes, op: Op, toks: &[Tok]) -> StmtKind {
        let text = self.text;
        let stmt = self.job.stmts.len() as u32;
        let mut mv = Move {
            op,
            stmt,
            point: None,
            digits: Bytes::default(),
            target_end: c.e(),
            own: None,
            speed: None,
            pl: None,
            uf: None,
            run: None,
            via: None,
            ext_axes: false,
            ok: true,
        };
        let target = toks.get(1).filter(|t| t.value.is_none());
        let mut rest_from = 2;
        match target.map(|t| (t, slice(text, t.key))) {
            Some((t, word)) if point_ref(word, "C").is_some() => {
                let number = point_ref(word, "C").unwrap_or(0);
                mv.digits = Bytes::new(t.key.s() + 1, t.key.e());
                mv.target_end = t.key.e();
                match self.job.point_index(number) {
                    Some(pi) => {
                        mv.point = Some(pi);
                        if self.job.points.get(pi as usize).is_some_and(|p| p.kind == PKind::Bad) {
                            mv.ok = false;
                        }
                    }
                    None => {
                        self.err(
                            line,
                            t.key.s(),
                            format!("C{number:05} is not defined: expected a position line C{number:05}=... in //POS"),
                        );
                        mv.ok = false;
                    }
                }
            }
            Some((t, word))
                if word.starts_with('P') || word.starts_with("LP") || word.starts_with("BP") || word.starts_with("EX") =>
            {
                self.err(
                    line,
                    t.key.s(),
                    "position variables (P, LP, BP, EX) are not supported: expected a C point of the job's //POS",
                );
                mv.ok = false;
            }
            _ => {
                let at = toks.get(1).map_or(c.e(), |t| t.key.s());
                self.err(
                    line,
                    at,
                    format!("expected the target C point after {} (e.g. {} C00001 V=100.0)", op.word(), op.word()),
                );
                mv.ok = false;
                rest_from = 1;
            }
        }
        let want = if op == Op::J { SpeedKey::Vj } else { SpeedKey::V };
        for t in toks.iter().skip(rest_from) {
            let key = slice(text, t.key);
            match (key, t.value) {
                ("V" | "VJ", Some(val)) => {
                    let k = if key == "V" { SpeedKey::V } else { SpeedKey::Vj };
                    if k != want {
                        let msg = if op == Op::J {
                            "MOVJ takes VJ= (percent of the maximum joint speed), not V="
                        } else {
                            "expected V= (TCP speed): VJ= is the joint speed of MOVJ"
                        };
                        self.err(line, t.key.s(), msg);
                        mv.ok = false;
                        continue;
                    }
                    if mv.own.is_some() {
                        self.err(line, t.key.s(), format!("second {key}=: expected one speed per move"));
                        continue;
                    }
                    match parse_decimal(slice(text, val)).filter(|v| *v > 0.0) {
                        Some(v) if k == SpeedKey::V || v <= 100.0 => {
                            mv.own = Some(self.push_speed(k, val, v, line));
                        }
                        _ => {
                            let msg = if k == SpeedKey::V {
                                "expected a positive TCP speed after V= (a number)"
                            } else {
                                "expected a joint speed after VJ= (percent, more than 0 and at most 100)"
                            };
                            self.err(line, val.s(), msg);
                            mv.ok = false;
                        }
                    }
                }
                ("VR" | "VE", Some(_)) => {
                    self.err(
                        line,
                        t.key.s(),
                        format!("{key}= (orientation / external-axis speed) is not supported: expected V= (TCP speed)"),
                    );
                    mv.ok = false;
                }
                ("PL", Some(val)) => match parse_uint(slice(text, val)).filter(|&n| n <= 8) {
                    Some(n) => mv.pl = Some(n as u8),
                    None => self.err(line, val.s(), "expected the position level after PL= (0 to 8)"),
                },
                ("CR" | "ACC" | "DEC", Some(val)) => {
                    if parse_decimal(slice(text, val)).is_none() {
                        self.err(line, val.s(), format!("expected a number after {key}="));
                    }
                }
                ("NWAIT" | "FPT", None) => {}
                ("UNTIL", _) => break,
                _ if key.starts_with("UF#(") && key.ends_with(')') && t.value.is_none() => {
                    match key.get(4..key.len() - 1).and_then(parse_uint).filter(|&n| n <= 63) {
                        Some(n) => mv.uf = Some(n as u32),
                        None => self.err(line, t.key.s(), "expected UF#(n) with a user frame number 0 to 63"),
                    }
                }
                _ if (point_ref(key, "BC").is_some() || point_ref(key, "EC").is_some()) && t.value.is_none() => {
                    mv.ext_axes = true;
                    self.warn(line, t.key.s(), format!("base/station axis position {key} is ignored by the motion model"));
                }
                _ => {
                    let word = slice(text, Bytes::new(t.key.s(), t.end())).to_owned();
                    self.warn(line, t.key.s(), format!("option '{word}' is kept but not read"));
                }
            }
        }
        // speed in force
        match mv.own {
            Some(i) => {
                if want == SpeedKey::V {
                    self.modal_v = Some(i);
                } else {
                    self.modal_vj = Some(i);
                }
                mv.speed = Some(i);
            }
            None => {
                mv.speed = if want == SpeedKey::V { self.modal_v } else { self.modal_vj };
                if mv.speed.is_none() && mv.ok {
                    let msg = format!(
                        "expected {}=<speed>: the move has none and no earlier move or SPEED of this job sets one",
                        want.word()
                    );
                    self.err(line, mv.target_end, msg);
                    mv.ok = false;
                }
            }
        }
        // UF# against the point's frame
        if let (Some(uf), Some(p)) = (mv.uf, mv.point.and_then(|i| self.job.points.get(i as usize))) {
            let msg = match p.kind {
                PKind::User(n) if n != uf => {
                    Some(format!("UF#({uf}) on a move to a position in user frame {n}: the position's frame is used"))
                }
                PKind::Base => Some(format!("UF#({uf}) on a move to a BASE position: the position is read in the robot base")),
                _ => None,
            };
            if let Some(msg) = msg {
                self.warn(line, c.s(), msg);
            }
        }
        let mi = self.job.moves.len() as u32;
        if op == Op::C {
            self.run.push(mi);
        } else {
            self.close_run();
        }
        self.job.moves.push(mv);
        StmtKind::Move(mi)
    }

    fn call_stmt(&mut self, line: &Line, rest: Bytes) -> StmtKind {
        let (target, cond) = split_word(self.text, rest);
        let word = slice(self.text, target);
        let Some(name) = word.strip_prefix("JOB:").filter(|n| !n.is_empty()) else {
            self.err(line, rest.s(), "expected CALL JOB:<name> (calls through variables are not supported)");
            return StmtKind::Other;
        };
        if !slice(self.text, cond).is_empty() {
            self.flow(line, cond.s(), "conditional CALL (taken as always executed)");
        }
        self.job.calls.push(CallRef { name: name.to_owned(), target: None });
        StmtKind::Call((self.job.calls.len() - 1) as u32)
    }

    fn speed_stmt(&mut self, line: &Line, c: Bytes) -> StmtKind {
        let mut toks = std::mem::take(&mut self.toks);
        tokens(self.text, c, &mut toks);
        let (mut has_v, mut has_vj) = (false, false);
        for t in toks.iter().skip(1) {
            let key = slice(self.text, t.key);
            let Some(val) = t.value else {
                self.err(line, t.key.s(), "expected V=, VJ=, VR= or VE= after SPEED");
                continue;
            };
            let k = match key {
                "V" => SpeedKey::V,
                "VJ" => SpeedKey::Vj,
                "VR" | "VE" => {
                    self.warn(line, t.key.s(), format!("SPEED {key}= is not read (orientation / external-axis speed)"));
                    continue;
                }
                _ => {
                    self.err(line, t.key.s(), "expected V=, VJ=, VR= or VE= after SPEED");
                    continue;
                }
            };
            match parse_decimal(slice(self.text, val)).filter(|v| *v > 0.0 && (k == SpeedKey::V || *v <= 100.0)) {
                Some(v) => {
                    let i = self.push_speed(k, val, v, line);
                    if k == SpeedKey::V {
                        self.modal_v = Some(i);
                        has_v = true;
                    } else {
                        self.modal_vj = Some(i);
                        has_vj = true;
                    }
                }
                None => self.err(line, val.s(), format!("expected a positive speed after {key}=")),
            }
        }
        self.toks = toks;
        StmtKind::Speed { v: has_v, vj: has_vj }
    }

    fn finish(mut self) -> Option<Job> {
        let last = self.last_line;
        match self.sec {
            Sec::Start => {
                self.err(&last, last.start(), "expected /JOB: the file is empty");
                return None;
            }
            Sec::Done => {}
            Sec::Body => {
                self.close_run();
                self.err(&last, last.end(), "expected END: the job ends without END");
            }
            _ => {
                self.err(&last, last.end(), "expected //INST, NOP, the instructions and END: the job ends early");
            }
        }
        if self.job.name.is_empty() && matches!(self.sec, Sec::Head | Sec::Pos) {
            // (a job that reached //INST had this reported there)
            self.err(&last, last.start(), "expected //NAME <job name>");
        }
        if let Some(np) = &self.job.npos {
            let c = self.job.points.len() as u64;
            if np.counts[0] != c {
                let msg = format!("///NPOS says {} C positions, the job has {c}", np.counts[0]);
                let l = self.job.name_line;
                self.warn(&l, l.start(), msg);
            }
        }
        // Early RET (something after an unconditional RET).
        let mut seen_ret = false;
        for s in &self.job.stmts {
            if seen_ret && !matches!(s.kind, StmtKind::Other) {
                self.job.early_ret = true;
            }
            if matches!(s.kind, StmtKind::Ret { conditional: false }) {
                seen_ret = true;
            }
        }
        self.resolve_arcs();
        Some(self.job)
    }

    /// Vias of the MOVC runs (see the module doc).
    fn resolve_arcs(&mut self) {
        for r in 0..self.job.runs.len() {
            let run = self.job.runs.get(r).cloned().unwrap_or_default();
            let mut pts = Vec::with_capacity(run.len());
            let mut bad: Option<(u32, String)> = None;
            let mut frame = None;
            for &m in &run {
                let Some(mv) = self.job.moves.get(m as usize) else { continue };
                let Some(p) = mv.point.and_then(|i| self.job.points.get(i as usize)) else {
                    bad = bad.or(Some((m, String::new())));
                    continue;
                };
                match p.kind {
                    PKind::Pulse => {
                        bad = bad.or(Some((
                            m,
                            format!("MOVC with the PULSE position C{:05}: an arc needs Cartesian (RECTAN) positions", p.number),
                        )));
                    }
                    PKind::Bad => bad = bad.or(Some((m, String::new()))),
                    k => {
                        if frame.is_some_and(|f| f != k) {
                            bad = bad.or(Some((
                                m,
                                format!(
                                    "MOVC C{:05} is in another frame than the arc's first point: expected one frame per arc",
                                    p.number
                                ),
                            )));
                        }
                        frame = Some(k);
                    }
                }
                pts.push(pose_of(&p.v));
            }
            if let Some((m, msg)) = bad {
                if !msg.is_empty() {
                    self.err_at_move(m, msg);
                }
                for &m in &run {
                    if let Some(mv) = self.job.moves.get_mut(m as usize) {
                        mv.ok = false;
                    }
                }
                continue;
            }
            for j in 1..run.len() {
                let Some((circle, sweep)) = arc_segment(&pts, j) else {
                    let m = run.get(j).copied().unwrap_or(0);
                    self.err_at_move(
                        m,
                        "MOVC: the three points that define this arc are collinear (or coincide): expected three points on a circle",
                    );
                    if let Some(mv) = self.job.moves.get_mut(m as usize) {
                        mv.ok = false;
                    }
                    continue;
                };
                let (Some(a), Some(b)) = (pts.get(j - 1), pts.get(j)) else { continue };
                let via = arc_pose(&circle, sweep, a, b, 0.5);
                let conf = self.configuration_of_move(run.get(j).copied().unwrap_or(0));
                if let Some(mv) = run.get(j).and_then(|&m| self.job.moves.get_mut(m as usize)) {
                    mv.via = Some(Box::new(Target::Pose { pose: via, configuration: conf }));
                }
            }
        }
    }

    fn configuration_of_move(&self, m: u32) -> Option<ArmConfiguration> {
        let p = self.job.moves.get(m as usize)?.point.and_then(|i| self.job.points.get(i as usize))?;
        configuration(&self.job, p)
    }

    fn err_at_move(&mut self, m: u32, msg: impl Into<String>) {
        let Some(st) = self.job.moves.get(m as usize).and_then(|mv| self.job.stmts.get(mv.stmt as usize)) else { return };
        let (line, at) = (st.line, st.content.s());
        self.err(&line, at, msg);
    }
}

fn configuration(job: &Job, p: &Point) -> Option<ArmConfiguration> {
    let r = job.state_of(p).rconf?;
    let rc = job.rconfs.get(r as usize)?;
    Some(ArmConfiguration { raw: rc.raw.clone(), decoded: rc.decoded })
}

/// Pose of Cartesian values `x,y,z` [mm], `Rx,Ry,Rz` [deg]: `R = Rz * Ry * Rx` (module doc).
fn pose_of(v: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3),
        UnitQuaternion::from_euler_angles(v[3].to_radians(), v[4].to_radians(), v[5].to_radians()),
    )
}

/// Cartesian values of a pose (inverse of [`pose_of`]).
fn values_of(pose: &Isometry3<f64>) -> [f64; 6] {
    let (rx, ry, rz) = pose.rotation.euler_angles();
    let t = pose.translation.vector * 1e3;
    [t.x, t.y, t.z, rx.to_degrees(), ry.to_degrees(), rz.to_degrees()]
}

fn target_of(job: &Job, p: &Point, opts: &NcOptions) -> Option<Target> {
    match p.kind {
        PKind::Pulse => {
            let ppd = opts.inform_pulses_per_degree?;
            Some(Target::Joints(Joints::from_fn(|i, _| (p.v[i] / ppd[i]).to_radians())))
        }
        PKind::Base | PKind::User(_) => Some(Target::Pose { pose: pose_of(&p.v), configuration: configuration(job, p) }),
        PKind::Bad => None,
    }
}

fn tcp_si(v: f64, unit: InformSpeedUnit) -> f64 {
    match unit {
        InformSpeedUnit::MillimetresPerSecond => v * 1e-3,
        InformSpeedUnit::CentimetresPerMinute => v * 1e-2 / 60.0,
    }
}

fn tcp_in_unit(v: f64, unit: InformSpeedUnit) -> f64 {
    match unit {
        InformSpeedUnit::MillimetresPerSecond => v * 1e3,
        InformSpeedUnit::CentimetresPerMinute => v * 6000.0,
    }
}

fn unit_name(unit: InformSpeedUnit) -> &'static str {
    match unit {
        InformSpeedUnit::MillimetresPerSecond => "mm/s",
        InformSpeedUnit::CentimetresPerMinute => "cm/min",
    }
}

fn build_motion(job: &Job, fi: usize, mv: &Move, opts: &NcOptions) -> Option<Motion> {
    let p = job.points.get(mv.point? as usize)?;
    let target = target_of(job, p, opts)?;
    let speed = job.speed(mv.speed)?;
    let st = job.stmts.get(mv.stmt as usize)?;
    let interpolation = match mv.op {
        Op::J => Interpolation::Joint,
        Op::L => Interpolation::Linear,
        Op::S => Interpolation::Spline,
        Op::C => match (&mv.via, mv.run) {
            (Some(via), Some((_, pos))) if pos > 0 => Interpolation::Circular { via: via.clone() },
            _ => Interpolation::Linear,
        },
    };
    let feed = match speed.key {
        SpeedKey::V => Feed::Tcp(tcp_si(speed.v, opts.inform_speed_unit)),
        SpeedKey::Vj => Feed::JointFraction(speed.v / 100.0),
    };
    let state = job.state_of(p);
    let frame = match p.kind {
        PKind::User(n) => FrameId::Number(n),
        _ => FrameId::Base,
    };
    Some(Motion {
        interpolation,
        target,
        feed,
        frame,
        tool: state.tool.map(|(n, _)| FrameId::Number(n)),
        statement: SourceSpan { file: fi, start: st.content.s(), end: st.content.e(), line: st.line.no() },
        feed_span: Some(SourceSpan { file: fi, start: speed.value.s(), end: speed.value.e(), line: speed.line_no as usize }),
        target_span: Some(SourceSpan { file: fi, start: p.content.s(), end: p.content.e(), line: p.line_no }),
    })
}

// ---------------------------------------------------------------------------------------------
// Arc geometry
// ---------------------------------------------------------------------------------------------

/// A circle: centre, radius and unit normal (the sense of travel is right-handed about it).
#[derive(Debug, Clone, Copy)]
struct Circle {
    c: Vector3<f64>,
    r: f64,
    n: Unit<Vector3<f64>>,
}

/// Circle through `a`, `b`, `c` in this order; `None` when (nearly) collinear.
fn circle3(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Circle> {
    let (u, v) = (b - a, c - a);
    let w = u.cross(&v);
    let ww = w.norm_squared();
    let scale = u.norm_squared().max(v.norm_squared());
    if !ww.is_finite() || ww <= 1e-18 * scale * scale || scale < 1e-18 {
        return None;
    }
    let centre = a + (v.cross(&w) * u.norm_squared() + w.cross(&u) * v.norm_squared()) / (2.0 * ww);
    Some(Circle { c: centre, r: (a - centre).norm(), n: Unit::new_normalize(w) })
}

/// Angle from `from` to `to` about the circle's normal, in (0, 2 pi].
fn ccw_angle(circle: &Circle, from: &Vector3<f64>, to: &Vector3<f64>) -> f64 {
    let x = from - circle.c;
    let y = circle.n.cross(&x);
    let d = to - circle.c;
    let a = d.dot(&y).atan2(d.dot(&x)).rem_euclid(std::f64::consts::TAU);
    if a < 1e-12 { std::f64::consts::TAU } else { a }
}

/// The circle and sweep of the MOVC segment ending at run point `j` (j >= 1; module doc).
fn arc_segment(pts: &[Isometry3<f64>], j: usize) -> Option<(Circle, f64)> {
    let (i0, i1, i2) = if j + 1 < pts.len() { (j - 1, j, j + 1) } else { (j.checked_sub(2)?, j - 1, j) };
    let p = |i: usize| pts.get(i).map(|x| x.translation.vector);
    let circle = circle3(&p(i0)?, &p(i1)?, &p(i2)?)?;
    let sweep = ccw_angle(&circle, &p(j - 1)?, &p(j)?);
    Some((circle, sweep))
}

/// The pose at fraction `f` of the arc from `a` (sweep about the circle), orientation slerped.
fn arc_pose(circle: &Circle, sweep: f64, a: &Isometry3<f64>, b: &Isometry3<f64>, f: f64) -> Isometry3<f64> {
    let rot = Rotation3::from_axis_angle(&circle.n, sweep * f);
    let p = circle.c + rot * (a.translation.vector - circle.c);
    let q = a.rotation.try_slerp(&b.rotation, f, 1e-9).unwrap_or(b.rotation);
    Isometry3::from_parts(Translation3::from(p), q)
}

// ---------------------------------------------------------------------------------------------
// Program: jobs, calls, motions
// ---------------------------------------------------------------------------------------------

/// Everything the reader learns: jobs, the execution order of their moves and the motions.
#[derive(Debug)]
struct Model {
    jobs: Vec<Job>,
    /// `(job, move)` of each motion.
    order: Vec<(u32, u32)>,
    /// The motions (empty unless built).
    motions: Vec<Motion>,
    warnings: Vec<Diagnostic>,
}

impl Model {
    /// Motion `i` of the program.
    fn motion(&self, i: usize, opts: &NcOptions) -> Option<Motion> {
        let &(j, m) = self.order.get(i)?;
        let job = self.jobs.get(j as usize)?;
        build_motion(job, job.file, job.moves.get(m as usize)?, opts)
    }
}

fn check_options(opts: &NcOptions) -> Option<String> {
    if let Some(ppd) = opts.inform_pulses_per_degree {
        if ppd.iter().any(|p| !p.is_finite() || *p == 0.0) {
            return Some(format!(
                "invalid option inform_pulses_per_degree = {ppd:?}: expected six finite non-zero pulses per degree (negative = counted against the axis)"
            ));
        }
    }
    None
}

/// Read the jobs and inline the calls; the motions themselves are built when `build` is set
/// (the writer builds only the few it needs, see [`Model::motion`]).
fn analyse(files: &[SourceFile], opts: &NcOptions, build: bool) -> Result<Model, Diagnostics> {
    let mut sink = Sink { first_file: files.first().map(|f| f.name.clone()).unwrap_or_default(), ..Sink::default() };
    if let Some(msg) = check_options(opts) {
        sink.general(msg);
        return Err(sink.into_errors());
    }
    if files.is_empty() {
        sink.general("no source file: expected the main job (and the jobs it calls)".into());
        return Err(sink.into_errors());
    }
    let mut jobs: Vec<Job> = Vec::with_capacity(files.len());
    let mut job_of_file = vec![None; files.len()];
    for (fi, f) in files.iter().enumerate() {
        if sink.full() {
            break;
        }
        if let Some(job) = parse_job(fi, f, opts, &mut sink) {
            job_of_file[fi] = Some(jobs.len());
            jobs.push(job);
        }
    }
    // Job names and calls.
    let mut names: HashMap<String, usize> = HashMap::new();
    for (ji, job) in jobs.iter().enumerate() {
        if job.name.is_empty() {
            continue;
        }
        if let Some(&other) = names.get(&job.name) {
            let other_file = jobs.get(other).and_then(|j| files.get(j.file)).map_or("", |f| f.name.as_str());
            if let Some(f) = files.get(job.file) {
                let l = job.name_line;
                sink.push(
                    Severity::Error,
                    f,
                    &l,
                    l.start(),
                    format!("job {} is also defined in {other_file}: expected one file per job", job.name),
                );
            }
        } else {
            names.insert(job.name.clone(), ji);
        }
    }
    for job in jobs.iter_mut() {
        let Some(f) = files.get(job.file) else { continue };
        for st in job.stmts.iter() {
            if let StmtKind::Call(c) = st.kind {
                let Some(CallRef { name, target }) = job.calls.get_mut(c as usize) else { continue };
                match names.get(name.as_str()) {
                    Some(&t) => *target = Some(t as u32),
                    None => sink.push(
                        Severity::Error,
                        f,
                        &st.line,
                        st.content.s(),
                        format!(
                            "CALL JOB:{name}: job {name} is not among the given files: expected a source file with //NAME {name}"
                        ),
                    ),
                }
            }
        }
    }
    let Some(main) = job_of_file.first().copied().flatten() else {
        return Err(sink.into_errors());
    };
    if sink.has_errors() {
        return Err(sink.into_errors());
    }
    // Inline the calls.
    let mut ex = Exec {
        jobs: &jobs,
        files,
        sink: &mut sink,
        order: Vec::new(),
        uses: vec![0; jobs.len()],
        calls: 0,
        reported: HashSet::new(),
    };
    let mut stack = Vec::new();
    ex.run(main, &mut stack);
    let Exec { order, uses, .. } = ex;
    for (ji, job) in jobs.iter().enumerate() {
        if uses.get(ji) == Some(&0) {
            if let Some(f) = files.get(job.file) {
                let l = job.name_line;
                sink.push(
                    Severity::Warning,
                    f,
                    &l,
                    l.start(),
                    format!("job {} is never called from the main job: its motions are not read", job.name),
                );
            }
        }
    }
    if sink.has_errors() {
        return Err(sink.into_errors());
    }
    let mut model = Model { jobs, order, motions: Vec::new(), warnings: Vec::new() };
    if build {
        let mut motions = Vec::with_capacity(model.order.len());
        for i in 0..model.order.len() {
            match model.motion(i, opts) {
                Some(m) => motions.push(m),
                None => {
                    sink.general(format!("internal error: motion {i} could not be built"));
                    return Err(sink.into_errors());
                }
            }
        }
        model.motions = motions;
    }
    model.warnings = sink.into_warnings();
    Ok(model)
}

struct Exec<'a> {
    jobs: &'a [Job],
    files: &'a [SourceFile],
    sink: &'a mut Sink,
    order: Vec<(u32, u32)>,
    uses: Vec<usize>,
    calls: usize,
    reported: HashSet<(usize, usize)>,
}

impl Exec<'_> {
    /// Execute job `j`; false = stop everything (a cap was hit).
    fn run(&mut self, j: usize, stack: &mut Vec<usize>) -> bool {
        let jobs = self.jobs;
        let Some(job) = jobs.get(j) else { return true };
        if let Some(u) = self.uses.get_mut(j) {
            *u += 1;
        }
        stack.push(j);
        for (si, st) in job.stmts.iter().enumerate() {
            match &st.kind {
                StmtKind::Move(m) if job.moves.get(*m as usize).is_some_and(|mv| mv.ok) => {
                    if self.order.len() >= MAX_MOTIONS {
                        self.error(job, st, format!("more than {MAX_MOTIONS} motions after inlining the called jobs"));
                        return false;
                    }
                    self.order.push((j as u32, *m));
                }
                StmtKind::Call(c) if job.calls.get(*c as usize).is_some_and(|c| c.target.is_some()) => {
                    let Some(CallRef { target: Some(t), name }) = job.calls.get(*c as usize) else { continue };
                    let t = *t as usize;
                    self.calls += 1;
                    if self.calls > MAX_CALLS {
                        self.error(job, st, format!("more than {MAX_CALLS} CALLs executed while inlining the called jobs"));
                        return false;
                    }
                    if stack.contains(&t) {
                        if self.reported.insert((j, si)) {
                            let mut chain: Vec<&str> =
                                stack.iter().filter_map(|&k| self.jobs.get(k)).map(|k| k.name.as_str()).collect();
                            chain.push(name.as_str());
                            let msg =
                                format!("recursive CALL ({}): expected jobs that do not call themselves", chain.join(" -> "));
                            self.error(job, st, msg);
                        }
                        continue;
                    }
                    if stack.len() >= MAX_CALL_DEPTH {
                        if self.reported.insert((j, si)) {
                            self.error(job, st, format!("CALLs nested deeper than {MAX_CALL_DEPTH} jobs"));
                        }
                        continue;
                    }
                    if !self.run(t, stack) {
                        return false;
                    }
                }
                StmtKind::Ret { conditional: false } => break,
                _ => {}
            }
        }
        stack.pop();
        true
    }

    fn error(&mut self, job: &Job, st: &Stmt, msg: String) {
        if let Some(f) = self.files.get(job.file) {
            self.sink.push(Severity::Error, f, &st.line, st.content.s(), msg);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Writer
// ---------------------------------------------------------------------------------------------

fn rewrite_program(program: &NcProgram, edits: &ProgramEdits, opts: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    if edits.feeds.is_empty() && edits.placement.is_none() && edits.max_lines_per_file.is_none() {
        return Ok(program.files.clone());
    }
    let mut files = program.files.clone();
    let mut extra = Vec::new();
    if !edits.feeds.is_empty() || edits.placement.is_some() {
        let model = analyse(&program.files, opts, false)?;
        if model.order.len() != program.motions.len() {
            let name = program.files.first().map_or("", |f| f.name.as_str());
            let msg = format!(
                "the program's files give {} motions but the program has {}: expected the NcProgram returned by parse",
                model.order.len(),
                program.motions.len()
            );
            return Err(Diagnostics(vec![Diagnostic::error(name, 0, 0, "", msg)]));
        }
        let mut w = Writer::new(&program.files, &model, opts);
        w.feed_edits(&edits.feeds);
        if let Some(p) = &edits.placement {
            w.placement(p);
        }
        let (text_edits, more) = w.finish()?;
        files = apply_edits(&program.files, &text_edits).map_err(|e| {
            let name = program.files.first().map_or("", |f| f.name.as_str());
            Diagnostics(vec![Diagnostic::error(name, 0, 0, "", format!("internal error applying the edits: {e}"))])
        })?;
        extra = more;
    }
    if let Some(n) = edits.max_lines_per_file {
        files = page_files(files, n, opts)?;
    }
    files.extend(extra);
    Ok(files)
}

#[derive(Debug, Clone)]
struct NewPoint {
    id: usize,
    pose: Isometry3<f64>,
}

#[derive(Debug, Clone)]
struct NewStmt {
    op: Op,
    id: usize,
    speed: f64,
    like_move: u32,
}

#[derive(Debug, Default)]
struct JobPlan {
    new_points: BTreeMap<u32, Vec<NewPoint>>,
    new_stmts: BTreeMap<u32, Vec<NewStmt>>,
    speed: BTreeMap<u32, f64>,
    transform: Option<Isometry3<f64>>,
    /// Corrected moves: the new point (id) each one goes to instead of its own.
    retarget: BTreeMap<u32, usize>,
    /// Corrected MOVC moves, written as MOVL.
    as_linear: BTreeSet<u32>,
}

struct Writer<'a> {
    files: &'a [SourceFile],
    model: &'a Model,
    opts: &'a NcOptions,
    errors: Vec<Diagnostic>,
    plans: Vec<JobPlan>,
    next_id: usize,
    extra: Vec<SourceFile>,
    /// Moves (job, move) with a [`FeedEdit::Corrected`] edit.
    corrected: HashSet<(u32, u32)>,
}

impl<'a> Writer<'a> {
    fn new(files: &'a [SourceFile], model: &'a Model, opts: &'a NcOptions) -> Self {
        let plans = model.jobs.iter().map(|_| JobPlan::default()).collect();
        Writer { files, model, opts, errors: Vec::new(), plans, next_id: 0, extra: Vec::new(), corrected: HashSet::new() }
    }

    fn error_general(&mut self, msg: String) {
        let name = self.files.first().map_or("", |f| f.name.as_str());
        self.errors.push(Diagnostic::error(name, 0, 0, "", msg));
    }

    fn error_at(&mut self, file: usize, offset: usize, msg: String) {
        if self.errors.len() >= MAX_ERRORS {
            return;
        }
        if let Some(f) = self.files.get(file) {
            self.errors.push(Diagnostic::at_offset(Severity::Error, &f.name, &f.text, offset, msg));
        }
    }

    fn error_at_move(&mut self, j: u32, m: u32, msg: String) {
        let Some(job) = self.model.jobs.get(j as usize) else { return };
        let at = job.moves.get(m as usize).and_then(|mv| job.stmts.get(mv.stmt as usize)).map_or(0, |s| s.content.s());
        self.error_at(job.file, at, msg);
    }

    fn unit_value(&self, v: f64) -> f64 {
        tcp_in_unit(v, self.opts.inform_speed_unit)
    }

    fn feed_edits(&mut self, feeds: &BTreeMap<usize, FeedEdit>) {
        let mut seen: HashMap<(u32, u32), usize> = HashMap::new();
        self.corrected = feeds
            .iter()
            .filter(|(_, e)| matches!(e, FeedEdit::Corrected(_)))
            .filter_map(|(mi, _)| self.model.order.get(*mi).copied())
            .collect();
        for (&mi, edit) in feeds {
            let Some(&(j, m)) = self.model.order.get(mi) else {
                self.error_general(format!("feed edit for motion {mi}: the program has {} motions", self.model.order.len()));
                continue;
            };
            if let Some(&first) = seen.get(&(j, m)) {
                let same_edit = feeds.get(&first) == Some(edit);
                let start = |i: usize| i.checked_sub(1).and_then(|k| self.model.motion(k, self.opts)).map(|x| x.target);
                let same_start = !matches!(edit, FeedEdit::Split(_) | FeedEdit::Corrected(_)) || start(first) == start(mi);
                if !same_edit || !same_start {
                    self.error_at_move(
                        j,
                        m,
                        format!(
                            "motions {first} and {mi} are the same statement (its job is called more than once): expected the same feed edit for both (and, for a split, the same start point)"
                        ),
                    );
                }
                continue;
            }
            seen.insert((j, m), mi);
            self.feed_edit(mi, j, m, edit);
        }
    }

    fn feed_edit(&mut self, mi: usize, j: u32, m: u32, edit: &FeedEdit) {
        let Some(mv) = self.model.jobs.get(j as usize).and_then(|job| job.moves.get(m as usize)) else { return };
        if mv.op == Op::J {
            self.error_at_move(
                j,
                m,
                format!("feed edit for motion {mi}: MOVJ moves at a joint speed (VJ=), a TCP feed cannot be set: expected MOVL, MOVC or MOVS"),
            );
            return;
        }
        match edit {
            FeedEdit::Set(v) => {
                if !(v.is_finite() && *v > 0.0) {
                    self.error_at_move(
                        j,
                        m,
                        format!("feed edit for motion {mi}: expected a positive finite feed in m/s, got {v}"),
                    );
                    return;
                }
                let value = self.unit_value(*v);
                if let Some(plan) = self.plans.get_mut(j as usize) {
                    plan.speed.insert(m, value);
                }
            }
            FeedEdit::Split(segs) => self.split(mi, j, m, segs),
            FeedEdit::Corrected(segs) => self.corrected(mi, j, m, segs),
        }
    }

    fn split(&mut self, mi: usize, j: u32, m: u32, segs: &[FeedSegment]) {
        let fail = |w: &mut Self, msg: String| w.error_at_move(j, m, format!("split of motion {mi}: {msg}"));
        let mut last = 0.0;
        for s in segs {
            if !(s.end_fraction.is_finite() && s.end_fraction > last && s.end_fraction <= 1.0 + 1e-9) {
                return fail(self, "expected segment end fractions increasing in (0, 1]".into());
            }
            if !(s.feed.is_finite() && s.feed > 0.0) {
                return fail(self, format!("expected positive finite segment feeds in m/s, got {}", s.feed));
            }
            last = s.end_fraction;
        }
        let Some(final_seg) = segs.last() else { return fail(self, "expected at least one segment".into()) };
        if (final_seg.end_fraction - 1.0).abs() > 1e-9 {
            return fail(self, "expected the last segment to end at fraction 1".into());
        }
        let model = self.model;
        let Some(job) = model.jobs.get(j as usize) else { return };
        let Some(mv) = job.moves.get(m as usize) else { return };
        let final_value = self.unit_value(final_seg.feed);
        if segs.len() == 1 {
            if let Some(plan) = self.plans.get_mut(j as usize) {
                plan.speed.insert(m, final_value);
            }
            return;
        }
        if mv.op == Op::S {
            return fail(self, "MOVS (spline) cannot be split exactly: new points would change the spline".into());
        }
        if mv.ext_axes {
            return fail(self, "moves with base/station axis positions cannot be split".into());
        }
        let (Some(prev), Some(cur)) = (mi.checked_sub(1).and_then(|k| model.motion(k, self.opts)), model.motion(mi, self.opts))
        else {
            return fail(self, "the first motion has no start point to split from".into());
        };
        let (Target::Pose { pose: a, .. }, Target::Pose { pose: b, .. }) = (&prev.target, &cur.target) else {
            return fail(self, "expected Cartesian (RECTAN) start and end positions: a PULSE position has no straight path without the robot model".into());
        };
        if prev.frame != cur.frame {
            return fail(self, "the motion starts in another frame than it ends: expected both ends in one frame".into());
        }
        let arc = match mv.run {
            Some((r, pos)) if pos > 0 => {
                let run = job.runs.get(r as usize).map_or(&[][..], |v| v.as_slice());
                let pts: Vec<Isometry3<f64>> = run
                    .iter()
                    .filter_map(|&k| job.moves.get(k as usize)?.point)
                    .filter_map(|pi| job.points.get(pi as usize))
                    .map(|p| pose_of(&p.v))
                    .collect();
                let Some((circle, sweep)) = arc_segment(&pts, pos as usize) else {
                    return fail(self, "the arc's points are collinear".into());
                };
                let off = pts.iter().any(|p| {
                    let d = p.translation.vector - circle.c;
                    (d.norm() - circle.r).abs() > CIRCLE_TOL || d.dot(&circle.n).abs() > CIRCLE_TOL
                });
                if off {
                    return fail(
                        self,
                        "the MOVC run's points are not on one circle: a new point would change the neighbouring arcs".into(),
                    );
                }
                Some((circle, sweep))
            }
            _ => None,
        };
        let mut poses = Vec::with_capacity(segs.len());
        for s in segs.iter().take(segs.len() - 1) {
            let f = s.end_fraction;
            let pose = match &arc {
                Some((circle, sweep)) => arc_pose(circle, *sweep, a, b, f),
                None => {
                    let Some(q) = a.rotation.try_slerp(&b.rotation, f, 1e-9) else {
                        return fail(
                            self,
                            "the orientations at start and end are 180 degrees apart: the interpolation is not unique".into(),
                        );
                    };
                    Isometry3::from_parts(Translation3::from(a.translation.vector.lerp(&b.translation.vector, f)), q)
                }
            };
            poses.push((pose, self.unit_value(s.feed)));
        }
        let Some(pi) = mv.point else { return };
        let op = if arc.is_some() { Op::C } else { Op::L };
        for (pose, speed) in poses {
            let id = self.next_id;
            self.next_id += 1;
            let Some(plan) = self.plans.get_mut(j as usize) else { return };
            plan.new_points.entry(pi).or_default().push(NewPoint { id, pose });
            plan.new_stmts.entry(mv.stmt).or_default().push(NewStmt { op, id, speed, like_move: m });
        }
        if let Some(plan) = self.plans.get_mut(j as usize) {
            plan.speed.insert(m, final_value);
        }
    }

    /// [`FeedEdit::Corrected`]: new C points at the corrected segment ends (module doc).
    fn corrected(&mut self, mi: usize, j: u32, m: u32, segs: &[CorrectedSegment]) {
        let fail = |w: &mut Self, msg: String| w.error_at_move(j, m, format!("corrected motion {mi}: {msg}"));
        if let Err(e) = super::check_corrected_segments(segs) {
            return fail(self, e);
        }
        let model = self.model;
        let Some(job) = model.jobs.get(j as usize) else { return };
        let Some(mv) = job.moves.get(m as usize) else { return };
        if mv.op == Op::S {
            return fail(self, "MOVS (spline) cannot be corrected: new points would change the spline".into());
        }
        if mv.ext_axes {
            return fail(self, "moves with base/station axis positions cannot be corrected".into());
        }
        let (Some(prev), Some(cur)) = (mi.checked_sub(1).and_then(|k| model.motion(k, self.opts)), model.motion(mi, self.opts))
        else {
            return fail(self, "the first motion has no start point".into());
        };
        let (Target::Pose { pose: a, .. }, Target::Pose { pose: b, .. }) = (&prev.target, &cur.target) else {
            return fail(self, "expected Cartesian (RECTAN) start and end positions: PULSE positions are not corrected (that needs inverse kinematics)".into());
        };
        if prev.frame != cur.frame {
            return fail(self, "the motion starts in another frame than it ends: expected both ends in one frame".into());
        }
        let arc = match mv.run {
            Some((r, pos)) => {
                let run = job.runs.get(r as usize).map_or(&[][..], |v| v.as_slice());
                if run.iter().any(|&k| !self.corrected.contains(&(j, k))) {
                    return fail(
                        self,
                        "a MOVC run is corrected as straight moves: expected every move of the run corrected".into(),
                    );
                }
                if pos == 0 {
                    None
                } else {
                    let pts: Vec<Isometry3<f64>> = run
                        .iter()
                        .filter_map(|&k| job.moves.get(k as usize)?.point)
                        .filter_map(|pi| job.points.get(pi as usize))
                        .map(|p| pose_of(&p.v))
                        .collect();
                    let Some((circle, sweep)) = arc_segment(&pts, pos as usize) else {
                        return fail(self, "the arc's points are collinear".into());
                    };
                    Some((circle, sweep))
                }
            }
            None => None,
        };
        let mut poses = Vec::with_capacity(segs.len());
        for s in segs {
            let f = s.end_fraction.min(1.0);
            let pose = match &arc {
                Some((circle, sweep)) => arc_pose(circle, *sweep, a, b, f),
                None => {
                    let Some(q) = a.rotation.try_slerp(&b.rotation, f, 1e-9) else {
                        return fail(
                            self,
                            "the orientations at start and end are 180 degrees apart: the interpolation is not unique".into(),
                        );
                    };
                    Isometry3::from_parts(Translation3::from(a.translation.vector.lerp(&b.translation.vector, f)), q)
                }
            };
            poses.push((s.correction.apply(&pose), self.unit_value(s.feed)));
        }
        let Some(pi) = mv.point else { return };
        let n = poses.len();
        for (k, (pose, speed)) in poses.into_iter().enumerate() {
            let id = self.next_id;
            self.next_id += 1;
            let Some(plan) = self.plans.get_mut(j as usize) else { return };
            plan.new_points.entry(pi).or_default().push(NewPoint { id, pose });
            if k + 1 < n {
                plan.new_stmts.entry(mv.stmt).or_default().push(NewStmt { op: Op::L, id, speed, like_move: m });
            } else {
                plan.retarget.insert(m, id);
                if mv.op == Op::C {
                    plan.as_linear.insert(m);
                }
                plan.speed.insert(m, speed);
            }
        }
    }

    fn placement(&mut self, p: &PlacementEdit) {
        let t = p.new_frame * p.old_frame.inverse();
        let model = self.model;
        let mut frames: BTreeMap<u32, Vec<String>> = BTreeMap::new();
        for (ji, job) in model.jobs.iter().enumerate() {
            let mut users: Vec<u32> =
                job.points.iter().filter_map(|p| if let PKind::User(n) = p.kind { Some(n) } else { None }).collect();
            users.extend(job.moves.iter().filter_map(|m| m.uf));
            users.sort_unstable();
            users.dedup();
            if users.is_empty() {
                if let Some(p) = job.points.iter().find(|p| p.kind == PKind::Pulse) {
                    let count = job.points.iter().filter(|p| p.kind == PKind::Pulse).count();
                    self.error_at(
                        job.file,
                        p.content.s(),
                        format!(
                            "placement: job {} has {count} PULSE position(s) (joint values) and no user frame: they cannot follow the re-placement without inverse kinematics; expected Cartesian (RECTAN) positions",
                            job.name
                        ),
                    );
                }
                if let Some(plan) = self.plans.get_mut(ji) {
                    plan.transform = Some(t);
                }
            } else {
                for n in users {
                    frames.entry(n).or_default().push(job.name.clone());
                }
            }
        }
        if frames.len() > 1 {
            let list: Vec<String> = frames.keys().map(u32::to_string).collect();
            self.error_general(format!(
                "placement: the program uses the user frames {}: one placement edit moves one workpiece frame; expected one user frame",
                list.join(", ")
            ));
            return;
        }
        if let Some((n, jobs)) = frames.into_iter().next() {
            self.extra.push(self.uframe_file(n, &jobs, p));
        }
    }

    fn uframe_file(&self, n: u32, jobs: &[String], p: &PlacementEdit) -> SourceFile {
        let main = self.files.first();
        let eol = main.map_or("\r\n", |f| line_end_of(&f.text));
        let v = values_of(&p.new_frame);
        let old = values_of(&p.old_frame);
        let point = |x: f64, y: f64| {
            let q = p.new_frame * nalgebra::Point3::new(x, y, 0.0);
            format!("{},{},{}", fixed(q.x * 1e3, 3), fixed(q.y * 1e3, 3), fixed(q.z * 1e3, 3))
        };
        let mut s = String::new();
        let lines = [
            format!("; robomach placement: user frame {n} (UF#({n})) of job(s) {}", jobs.join(", ")),
            "; Enter these values as user frame data on the controller: origin X, Y, Z [mm] and".to_owned(),
            "; Rx, Ry, Rz [deg] of the user frame in the robot base (fixed-axis rotations about X, then".to_owned(),
            "; Y, then Z), or teach the frame with the three points ORG, XX (on +X) and XY (in the".to_owned(),
            "; XY plane, on +Y), 100 mm from ORG, in robot base coordinates [mm].".to_owned(),
            "; The job positions are unchanged: they are expressed in this user frame.".to_owned(),
            format!(
                "; previous: X={} Y={} Z={} Rx={} Ry={} Rz={}",
                fixed(old[0], 3),
                fixed(old[1], 3),
                fixed(old[2], 3),
                fixed(old[3], 4),
                fixed(old[4], 4),
                fixed(old[5], 4)
            ),
            format!("UFRAME {n}"),
            format!("X={} Y={} Z={}", fixed(v[0], 3), fixed(v[1], 3), fixed(v[2], 3)),
            format!("Rx={} Ry={} Rz={}", fixed(v[3], 4), fixed(v[4], 4), fixed(v[5], 4)),
            format!("ORG={}", point(0.0, 0.0)),
            format!("XX={}", point(0.1, 0.0)),
            format!("XY={}", point(0.0, 0.1)),
        ];
        for l in lines {
            s.push_str(&l);
            s.push_str(eol);
        }
        let name = format!("UFRAME{n}.txt");
        let path = main.and_then(|f| f.path.as_ref()).map(|p| p.with_file_name(&name));
        SourceFile { name, path, text: s }
    }

    fn finish(mut self) -> Result<(Vec<TextEdit>, Vec<SourceFile>), Diagnostics> {
        let mut edits = Vec::new();
        let plans = std::mem::take(&mut self.plans);
        for (ji, plan) in plans.iter().enumerate() {
            self.emit_job(ji, plan, &mut edits);
        }
        if self.errors.is_empty() { Ok((edits, self.extra)) } else { Err(Diagnostics(self.errors)) }
    }

    fn emit_job(&mut self, ji: usize, plan: &JobPlan, edits: &mut Vec<TextEdit>) {
        let (model, files) = (self.model, self.files);
        let Some(job) = model.jobs.get(ji) else { return };
        let Some(file) = files.get(job.file) else { return };
        let fi = job.file;
        let text = file.text.as_str();
        let eol = line_end_of(text);
        let span = |b: Bytes| SourceSpan { file: fi, start: b.s(), end: b.e(), line: 0 };
        let insert = |at: usize| SourceSpan { file: fi, start: at, end: at, line: 0 };
        let point_numbers = |p: &Point| p.number;
        // 1. Numbering.
        let mut new_num: Vec<u32> = job.points.iter().map(point_numbers).collect();
        let mut id_num: HashMap<usize, u32> = HashMap::new();
        if !plan.new_points.is_empty() {
            let mut next = 0u32;
            for (pi, num) in new_num.iter_mut().enumerate() {
                if let Some(list) = plan.new_points.get(&(pi as u32)) {
                    for np in list {
                        id_num.insert(np.id, next);
                        next += 1;
                    }
                }
                *num = next;
                next += 1;
            }
            if next > MAX_C_NUMBER + 1 {
                self.error_at(
                    fi,
                    0,
                    format!("job {}: {next} C positions after the split: expected at most {}", job.name, MAX_C_NUMBER + 1),
                );
                return;
            }
            for (p, &n) in job.points.iter().zip(&new_num) {
                if n != p.number {
                    let w = (p.label.e() - p.label.s()).max(5);
                    edits.push(TextEdit { span: span(p.label), text: format!("{n:0w$}") });
                }
            }
            for (mi, mv) in job.moves.iter().enumerate() {
                let Some(pi) = mv.point else { continue };
                let (Some(&n), Some(p)) = (new_num.get(pi as usize), job.points.get(pi as usize)) else { continue };
                let n = plan.retarget.get(&(mi as u32)).and_then(|id| id_num.get(id)).copied().unwrap_or(n);
                if plan.as_linear.contains(&(mi as u32))
                    && let Some(st) = job.stmts.get(mv.stmt as usize)
                {
                    let op = Bytes::new(st.content.s(), st.content.s() + 4);
                    edits.push(TextEdit { span: span(op), text: Op::L.word().to_owned() });
                }
                if n != p.number || plan.retarget.contains_key(&(mi as u32)) {
                    let w = (mv.digits.e() - mv.digits.s()).max(5);
                    edits.push(TextEdit { span: span(mv.digits), text: format!("{n:0w$}") });
                }
            }
            match &job.npos {
                Some(np) if np.counts[0] != u64::from(next) => {
                    edits.push(TextEdit { span: span(np.first), text: next.to_string() })
                }
                Some(_) => {}
                None => {
                    self.error_at(
                        fi,
                        0,
                        format!("job {} has no ///NPOS line: expected one so that the C count can be kept", job.name),
                    );
                    return;
                }
            }
            for (&pi, list) in &plan.new_points {
                let Some(p) = job.points.get(pi as usize) else { continue };
                let dec = field_decimals(slice(text, p.values));
                let mut s = String::new();
                for np in list {
                    let pose = plan.transform.map_or(np.pose, |t| t * np.pose);
                    let n = id_num.get(&np.id).copied().unwrap_or(0);
                    let _ = write!(s, "C{n:05}={}{eol}", format_values(&values_of(&pose), &dec));
                }
                edits.push(TextEdit { span: insert(p.line_start), text: s });
            }
        }
        // 2. Placement of BASE targets.
        if let Some(t) = plan.transform {
            for p in &job.points {
                if p.kind == PKind::Base {
                    let dec = field_decimals(slice(text, p.values));
                    let v = values_of(&(t * pose_of(&p.v)));
                    edits.push(TextEdit { span: span(p.values), text: format_values(&v, &dec) });
                }
            }
        }
        // 3. New moves.
        for (&si, list) in &plan.new_stmts {
            let Some(st) = job.stmts.get(si as usize) else { continue };
            let indent = text.get(st.line.start()..st.content.s()).unwrap_or("");
            let mut s = String::new();
            for ns in list {
                let Some(mv) = job.moves.get(ns.like_move as usize) else { continue };
                let Some(src) = job.speed(mv.speed) else { continue };
                let Some(value) = self.format_speed(job, mv, ns.speed, decimals(slice(text, src.value))) else { continue };
                let n = id_num.get(&ns.id).copied().unwrap_or(0);
                let tail = tail_options(text, st, mv);
                let _ = write!(s, "{indent}{} C{n:05} V={value}{tail}{eol}", ns.op.word());
            }
            edits.push(TextEdit { span: insert(st.line.start()), text: s });
        }
        // 4. Speeds.
        for (&m, &val) in &plan.speed {
            let Some(mv) = job.moves.get(m as usize) else { continue };
            let Some(src) = job.speed(mv.speed) else { continue };
            let Some(value) = self.format_speed(job, mv, val, decimals(slice(text, src.value))) else { continue };
            match job.speed(mv.own) {
                Some(own) => edits.push(TextEdit { span: span(own.value), text: value }),
                None => edits.push(TextEdit { span: insert(mv.target_end), text: format!(" V={value}") }),
            }
            // The next TCP move that inherited the value in force before this one gets it written out.
            let Some(st) = job.stmts.get(mv.stmt as usize) else { continue };
            let next = job.moves.iter().enumerate().skip(m as usize + 1).find(|(_, x)| x.op != Op::J);
            if let Some((n, nm)) = next {
                let inherited = nm.own.is_none() && job.speed(nm.speed).is_some_and(|s| s.value.s() <= st.content.e());
                if inherited && !plan.speed.contains_key(&(n as u32)) {
                    if let Some(old) = job.speed(nm.speed) {
                        edits.push(TextEdit { span: insert(nm.target_end), text: format!(" V={}", slice(text, old.value)) });
                    }
                }
            }
        }
    }

    fn format_speed(&mut self, job: &Job, mv: &Move, value: f64, dec: usize) -> Option<String> {
        let s = fixed(value, dec);
        if parse_decimal(&s).is_some_and(|v| v > 0.0) {
            return Some(s);
        }
        let unit = unit_name(self.opts.inform_speed_unit);
        let at = job.stmts.get(mv.stmt as usize).map_or(0, |s| s.content.s());
        self.error_at(
            job.file,
            at,
            format!("feed {value} {unit} is {s} at the file's resolution ({dec} decimals): expected a speed above 0"),
        );
        None
    }
}

/// Decimals of each of the six comma-separated fields (defaults 3 for mm, 4 for degrees).
fn field_decimals(values: &str) -> [usize; 6] {
    let mut d = [3, 3, 3, 4, 4, 4];
    for (slot, part) in d.iter_mut().zip(values.split(',')) {
        *slot = decimals(part.trim());
    }
    d
}

fn fixed(v: f64, dec: usize) -> String {
    let s = format!("{v:.dec$}");
    if s.starts_with('-') && s.bytes().all(|c| matches!(c, b'-' | b'0' | b'.')) { s[1..].to_owned() } else { s }
}

fn format_values(v: &[f64; 6], dec: &[usize; 6]) -> String {
    let mut s = String::with_capacity(64);
    for (i, (x, d)) in v.iter().zip(dec).enumerate() {
        if i > 0 {
            s.push(',');
        }
        s.push_str(&fixed(*x, *d));
    }
    s
}

/// Options of a move for the new moves of its split (module doc).
fn tail_options(text: &str, st: &Stmt, mv: &Move) -> String {
    let mut toks = Vec::new();
    tokens(text, st.content, &mut toks);
    let mut s = format!(" PL={}", mv.pl.filter(|&l| l >= 1).unwrap_or(1));
    let mut rest = false;
    for t in toks.iter().skip(2) {
        let key = slice(text, t.key);
        if key == "UNTIL" {
            rest = true;
        }
        if !rest && matches!(key, "V" | "VJ" | "PL" | "CR" | "FPT") {
            continue;
        }
        s.push(' ');
        s.push_str(slice(text, Bytes::new(t.key.s(), t.end())));
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Paging
// ---------------------------------------------------------------------------------------------

fn page_files(files: Vec<SourceFile>, n: usize, opts: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    if files.iter().all(|f| count_lines(&f.text) <= n) {
        return Ok(files);
    }
    let model = analyse(&files, opts, false)?;
    let mut names: HashSet<String> = model.jobs.iter().map(|j| j.name.clone()).collect();
    let mut out = Vec::with_capacity(files.len() + 4);
    let mut errors = Vec::new();
    for (fi, f) in files.iter().enumerate() {
        match model.jobs.iter().find(|j| j.file == fi) {
            Some(job) if job.line_count > n => match page_job(f, job, n, &mut names) {
                Ok(pages) => out.extend(pages),
                Err(d) => errors.push(d),
            },
            _ => out.push(f.clone()),
        }
    }
    if errors.is_empty() { Ok(out) } else { Err(Diagnostics(errors)) }
}

/// One page being built.
#[derive(Default)]
struct Page {
    pos: String,
    body: String,
    lines: usize,
    points: usize,
    num: HashMap<u32, u32>,
    sig: [Option<Bytes>; 5],
    has_v: bool,
    has_vj: bool,
}

fn sig_of(job: &Job, p: &Point) -> [Option<Bytes>; 5] {
    let s = job.state_of(p);
    [
        s.user.map(|x| x.1),
        s.tool.map(|x| x.1),
        s.postype.map(|x| x.1),
        s.kind.map(|x| x.1),
        s.rconf.and_then(|r| job.rconfs.get(r as usize)).map(|r| r.line),
    ]
}

fn page_job(file: &SourceFile, job: &Job, n: usize, names: &mut HashSet<String>) -> Result<Vec<SourceFile>, Diagnostic> {
    let text = file.text.as_str();
    let eol = line_end_of(text);
    let fail =
        |msg: String| Diagnostic::error(&file.name, 0, 0, "", format!("max_lines_per_file = {n}: job {}: {msg}", job.name));
    if job.has_flow {
        return Err(fail("it has program flow (JUMP, labels, IF, ...) that cannot cross into sub-jobs: expected a limit of at least its line count".into()));
    }
    if job.early_ret {
        return Err(fail("it has a RET before its end: expected a limit of at least its line count".into()));
    }
    if job.other_points > 0 {
        return Err(fail("it has base/station axis or variable positions that paging does not carry".into()));
    }
    let mut header = slice(text, job.header).to_owned();
    if !header.is_empty() && !header.ends_with('\n') {
        header.push_str(eol);
    }
    let fixed_lines = 7 + job.header_lines;
    // Statements between NOP and END, grouped so that a MOVC run stays in one page.
    let body: Vec<usize> = (0..job.stmts.len()).skip(1).collect();
    let mut units: Vec<(usize, usize)> = Vec::new();
    let mut i = 0;
    while let Some(&si) = body.get(i) {
        let mut last = si;
        if let Some(StmtKind::Move(m)) = job.stmts.get(si).map(|s| &s.kind) {
            if let Some((r, 0)) = job.moves.get(*m as usize).and_then(|mv| mv.run) {
                if let Some(&lm) = job.runs.get(r as usize).and_then(|run| run.last()) {
                    last = job.moves.get(lm as usize).map_or(si, |mv| mv.stmt as usize);
                }
            }
        }
        let last = last.max(si);
        units.push((si, last));
        i += last - si + 1;
    }
    let mut pages: Vec<Page> = Vec::new();
    let mut page = Page::default();
    for &(a, b) in &units {
        let mut cost = unit_cost(job, &page, a, b);
        if fixed_lines + page.lines + cost > n && page.lines > 0 {
            pages.push(std::mem::take(&mut page));
            cost = unit_cost(job, &page, a, b);
        }
        if fixed_lines + cost > n {
            let line = job.stmts.get(a).map_or(0, |s| s.line.no());
            return Err(fail(format!(
                "the instructions from line {line} (a MOVC arc with its points) need {} lines with the job frame: expected a larger limit",
                fixed_lines + cost
            )));
        }
        for si in a..=b {
            add_stmt(text, eol, job, &mut page, si);
        }
    }
    if page.lines > 0 {
        pages.push(page);
    }
    if fixed_lines + pages.len() > n {
        return Err(fail(format!(
            "the main job calling its {} pages would have {} lines: expected a larger limit",
            pages.len(),
            fixed_lines + pages.len()
        )));
    }
    let ext = file.name.rfind('.').map_or(".JBI", |p| file.name.get(p..).unwrap_or(".JBI"));
    let mut out = Vec::with_capacity(pages.len() + 1);
    let mut main = String::new();
    let _ = write!(main, "/JOB{eol}//NAME {}{eol}//POS{eol}///NPOS 0,0,0,0,0,0{eol}//INST{eol}{header}NOP{eol}", job.name);
    for (k, pg) in pages.iter().enumerate() {
        let name = format!("{}_{}", job.name, k + 1);
        if name.chars().count() > MAX_NAME_CHARS {
            return Err(fail(format!("the page name {name} is longer than 32 characters: expected a shorter job name")));
        }
        if !names.insert(name.clone()) {
            return Err(fail(format!("the page name {name} is already the name of a job")));
        }
        let _ = write!(main, "CALL JOB:{name}{eol}");
        let mut s = String::with_capacity(pg.pos.len() + pg.body.len() + header.len() + 64);
        let _ = write!(s, "/JOB{eol}//NAME {name}{eol}//POS{eol}///NPOS {},0,0,0,0,0{eol}", pg.points);
        s.push_str(&pg.pos);
        let _ = write!(s, "//INST{eol}{header}NOP{eol}");
        s.push_str(&pg.body);
        let _ = write!(s, "END{eol}");
        let fname = format!("{name}{ext}");
        let path = file.path.as_ref().map(|p| p.with_file_name(&fname));
        out.push(SourceFile { name: fname, path, text: s });
    }
    let _ = write!(main, "END{eol}");
    out.insert(0, SourceFile { name: file.name.clone(), path: file.path.clone(), text: main });
    Ok(out)
}

fn sig_lines(from: &[Option<Bytes>; 5], to: &[Option<Bytes>; 5]) -> usize {
    from.iter().zip(to).filter(|(a, b)| a != b && b.is_some()).count()
}

/// Lines that statements `a..=b` add to `page` (statements, new points and their pseudo lines).
fn unit_cost(job: &Job, page: &Page, a: usize, b: usize) -> usize {
    let mut sig = page.sig;
    let mut fresh: Vec<u32> = Vec::new();
    let mut cost = 0;
    for si in a..=b {
        cost += 1;
        let Some(StmtKind::Move(m)) = job.stmts.get(si).map(|s| &s.kind) else { continue };
        let Some(pi) = job.moves.get(*m as usize).and_then(|mv| mv.point) else { continue };
        if page.num.contains_key(&pi) || fresh.contains(&pi) {
            continue;
        }
        let Some(p) = job.points.get(pi as usize) else { continue };
        let to = sig_of(job, p);
        cost += sig_lines(&sig, &to) + 1;
        sig = merge_sig(&sig, &to);
        fresh.push(pi);
    }
    cost
}

fn merge_sig(from: &[Option<Bytes>; 5], to: &[Option<Bytes>; 5]) -> [Option<Bytes>; 5] {
    let mut s = *from;
    for (a, b) in s.iter_mut().zip(to) {
        if b.is_some() {
            *a = *b;
        }
    }
    s
}

fn add_stmt(text: &str, eol: &str, job: &Job, page: &mut Page, si: usize) {
    let Some(st) = job.stmts.get(si) else { return };
    page.lines += 1;
    let line_text = text.get(st.line.start()..st.line.end()).unwrap_or("");
    match &st.kind {
        StmtKind::Move(m) => {
            let Some(mv) = job.moves.get(*m as usize) else { return };
            let Some(pi) = mv.point else { return };
            let num = match page.num.get(&pi) {
                Some(&k) => k,
                None => {
                    let k = page.points as u32;
                    let Some(p) = job.points.get(pi as usize) else { return };
                    let to = sig_of(job, p);
                    for (a, b) in page.sig.iter().zip(&to) {
                        if a != b {
                            if let Some(l) = b {
                                page.pos.push_str(slice(text, *l));
                                page.pos.push_str(eol);
                                page.lines += 1;
                            }
                        }
                    }
                    page.sig = merge_sig(&page.sig, &to);
                    let _ = write!(page.pos, "C{k:05}={}{eol}", slice(text, p.values));
                    page.lines += 1;
                    page.points += 1;
                    page.num.insert(pi, k);
                    k
                }
            };
            let has = if mv.op == Op::J { &mut page.has_vj } else { &mut page.has_v };
            let mut s = String::with_capacity(line_text.len() + 12);
            s.push_str(text.get(st.line.start()..mv.digits.s()).unwrap_or(""));
            let w = (mv.digits.e() - mv.digits.s()).max(5);
            let _ = write!(s, "{num:0w$}");
            s.push_str(text.get(mv.digits.e()..mv.target_end).unwrap_or(""));
            if mv.own.is_none() && !*has {
                if let Some(src) = job.speed(mv.speed) {
                    let _ = write!(s, " {}={}", src.key.word(), slice(text, src.value));
                }
            }
            *has = true;
            s.push_str(text.get(mv.target_end..st.line.end()).unwrap_or(""));
            page.body.push_str(&s);
        }
        StmtKind::Speed { v, vj } => {
            page.has_v |= *v;
            page.has_vj |= *vj;
            page.body.push_str(line_text);
        }
        _ => page.body.push_str(line_text),
    }
    page.body.push_str(eol);
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
