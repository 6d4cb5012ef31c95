//! INFORM reader: job files -> jobs (`//POS` positions with their pseudo-instructions, statements,
//! moves, MOVC runs) -> calls inlined in execution order -> motions. The [`Model`] keeps what the
//! writer and the paging need.

use super::arc::{arc_pose, arc_segment};
use super::lex::{
    Bytes, Line, Tok, count_lines, is_ws, lines, parse_decimal, parse_uint, point_ref, skip_ws, slice, split_word, tokens,
    trimmed,
};
use super::{MAX_CALL_DEPTH, MAX_CALLS, MAX_ERRORS, MAX_MOTIONS, MAX_NAME_CHARS, MAX_WARNINGS};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use crate::nc::{
    ArmConfiguration, Feed, FrameId, InformSpeedUnit, Interpolation, Motion, NcOptions, SourceFile, SourceSpan, Target,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use robomach::deviation::Configuration;
use robomach::robot::Joints;
use std::collections::{HashMap, HashSet};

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
pub(crate) enum PosType {
    Pulse,
    Base,
    Robot,
    User,
    Tool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ValueKind {
    Pulse,
    Rectan,
}

/// The `//POS` pseudo-instructions in force (value, and the line that set it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct PosState {
    pub user: Option<(u32, Bytes)>,
    pub tool: Option<(u32, Bytes)>,
    pub postype: Option<(PosType, Bytes)>,
    pub kind: Option<(ValueKind, Bytes)>,
    pub rconf: Option<u32>,
}

#[derive(Debug, Clone)]
pub(crate) struct Rconf {
    raw: String,
    decoded: Option<Configuration>,
    pub line: Bytes,
}

/// What a position line is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PKind {
    Pulse,
    Base,
    User(u32),
    Bad,
}

#[derive(Debug, Clone)]
pub(crate) struct Point {
    pub number: u32,
    /// Line start (with indentation) and content end.
    pub line_start: usize,
    pub content: Bytes,
    line_no: usize,
    /// The digits of the label.
    pub label: Bytes,
    /// The text after `=`.
    pub values: Bytes,
    pub v: [f64; 6],
    state: u32,
    pub kind: PKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Op {
    J,
    L,
    C,
    S,
}

impl Op {
    pub fn word(self) -> &'static str {
        match self {
            Op::J => "MOVJ",
            Op::L => "MOVL",
            Op::C => "MOVC",
            Op::S => "MOVS",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SpeedKey {
    V,
    Vj,
}

impl SpeedKey {
    pub fn word(self) -> &'static str {
        match self {
            SpeedKey::V => "V",
            SpeedKey::Vj => "VJ",
        }
    }
}

/// A speed value written in the job.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SpeedTok {
    pub key: SpeedKey,
    pub value: Bytes,
    v: f64,
    line_no: u32,
}

#[derive(Debug, Clone)]
pub(crate) struct Move {
    pub op: Op,
    pub stmt: u32,
    pub point: Option<u32>,
    /// Digits of the target (`00012` of `C00012`) and the end of the target token.
    pub digits: Bytes,
    pub target_end: usize,
    /// Index into `Job::speeds`: the move's own speed, and the speed in force.
    pub own: Option<u32>,
    pub speed: Option<u32>,
    pub pl: Option<u8>,
    pub uf: Option<u32>,
    /// MOVC run and position in it.
    pub run: Option<(u32, u32)>,
    via: Option<Box<Target>>,
    pub ext_axes: bool,
    ok: bool,
}

#[derive(Debug, Clone)]
pub(crate) enum StmtKind {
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
pub(crate) struct Stmt {
    pub line: Line,
    pub content: Bytes,
    pub kind: StmtKind,
}

#[derive(Debug, Clone)]
pub(crate) struct Npos {
    pub counts: [u64; 6],
    pub first: Bytes,
}

#[derive(Debug, Default)]
pub(crate) struct Job {
    pub file: usize,
    pub name: String,
    name_line: Line,
    pub npos: Option<Npos>,
    pub points: Vec<Point>,
    by_number: Vec<u32>,
    states: Vec<PosState>,
    pub rconfs: Vec<Rconf>,
    speeds: Vec<SpeedTok>,
    pub other_points: usize,
    /// Whole lines between `//INST` and `NOP`.
    pub header: Bytes,
    pub header_lines: usize,
    pub stmts: Vec<Stmt>,
    calls: Vec<CallRef>,
    pub moves: Vec<Move>,
    pub runs: Vec<Vec<u32>>,
    pub has_flow: bool,
    pub early_ret: bool,
    pub line_count: usize,
}

impl Job {
    fn point_index(&self, number: u32) -> Option<u32> {
        self.by_number.get(number as usize).copied().filter(|&i| i != u32::MAX)
    }
    pub fn state_of(&self, p: &Point) -> PosState {
        self.states.get(p.state as usize).copied().unwrap_or_default()
    }
    pub fn speed(&self, i: Option<u32>) -> Option<SpeedTok> {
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
pub(crate) fn pose_of(v: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3),
        UnitQuaternion::from_euler_angles(v[3].to_radians(), v[4].to_radians(), v[5].to_radians()),
    )
}

/// Cartesian values of a pose (inverse of [`pose_of`]).
pub(crate) fn values_of(pose: &Isometry3<f64>) -> [f64; 6] {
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

pub(crate) fn tcp_in_unit(v: f64, unit: InformSpeedUnit) -> f64 {
    match unit {
        InformSpeedUnit::MillimetresPerSecond => v * 1e3,
        InformSpeedUnit::CentimetresPerMinute => v * 6000.0,
    }
}

pub(crate) fn unit_name(unit: InformSpeedUnit) -> &'static str {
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
// Program: jobs, calls, motions
// ---------------------------------------------------------------------------------------------

/// Everything the reader learns: jobs, the execution order of their moves and the motions.
#[derive(Debug)]
pub(crate) struct Model {
    pub jobs: Vec<Job>,
    /// `(job, move)` of each motion.
    pub order: Vec<(u32, u32)>,
    /// The motions (empty unless built).
    pub motions: Vec<Motion>,
    pub warnings: Vec<Diagnostic>,
}

impl Model {
    /// Motion `i` of the program.
    pub fn motion(&self, i: usize, opts: &NcOptions) -> Option<Motion> {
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
pub(crate) fn analyse(files: &[SourceFile], opts: &NcOptions, build: bool) -> Result<Model, Diagnostics> {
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
