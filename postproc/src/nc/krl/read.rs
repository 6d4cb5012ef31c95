//! KRL reader: files -> modules (routines as statement lists, `.dat` declarations) -> execution
//! in call order -> motions. The [`Analysis`] keeps, next to the common motion model, everything
//! the writer needs (speed assignment sites, insertion points, aggregate spans).

use super::lex::{self, AggSpan, Item, T, Tok, Val, is_punct, is_word};
use super::{MAX_CALL_DEPTH, MAX_ERRORS, MAX_EXECUTED_STATEMENTS, MAX_MOTIONS, MAX_WARNINGS};
use crate::diagnostics::Diagnostic;
use crate::nc::{ArmConfiguration, Feed, FrameDefinition, FrameId, Interpolation, Motion, SourceFile, SourceSpan, Target};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use robomach::deviation::Configuration;
use robomach::robot::Joints;
use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hash, Hasher};

// ---------------------------------------------------------------------------------------------
// Small helpers: lines, case-insensitive keys, a fast hasher
// ---------------------------------------------------------------------------------------------

/// One line of a file: `start..end` is the text without the line end, `next` the start of the
/// next line, `no` the 1-based line number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Line {
    pub start: usize,
    pub end: usize,
    pub next: usize,
    pub no: usize,
}

/// Iterate over the lines of `text` (a final line without line end included; none for "").
pub(crate) fn lines(text: &str) -> impl Iterator<Item = Line> + '_ {
    let b = text.as_bytes();
    let mut pos = 0usize;
    let mut no = 0usize;
    std::iter::from_fn(move || {
        if pos >= b.len() {
            return None;
        }
        let start = pos;
        let nl = b[pos..].iter().position(|&c| c == b'\n').map(|i| pos + i);
        let (end, next) = match nl {
            Some(i) => (if i > start && b[i - 1] == b'\r' { i - 1 } else { i }, i + 1),
            None => (b.len(), b.len()),
        };
        pos = next;
        no += 1;
        Some(Line { start, end, next, no })
    })
}

/// FNV-1a: names are short, SipHash would dominate the lookups.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fnv(u64);
impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}
impl Hasher for Fnv {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}
pub(crate) type FnvBuild = BuildHasherDefault<Fnv>;

/// A name (ASCII case-insensitive) with an optional array index (`u32::MAX` = none).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Key<'a> {
    pub name: &'a str,
    pub index: u32,
}
impl Hash for Key<'_> {
    fn hash<H: Hasher>(&self, state: &mut H) {
        for b in self.name.bytes() {
            state.write_u8(b.to_ascii_uppercase());
        }
        state.write_u32(self.index);
    }
}
impl PartialEq for Key<'_> {
    fn eq(&self, o: &Self) -> bool {
        self.index == o.index && self.name.eq_ignore_ascii_case(o.name)
    }
}
impl Eq for Key<'_> {}

pub(crate) const NO_INDEX: u32 = u32::MAX;

/// Uppercase a keyword into a stack buffer (None if longer than the buffer: not a keyword).
fn upper<'b>(s: &str, buf: &'b mut [u8; 20]) -> Option<&'b str> {
    if s.len() > buf.len() {
        return None;
    }
    for (d, c) in buf.iter_mut().zip(s.bytes()) {
        *d = c.to_ascii_uppercase();
    }
    std::str::from_utf8(&buf[..s.len()]).ok()
}

// ---------------------------------------------------------------------------------------------
// Parsed modules
// ---------------------------------------------------------------------------------------------

/// Motion keyword.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum MoveKind {
    Ptp,
    Lin,
    Circ,
}

/// A point value (inline aggregate, `.dat` declaration or assignment); compact (32-bit offsets:
/// files are at most 4 GiB) as a program may hold millions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PointVal {
    pub geo: Geo,
    /// Status `S` and turn `T`: value and text span.
    s: Option<[u32; 3]>,
    t: Option<[u32; 3]>,
    /// Any of E1..E6 non-zero.
    pub ext_nonzero: bool,
    /// File, span of the aggregate `{...}`, line.
    file: u32,
    agg: [u32; 2],
    line: u32,
}

/// Offsets and line numbers in 32 bits (files are checked to be at most 4 GiB).
fn small(v: usize) -> u32 {
    u32::try_from(v).unwrap_or(u32::MAX)
}

impl PointVal {
    fn new(
        geo: Geo,
        s: Option<(u32, usize, usize)>,
        t: Option<(u32, usize, usize)>,
        ext_nonzero: bool,
        file: usize,
        agg: (usize, usize),
        line: usize,
    ) -> Self {
        let pack = |x: Option<(u32, usize, usize)>| x.map(|(v, a, b)| [v, small(a), small(b)]);
        PointVal {
            geo,
            s: pack(s),
            t: pack(t),
            ext_nonzero,
            file: small(file),
            agg: [small(agg.0), small(agg.1)],
            line: small(line),
        }
    }
    pub fn s(&self) -> Option<(u32, usize, usize)> {
        self.s.map(|[v, a, b]| (v, a as usize, b as usize))
    }
    pub fn t(&self) -> Option<(u32, usize, usize)> {
        self.t.map(|[v, a, b]| (v, a as usize, b as usize))
    }
    pub fn file(&self) -> usize {
        self.file as usize
    }
    pub fn agg(&self) -> (usize, usize) {
        (self.agg[0] as usize, self.agg[1] as usize)
    }
    pub fn line(&self) -> usize {
        self.line as usize
    }
}

/// Cartesian pose [m] or joints [rad].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Geo {
    Pose(Isometry3<f64>),
    Joints(Joints),
}

/// Target expression of a motion statement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TExpr {
    /// Inline aggregate: index into `points`.
    Inline(u32),
    /// A point name (with optional array index).
    Named { name: (usize, usize), index: u32 },
}

/// A speed value: a literal or a variable name.
#[derive(Debug, Clone, Copy, PartialEq)]
enum VExpr {
    Num(f64, usize, usize),
    Name(usize, usize),
}

/// What `$BASE` / `$TOOL` is set to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sel {
    /// A frame aggregate: index into `points` (a pose).
    Literal(u32),
    /// `BASE_DATA[n]` / `TOOL_DATA[n]`.
    Data(u32),
    /// `$NULLFRAME`.
    Null,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BasCmd {
    InitMov,
    VelCp,
    VelPtp,
    CpParams,
    PtpParams,
    Frames,
    Base,
    Tool,
    /// Any other command (no effect on the model).
    Other,
}

#[cfg(test)]
pub(crate) const STMT_SIZE: usize = std::mem::size_of::<Stmt>();

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stmt {
    Move {
        kind: MoveKind,
        target: TExpr,
        via: Option<(TExpr, usize, usize)>,
        span: (usize, usize),
        line: Line,
        ilf: Option<u32>,
    },
    VelCp {
        value: VExpr,
        line: Line,
    },
    VelAxis {
        axis: usize,
        value: VExpr,
        line: Line,
    },
    Bas {
        cmd: BasCmd,
        arg: Option<VExpr>,
        line: Line,
        ilf: Option<u32>,
    },
    Base {
        sel: Sel,
        line: Line,
    },
    Tool {
        sel: Sel,
        line: Line,
    },
    BaseData {
        n: u32,
        point: u32,
        line: Line,
    },
    Act {
        which: Act,
        name: (usize, usize),
        line: Line,
    },
    PointAssign {
        name: (usize, usize),
        index: u32,
        point: u32,
        line: Line,
    },
    /// An assignment to `name` that is not a full aggregate (an error if `name` is a point).
    Touch {
        name: (usize, usize),
        line: Line,
    },
    Call {
        name: (usize, usize),
        args: bool,
        line: Line,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Act {
    Fdat,
    Ldat,
    Pdat,
}

/// An inline-form (ILF) motion fold: `;FOLD LIN P1 Vel=2 m/s CPDAT1 ...;%{PE}...%P ..., 5:2, ...`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ilf {
    /// Span of the number after `Vel=` in the fold header.
    pub vel: Option<(usize, usize)>,
    /// The header's velocity value.
    pub vel_value: Option<f64>,
    /// Span of the velocity parameter value in the `%P` list.
    pub p: Option<(usize, usize)>,
    /// Offset after the `;ENDFOLD` line (after its line end).
    pub end: usize,
    pub line: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DeclKind {
    Pos,
    Axis,
    Fdat,
    Ldat,
    Pdat,
    Number,
    Other,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Decl {
    kind: DeclKind,
    /// Points: index into `points` (`u32::MAX` = no value / invalid).
    point: u32,
    /// REAL/INT value.
    number: Option<f64>,
    /// FDAT: tool, base, external TCP.
    fdat: Option<(u32, u32, bool)>,
    file: usize,
    line: Line,
}

type DeclMap<'a> = HashMap<Key<'a>, Decl, FnvBuild>;

#[derive(Debug, Clone)]
pub(crate) struct Routine<'a> {
    pub name: &'a str,
    pub params: bool,
    pub function: bool,
    stmts: std::ops::Range<usize>,
    /// The `DEF` line and the `END` line.
    pub def_line: Line,
    pub end_line: Option<Line>,
}

/// One `.src` module (with its `.dat`).
#[derive(Debug)]
pub(crate) struct Module<'a> {
    pub src: usize,
    pub dat: Option<usize>,
    pub name: &'a str,
    pub routines: Vec<Routine<'a>>,
    stmts: Vec<Stmt>,
    decls: DeclMap<'a>,
    ilf: Vec<Ilf>,
    /// `DEFDAT` line and `ENDDAT` line of the `.dat`.
    pub defdat: Option<Line>,
    pub enddat: Option<Line>,
    /// Names of `.dat` declarations with their lines (for paging).
    pub dat_entries: Vec<(&'a str, Line)>,
    /// `EXT`/`EXTFCT` lines of the `.dat`.
    pub dat_ext: Vec<Line>,
}

// ---------------------------------------------------------------------------------------------
// The analysis handed to the writer
// ---------------------------------------------------------------------------------------------

/// A place that sets `$VEL.CP`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct VelSite {
    /// The value's bytes.
    pub span: SourceSpan,
    pub value: f64,
    /// Inline-form metadata to update with the value: header `Vel=` and `%P` spans.
    pub ilf: Option<(Option<SourceSpan>, Option<SourceSpan>)>,
    /// The motion of the site's inline form (the site is the form's own BAS call).
    pub ilf_motion: Option<usize>,
    /// How often the site was executed.
    pub executed: u32,
    /// Indentation of the site's line.
    pub indent: SourceSpan,
    /// The inline-form fold the site is in (module, fold).
    pub fold: Option<(usize, u32)>,
}

/// Execution-order events the feed writer walks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Event {
    Site(usize),
    Cp(usize),
}

/// A statement that selects a controller base frame (`BASE_DATA[n]`, FDAT `BASE_NO n`) whose
/// values the program does not define: the writer inserts `$BASE=` after it on re-placement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct BaseSelect {
    pub file: usize,
    /// Offset just after the selecting line (after its line end).
    pub after: usize,
    pub line: usize,
    pub indent: (usize, usize),
}

/// Writer data of one motion (compact: one per motion of a possibly huge program).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MotionExtra {
    pub kind: MoveKind,
    /// Inside an inline-form fold.
    pub ilf: bool,
    /// The statement ran more than once (a subprogram called several times).
    pub multi: bool,
    /// Module and statement index (execution counts).
    module: u32,
    stmt: u32,
    /// `$VEL.CP` site in force (CP motions) and controller base selection in force (frame
    /// numbered and not defined by the program); `NONE` = none.
    site: u32,
    base_select: u32,
    /// Length of the statement line's indentation.
    indent_len: u32,
    /// The motion statement (as [`Motion::statement`]).
    pub statement: SourceSpan,
    /// Start of the statement's line.
    line_start: usize,
    /// Offset after the motion (after its inline-form fold if in one).
    after: usize,
    /// The end target's aggregate.
    pub target_agg: SourceSpan,
    /// CIRC: the auxiliary point's aggregate and the aux expression in the statement.
    circ: Option<Box<(SourceSpan, SourceSpan)>>,
}

const NONE: u32 = u32::MAX;

fn opt(v: u32) -> Option<usize> {
    (v != NONE).then_some(v as usize)
}

fn compact(v: Option<usize>) -> u32 {
    v.and_then(|x| u32::try_from(x).ok()).filter(|&x| x != NONE).unwrap_or(NONE)
}

impl MotionExtra {
    pub fn file(&self) -> usize {
        self.statement.file
    }
    pub fn site(&self) -> Option<usize> {
        opt(self.site)
    }
    pub fn base_select(&self) -> Option<usize> {
        opt(self.base_select)
    }
    /// Start of the statement's line.
    pub fn line_start(&self) -> usize {
        self.line_start
    }
    /// The indentation of the statement's line.
    pub fn indent(&self) -> (usize, usize) {
        (self.line_start, self.line_start + self.indent_len as usize)
    }
    pub fn after(&self) -> usize {
        self.after
    }
    pub fn via_agg(&self) -> Option<SourceSpan> {
        self.circ.as_ref().map(|c| c.0)
    }
    pub fn via_expr(&self) -> Option<SourceSpan> {
        self.circ.as_ref().map(|c| c.1)
    }
}

/// Everything the reader found.
#[derive(Debug, Clone, Default)]
pub(crate) struct Analysis {
    pub motions: Vec<Motion>,
    pub extra: Vec<MotionExtra>,
    pub frames: Vec<FrameDefinition>,
    pub sites: Vec<VelSite>,
    pub events: Vec<Event>,
    /// Aggregates of frames the program defines (`$BASE={..}`, `BASE_DATA[n]={..}`).
    pub base_literals: Vec<SourceSpan>,
    pub base_selects: Vec<BaseSelect>,
}

// ---------------------------------------------------------------------------------------------
// Diagnostics sink
// ---------------------------------------------------------------------------------------------

pub(crate) struct Sink<'a> {
    files: &'a [SourceFile],
    pub errors: Vec<Diagnostic>,
    pub warnings: Vec<Diagnostic>,
    warned: HashSet<String>,
    dropped_warnings: usize,
    reported: HashSet<(usize, usize)>,
    pub stop: bool,
}

impl<'a> Sink<'a> {
    pub fn new(files: &'a [SourceFile]) -> Self {
        Sink {
            files,
            errors: Vec::new(),
            warnings: Vec::new(),
            warned: HashSet::new(),
            dropped_warnings: 0,
            reported: HashSet::new(),
            stop: false,
        }
    }

    fn diag(&self, file: usize, line: &Line, at: usize, msg: String, error: bool) -> Diagnostic {
        let text = self.files.get(file).map_or("", |f| f.text.as_str());
        let name = self.files.get(file).map_or("", |f| f.name.as_str());
        let at = at.clamp(line.start, line.end.max(line.start));
        let line_text = text.get(line.start..line.end).unwrap_or("");
        let col = text.get(line.start..at).map_or(1, |s| s.chars().count() + 1);
        if error {
            Diagnostic::error(name, line.no, col, line_text, msg)
        } else {
            Diagnostic::warning(name, line.no, col, line_text, msg)
        }
    }

    /// An error at byte `at` of `line` in `file` (once per place).
    pub fn error(&mut self, file: usize, line: &Line, at: usize, msg: impl Into<String>) {
        if self.stop || !self.reported.insert((file, at)) {
            return;
        }
        let d = self.diag(file, line, at, msg.into(), true);
        self.errors.push(d);
        if self.errors.len() >= MAX_ERRORS {
            let name = self.files.get(file).map_or("", |f| f.name.as_str());
            self.errors.push(Diagnostic::error(name, 0, 0, "", format!("too many errors ({MAX_ERRORS}): reading stopped")));
            self.stop = true;
        }
    }

    /// A warning, once per `key`.
    pub fn warn(&mut self, key: String, file: usize, line: &Line, at: usize, msg: impl Into<String>) {
        if !self.warned.insert(key) {
            return;
        }
        if self.warnings.len() >= MAX_WARNINGS {
            self.dropped_warnings += 1;
            return;
        }
        let d = self.diag(file, line, at, msg.into(), false);
        self.warnings.push(d);
    }

    pub fn finish_warnings(&mut self) -> Vec<Diagnostic> {
        let mut w = std::mem::take(&mut self.warnings);
        if self.dropped_warnings > 0 {
            let name = self.files.first().map_or("", |f| f.name.as_str());
            w.push(Diagnostic::warning(name, 0, 0, "", format!("{} more warnings not shown", self.dropped_warnings)));
        }
        w
    }
}

// ---------------------------------------------------------------------------------------------
// Aggregates -> points
// ---------------------------------------------------------------------------------------------

/// Components: X Y Z A B C S T E1..E6 (0..14), A1..A6 (14..20).
fn component(name: &str) -> Option<usize> {
    let b = name.as_bytes();
    match b {
        [c] => match c.to_ascii_uppercase() {
            b'X' => Some(0),
            b'Y' => Some(1),
            b'Z' => Some(2),
            b'A' => Some(3),
            b'B' => Some(4),
            b'C' => Some(5),
            b'S' => Some(6),
            b'T' => Some(7),
            _ => None,
        },
        [c, d @ b'1'..=b'6'] => {
            let k = usize::from(d - b'1');
            match c.to_ascii_uppercase() {
                b'E' => Some(8 + k),
                b'A' => Some(14 + k),
                _ => None,
            }
        }
        _ => None,
    }
}

pub(crate) const NCOMP: usize = 20;

/// Component values and spans of an aggregate.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Comps {
    pub v: [f64; NCOMP],
    pub span: [(usize, usize); NCOMP],
    pub have: u32,
}

/// Which kind of point an aggregate must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Want {
    Any,
    Pos,
    Axis,
    /// A FRAME ($BASE, $TOOL, BASE_DATA): X..C only.
    Frame,
}

/// Read the components of an aggregate's items.
pub(crate) fn comps_of(text: &str, items: &[Item], agg: &AggSpan, want: Want) -> Result<(Comps, bool), (usize, String)> {
    let mut c = Comps::default();
    comps_into(text, items, agg, want, &mut c).map(|axis| (c, axis))
}

impl Default for Comps {
    fn default() -> Self {
        Comps { v: [0.0; NCOMP], span: [(0, 0); NCOMP], have: 0 }
    }
}

/// [`comps_of`] into a reused buffer (only the components in `have` are valid); returns whether
/// the aggregate is an axis position.
fn comps_into(text: &str, items: &[Item], agg: &AggSpan, want: Want, c: &mut Comps) -> Result<bool, (usize, String)> {
    c.have = 0;
    let mut want = want;
    if let Some((a, b)) = agg.ty {
        let ty = &text[a..b];
        let t = if ty.eq_ignore_ascii_case("E6POS") || ty.eq_ignore_ascii_case("POS") {
            Want::Pos
        } else if ty.eq_ignore_ascii_case("FRAME") {
            Want::Frame
        } else if ty.eq_ignore_ascii_case("E6AXIS") || ty.eq_ignore_ascii_case("AXIS") {
            Want::Axis
        } else {
            return Err((a, format!("unexpected aggregate type {ty}: expected E6POS, POS, FRAME, E6AXIS or AXIS")));
        };
        let fits =
            matches!((want, t), (Want::Any, _) | (Want::Pos | Want::Frame, Want::Pos | Want::Frame) | (Want::Axis, Want::Axis));
        if !fits {
            return Err((a, format!("aggregate of type {ty} where a {} is expected", want_name(want))));
        }
        if want == Want::Any {
            want = t;
        }
    }
    for it in items {
        let name = &text[it.name.0..it.name.1];
        let Some(k) = component(name) else {
            return Err((
                it.name.0,
                format!("unknown component {name}: expected X, Y, Z, A, B, C, S, T, E1..E6 (positions) or A1..A6, E1..E6 (axes)"),
            ));
        };
        let Val::Num(v, s, e) = it.val else {
            return Err((it.name.0, format!("expected a number after {name}")));
        };
        if c.have & (1 << k) != 0 {
            return Err((it.name.0, format!("component {name} given twice")));
        }
        c.have |= 1 << k;
        c.v[k] = v;
        c.span[k] = (s, e);
    }
    let cart = c.have & 0xff != 0; // X..T
    let axis = c.have & (0x3f << 14) != 0;
    let at = agg.s;
    if cart && axis {
        return Err((at, "aggregate mixes Cartesian components (X..C) with axis components (A1..A6)".into()));
    }
    let is_axis = match want {
        Want::Axis => true,
        Want::Pos | Want::Frame => false,
        Want::Any => axis,
    };
    if is_axis {
        if cart {
            return Err((at, "expected axis components A1..A6 (an E6AXIS/AXIS), found Cartesian components".into()));
        }
        if let Some(k) = (0..6).find(|k| c.have & (1 << (14 + k)) == 0) {
            return Err((
                agg.e.saturating_sub(1),
                format!("missing component A{}: expected all of A1..A6 (partial aggregates are not supported)", k + 1),
            ));
        }
    } else {
        if axis {
            return Err((at, "expected Cartesian components X, Y, Z, A, B, C, found axis components".into()));
        }
        const NAMES: [&str; 6] = ["X", "Y", "Z", "A", "B", "C"];
        if let Some(k) = (0..6).find(|k| c.have & (1 << k) == 0) {
            return Err((
                agg.e.saturating_sub(1),
                format!(
                    "missing component {}: expected all of X, Y, Z, A, B, C (partial aggregates are not supported)",
                    NAMES[k]
                ),
            ));
        }
        if want == Want::Frame {
            if let Some(k) = (6..14).find(|k| c.have & (1 << k) != 0) {
                return Err((c.span[k].0, "a FRAME has only X, Y, Z, A, B, C".into()));
            }
        }
    }
    Ok(is_axis)
}

fn want_name(w: Want) -> &'static str {
    match w {
        Want::Any => "point",
        Want::Pos => "Cartesian position (E6POS/POS/FRAME)",
        Want::Axis => "axis position (E6AXIS/AXIS)",
        Want::Frame => "FRAME",
    }
}

/// Pose of KRL X, Y, Z [mm], A, B, C [deg]: R = Rz(A) Ry(B) Rx(C).
pub(crate) fn pose_of(v: &[f64]) -> Isometry3<f64> {
    let r = |d: f64| d.to_radians();
    Isometry3::from_parts(
        Translation3::new(v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3),
        UnitQuaternion::from_euler_angles(r(v[5]), r(v[4]), r(v[3])),
    )
}

fn point_of(c: &Comps, is_axis: bool, file: usize, agg: &AggSpan, line: usize) -> Result<PointVal, (usize, String)> {
    let geo = if is_axis { Geo::Joints(Joints::from_fn(|i, _| c.v[14 + i].to_radians())) } else { Geo::Pose(pose_of(&c.v[..6])) };
    type Flags = Option<(u32, usize, usize)>;
    let int = |k: usize, name: &str| -> Result<Flags, (usize, String)> {
        if c.have & (1 << k) == 0 {
            return Ok(None);
        }
        let v = c.v[k];
        if v < 0.0 || v.fract() != 0.0 || v > 65535.0 {
            return Err((c.span[k].0, format!("expected {name} as a whole number 0..65535 (bit flags)")));
        }
        Ok(Some((v as u32, c.span[k].0, c.span[k].1)))
    };
    let s = int(6, "the status S")?;
    let t = int(7, "the turn T")?;
    let ext_nonzero = (8..14).any(|k| c.have & (1 << k) != 0 && c.v[k] != 0.0);
    Ok(PointVal::new(geo, s, t, ext_nonzero, file, (agg.s, agg.e), line))
}

/// KUKA status bits onto robomach's configuration (see the module documentation).
pub(crate) fn decode_status(s: u32) -> Configuration {
    let back = s & 1 != 0;
    // bit 1 set: bent as in the zero pose; robomach swaps up/down behind axis 1
    let bend_as_zero_pose = s & 2 != 0;
    Configuration { back, elbow_down: bend_as_zero_pose == back, flip: s & 4 == 0 }
}

// ---------------------------------------------------------------------------------------------
// Parsing the files
// ---------------------------------------------------------------------------------------------

/// All modules of a program.
#[derive(Debug)]
pub(crate) struct Parsed<'a> {
    pub modules: Vec<Module<'a>>,
    points: Vec<PointVal>,
    globals: DeclMap<'a>,
}

fn is_dat_name(name: &str) -> bool {
    name.len() >= 4 && name[name.len() - 4..].eq_ignore_ascii_case(".dat")
}

fn stem(name: &str) -> &str {
    let base = name.rsplit(['/', '\\']).next().unwrap_or(name);
    match base.rfind('.') {
        Some(i) if i > 0 => &base[..i],
        _ => base,
    }
}

fn first_code_word(text: &str) -> Option<&str> {
    for l in lines(text).take(200) {
        let t = text[l.start..l.end].trim_start_matches('\u{feff}').trim();
        if t.is_empty() || t.starts_with(';') || t.starts_with('&') {
            continue;
        }
        return t.split(|c: char| !c.is_ascii_alphanumeric() && c != '_').next();
    }
    None
}

/// The name of the data list a `.dat` declares (`DEFDAT  $CONFIG` -> `$CONFIG`), so that a
/// `$config.dat` given under another file name is still the global one.
fn defdat_name(text: &str) -> Option<&str> {
    for l in lines(text).take(200) {
        let t = text[l.start..l.end].trim_start_matches('\u{feff}').trim();
        if t.is_empty() || t.starts_with(';') || t.starts_with('&') {
            continue;
        }
        let mut words = t.split_whitespace();
        return match words.next() {
            Some(w) if w.eq_ignore_ascii_case("DEFDAT") => words.next(),
            _ => None,
        };
    }
    None
}

/// Whether file `f` is a `.dat` (by name, else by content).
pub(crate) fn is_dat(f: &SourceFile) -> bool {
    let n = f.name.as_str();
    if is_dat_name(n) {
        return true;
    }
    if n.len() >= 4 && n[n.len() - 4..].eq_ignore_ascii_case(".src") {
        return false;
    }
    first_code_word(&f.text).is_some_and(|w| w.eq_ignore_ascii_case("DEFDAT"))
}

pub(crate) struct Parser<'a, 's> {
    files: &'a [SourceFile],
    pub sink: &'s mut Sink<'a>,
    toks: Vec<Tok>,
    items: Vec<Item>,
    points: Vec<PointVal>,
    stmt_reserve: usize,
    comps: Comps,
    /// Compute poses (false: the writer's analysis, which uses the parsed program's poses).
    geometry: bool,
}

/// Largest number of elements reserved ahead from a line count (beyond it vectors grow).
const MAX_RESERVE: usize = 1 << 21;

/// Bytes per line assumed for reserving (a motion line with an inline target has 50-80).
const BYTES_PER_LINE: usize = 32;

/// Parse every file into modules (errors go to `sink`).
pub(crate) fn parse_modules<'a>(files: &'a [SourceFile], sink: &mut Sink<'a>, geometry: bool) -> Parsed<'a> {
    if let Some(f) = files.iter().find(|f| u32::try_from(f.text.len()).is_err()) {
        sink.errors.push(Diagnostic::error(&f.name, 0, 0, "", "the file is larger than 4 GiB: not supported"));
        return Parsed { modules: Vec::new(), points: Vec::new(), globals: HashMap::default() };
    }
    // about one statement and one point per line: reserve (capped) instead of regrowing
    let src_bytes: usize = files.iter().filter(|f| !is_dat(f)).map(|f| f.text.len()).sum();
    let all_bytes: usize = files.iter().map(|f| f.text.len()).sum();
    let points = Vec::with_capacity((all_bytes / BYTES_PER_LINE).min(MAX_RESERVE));
    let src_lines = src_bytes / BYTES_PER_LINE;
    let mut p = Parser {
        files,
        sink,
        toks: Vec::with_capacity(64),
        items: Vec::with_capacity(32),
        points,
        stmt_reserve: src_lines.min(MAX_RESERVE),
        comps: Comps::default(),
        geometry,
    };
    let mut modules: Vec<Module<'a>> = Vec::new();
    let mut dats: Vec<usize> = Vec::new();
    for (i, f) in files.iter().enumerate() {
        if is_dat(f) {
            dats.push(i);
        } else {
            modules.push(p.parse_src(i));
        }
    }
    let mut globals: DeclMap<'a> = HashMap::default();
    for d in dats {
        let st = stem(&files[d].name);
        let owner = modules.iter().position(|m| m.dat.is_none() && stem(&files[m.src].name).eq_ignore_ascii_case(st));
        let config =
            st.eq_ignore_ascii_case("$config") || defdat_name(&files[d].text).is_some_and(|n| n.eq_ignore_ascii_case("$config"));
        if owner.is_none() && !config {
            let l = Line { start: 0, end: files[d].text.find('\n').unwrap_or(files[d].text.len()), next: 0, no: 1 };
            p.sink.warn(
                format!("dat-without-src {d}"),
                d,
                &l,
                0,
                format!("{} has no matching .src among the files: only its GLOBAL declarations are used", files[d].name),
            );
        }
        let mut local: DeclMap<'a> = HashMap::default();
        let mut entries = Vec::new();
        let mut ext = Vec::new();
        let (defdat, enddat) = p.parse_dat(d, &mut local, &mut globals, config || owner.is_none(), &mut entries, &mut ext);
        if let Some(m) = owner.and_then(|o| modules.get_mut(o)) {
            m.dat = Some(d);
            // .src DECLs (no values) must not hide the .dat ones: the .dat wins, .src locals stay
            for (k, v) in local {
                m.decls.insert(k, v);
            }
            m.defdat = defdat;
            m.enddat = enddat;
            m.dat_entries = entries;
            m.dat_ext = ext;
        }
    }
    if modules.is_empty() {
        let name = files.first().map_or("", |f| f.name.as_str());
        p.sink.errors.push(Diagnostic::error(
            name,
            0,
            0,
            "",
            "no .src file: expected a KRL program (DEF Name( ) ... END) as the first file",
        ));
    } else if files.first().is_some_and(is_dat) {
        let name = files.first().map_or("", |f| f.name.as_str());
        p.sink.errors.push(Diagnostic::error(
            name,
            0,
            0,
            "",
            "the first file is a .dat: expected the program's .src first (then its .dat)",
        ));
    }
    let points = std::mem::take(&mut p.points);
    Parsed { modules, points, globals }
}

impl<'a> Parser<'a, '_> {
    fn text(&self, file: usize) -> &'a str {
        self.files.get(file).map_or("", |f| f.text.as_str())
    }

    /// Lex `line`; `Ok(comment start)`.
    fn lex(&mut self, file: usize, line: &Line) -> Option<usize> {
        let text = self.text(file);
        let start = if line.start == 0 && text.starts_with('\u{feff}') { 3.min(line.end) } else { line.start };
        match lex::lex_line(text, start, line.end, &mut self.toks) {
            Ok(c) => Some(c),
            Err((at, msg)) => {
                self.sink.error(file, line, at, msg);
                None
            }
        }
    }

    fn parse_src(&mut self, file: usize) -> Module<'a> {
        let text = self.text(file);
        let mut m = Module {
            src: file,
            dat: None,
            name: "",
            routines: Vec::new(),
            stmts: Vec::with_capacity(std::mem::take(&mut self.stmt_reserve)),
            decls: HashMap::default(),
            ilf: Vec::new(),
            defdat: None,
            enddat: None,
            dat_entries: Vec::new(),
            dat_ext: Vec::new(),
        };
        let mut folds: Vec<Option<u32>> = Vec::new();
        let mut current: Option<Routine<'a>> = None;
        let mut seen_def = false;
        for line in lines(text) {
            if self.sink.stop {
                break;
            }
            if let Some(at) = header_line(text, &line) {
                if seen_def {
                    self.sink.error(file, &line, at, "'&' header lines belong at the top of the file, before DEF");
                }
                continue;
            }
            let Some(comment) = self.lex(file, &line) else { continue };
            if comment < line.end && self.toks.is_empty() {
                self.fold_marker(file, &line, comment, &mut folds, &mut m.ilf);
            }
            if self.toks.is_empty() {
                continue;
            }
            let t0 = self.toks[0];
            let ilf = folds.iter().rev().find_map(|f| *f);
            match current.take() {
                None => {
                    let k = usize::from(is_word(text, &t0, "GLOBAL"));
                    let kw = self.toks.get(k).copied();
                    match kw {
                        Some(t) if is_word(text, &t, "DEF") || is_word(text, &t, "DEFFCT") => {
                            let function = is_word(text, &t, "DEFFCT");
                            if let Some(r) = self.routine_header(file, &line, k + 1, function, m.stmts.len()) {
                                if m.routines.is_empty() {
                                    m.name = r.name;
                                }
                                seen_def = true;
                                current = Some(r);
                            }
                        }
                        Some(t) if is_word(text, &t, "DEFDAT") => {
                            self.sink.error(
                                file,
                                &line,
                                t.s,
                                "DEFDAT in a .src file: expected the .dat file's name to end in .dat",
                            );
                        }
                        _ => {
                            self.sink.error(
                                file,
                                &line,
                                t0.s,
                                "expected DEF Name( ) (or DEFFCT): statements belong inside a routine",
                            );
                        }
                    }
                }
                Some(mut r) => {
                    let is_end = if r.function { is_word(text, &t0, "ENDFCT") } else { is_word(text, &t0, "END") };
                    if is_end {
                        if self.toks.len() > 1 {
                            self.sink.error(file, &line, self.toks[1].s, "unexpected text after END");
                        }
                        r.stmts.end = m.stmts.len();
                        r.end_line = Some(line);
                        m.routines.push(r);
                    } else if is_word(text, &t0, "END") || is_word(text, &t0, "ENDFCT") {
                        self.sink.error(
                            file,
                            &line,
                            t0.s,
                            if r.function { "expected ENDFCT to close DEFFCT" } else { "expected END to close DEF" },
                        );
                        current = Some(r);
                    } else {
                        if !r.function {
                            self.statement(file, &line, ilf, &mut m);
                        }
                        current = Some(r);
                    }
                }
            }
        }
        if let Some(mut r) = current {
            let l = r.def_line;
            self.sink.error(file, &l, l.start, format!("routine {} has no END: expected END before the end of the file", r.name));
            r.stmts.end = m.stmts.len();
            m.routines.push(r);
        }
        if !seen_def && !self.sink.stop {
            let l = Line { start: 0, end: text.find('\n').unwrap_or(text.len()), next: 0, no: 1 };
            self.sink.error(file, &l, 0, "no routine in the file: expected DEF Name( ) ... END");
        }
        // unclosed folds: their end is the end of the file
        m
    }

    fn fold_marker(&mut self, file: usize, line: &Line, comment: usize, folds: &mut Vec<Option<u32>>, ilfs: &mut Vec<Ilf>) {
        let text = self.text(file);
        let c = &text[comment + 1..line.end];
        let ct = c.trim_start();
        let word_end = ct.find(|ch: char| !ch.is_ascii_alphabetic()).unwrap_or(ct.len());
        let kind = fold_marker_kind(c);
        if kind == Some(true) {
            let rest_off = comment + 1 + (c.len() - ct.len()) + word_end;
            folds.push(self.ilf_header(file, line, rest_off, ilfs));
        } else if kind == Some(false) {
            match folds.pop() {
                Some(Some(i)) => {
                    if let Some(f) = ilfs.get_mut(i as usize) {
                        f.end = line.next;
                    }
                }
                Some(None) => {}
                None => self.sink.warn(
                    format!("endfold {file}:{}", line.no),
                    file,
                    line,
                    comment,
                    ";ENDFOLD without a matching ;FOLD",
                ),
            }
        }
    }

    /// An inline-form motion fold header: `LIN P1 Vel=2 m/s CPDAT1 ...;%{PE}...,%CMOVE,...,%P 1:LIN, 2:P1, 3:, 5:2, 7:CPDAT1`.
    fn ilf_header(&mut self, file: usize, line: &Line, rest: usize, ilfs: &mut Vec<Ilf>) -> Option<u32> {
        let text = self.text(file);
        let h = &text[rest..line.end];
        let ht = h.trim_start();
        let kw_end = ht.find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_')).unwrap_or(ht.len());
        let kw = &ht[..kw_end];
        let circ = kw.eq_ignore_ascii_case("CIRC");
        let motion = kw.eq_ignore_ascii_case("PTP") || kw.eq_ignore_ascii_case("LIN") || circ;
        if !motion || !contains_ci(h, "%CMOVE") {
            return None;
        }
        let visible_end = h.find(";%").unwrap_or(h.len());
        let mut vel = None;
        let mut vel_value = None;
        if let Some(i) = find_ci(&h[..visible_end], "VEL=") {
            let mut s = i + 4;
            let hb = h.as_bytes();
            while s < visible_end && hb[s] == b' ' {
                s += 1;
            }
            let mut e = s;
            while e < visible_end && (hb[e].is_ascii_digit() || hb[e] == b'.') {
                e += 1;
            }
            if e > s {
                vel = Some((rest + s, rest + e));
                vel_value = h[s..e].parse::<f64>().ok();
            }
        }
        let mut p = None;
        if let (Some(i), Some((vs, ve))) = (find_ci(h, "%P "), vel) {
            let vtext = &text[vs..ve];
            let want = if circ { "6" } else { "5" };
            let mut first_match = None;
            let mut off = i + 3;
            for part in h[i + 3..].split(',') {
                let lead = part.len() - part.trim_start().len();
                let pt = part.trim();
                if let Some((k, v)) = pt.split_once(':') {
                    let v_lead = v.len() - v.trim_start().len();
                    let vt = v.trim();
                    if vt == vtext {
                        let s = rest + off + lead + k.len() + 1 + v_lead;
                        let span = (s, s + vt.len());
                        if k.trim() == want {
                            p = Some(span);
                            break;
                        }
                        first_match.get_or_insert(span);
                    }
                }
                off += part.len() + 1;
            }
            if p.is_none() {
                p = first_match;
            }
        }
        ilfs.push(Ilf { vel, vel_value, p, end: line.next, line: line.no });
        u32::try_from(ilfs.len() - 1).ok()
    }

    fn routine_header(&mut self, file: usize, line: &Line, k: usize, function: bool, first_stmt: usize) -> Option<Routine<'a>> {
        let text = self.text(file);
        let toks = &self.toks;
        // DEFFCT has a return type first
        let k = if function { k + 1 } else { k };
        let Some(name) = toks.get(k).filter(|t| t.t == T::Ident) else {
            let at = toks.get(k).map_or(line.end, |t| t.s);
            self.sink.error(file, line, at, "expected the routine name after DEF");
            return None;
        };
        let Some(open) = toks.get(k + 1).filter(|t| is_punct(t, b'(')) else {
            let at = toks.get(k + 1).map_or(line.end, |t| t.s);
            self.sink.error(file, line, at, "expected '(' after the routine name (DEF Name( ))");
            return None;
        };
        let _ = open;
        let Some(close) = toks.iter().skip(k + 2).position(|t| is_punct(t, b')')).map(|p| p + k + 2) else {
            self.sink.error(file, line, line.end, "expected ')' to close the parameter list");
            return None;
        };
        if let Some(extra) = toks.get(close + 1) {
            self.sink.error(file, line, extra.s, "unexpected text after the parameter list");
        }
        Some(Routine {
            name: &text[name.s..name.e],
            params: close > k + 2,
            function,
            stmts: first_stmt..first_stmt,
            def_line: *line,
            end_line: None,
        })
    }

    fn err(&mut self, file: usize, line: &Line, at: usize, msg: impl Into<String>) {
        self.sink.error(file, line, at, msg);
    }

    /// Parse an aggregate at token `i` into a point; returns (point index, next token).
    fn point_at(&mut self, file: usize, line: &Line, i: usize, want: Want) -> Option<(u32, usize)> {
        let text = self.text(file);
        if !self.geometry && want != Want::Frame {
            // the writer's analysis: only the aggregate's span and kind
            return match lex::skim_aggregate(text, &self.toks, i) {
                Ok((agg, next, axis)) => {
                    let geo = if axis { Geo::Joints(Joints::zeros()) } else { Geo::Pose(Isometry3::identity()) };
                    self.points.push(PointVal::new(geo, None, None, false, file, (agg.s, agg.e), line.no));
                    Some((u32::try_from(self.points.len() - 1).ok()?, next))
                }
                Err((at, msg)) => {
                    self.err(file, line, at, msg);
                    None
                }
            };
        }
        let (agg, next) = match lex::parse_aggregate(text, &self.toks, i, &mut self.items) {
            Ok(x) => x,
            Err((at, msg)) => {
                self.err(file, line, at, msg);
                return None;
            }
        };
        let res = comps_into(text, &self.items, &agg, want, &mut self.comps)
            .and_then(|axis| point_of(&self.comps, axis, file, &agg, line.no));
        match res {
            Ok(p) => {
                self.points.push(p);
                Some((u32::try_from(self.points.len() - 1).ok()?, next))
            }
            Err((at, msg)) => {
                self.err(file, line, at, msg);
                None
            }
        }
    }

    fn statement(&mut self, file: usize, line: &Line, ilf: Option<u32>, m: &mut Module<'a>) {
        let text = self.text(file);
        let t0 = self.toks[0];
        let n = self.toks.len();
        let mut buf = [0u8; 20];
        let kw = match t0.t {
            T::Ident | T::Sys => upper(&text[t0.s..t0.e], &mut buf).unwrap_or(""),
            _ => "",
        };
        match kw {
            "PTP" | "LIN" | "CIRC" => {
                let kind = match kw {
                    "PTP" => MoveKind::Ptp,
                    "LIN" => MoveKind::Lin,
                    _ => MoveKind::Circ,
                };
                if let Some(s) = self.motion(file, line, kind, ilf) {
                    m.stmts.push(s);
                }
                return;
            }
            "PTP_REL" | "LIN_REL" | "CIRC_REL" => {
                return self.err(file, line, t0.s, format!("{kw} is not supported: relative motions need the current position; expected PTP, LIN or CIRC with an absolute target"));
            }
            "SPTP" | "SLIN" | "SCIRC" | "SPL" | "SPLINE" | "ENDSPLINE" | "PTP_SPLINE" | "ENDPTP_SPLINE" | "ASYPTP" => {
                return self.err(file, line, t0.s, format!("{kw} is not supported (spline motions): expected PTP, LIN or CIRC"));
            }
            "IF" | "ELSE" | "ENDIF" | "FOR" | "ENDFOR" | "WHILE" | "ENDWHILE" | "LOOP" | "ENDLOOP" | "REPEAT" | "UNTIL"
            | "SWITCH" | "CASE" | "DEFAULT" | "ENDSWITCH" | "GOTO" | "EXIT" | "RETURN" | "SKIP" | "ENDSKIP" => {
                return self.err(
                    file,
                    line,
                    t0.s,
                    format!("{kw} is not supported: the reader needs a straight sequence of motions (no control flow)"),
                );
            }
            "WAIT" | "HALT" | "CONTINUE" | "INTERRUPT" | "TRIGGER" | "BRAKE" | "RESUME" | "ANIN" | "ANOUT" | "GLOBAL" | "EXT"
            | "EXTFCT" | "EXTP" | "EXTFCTP" | "IMPORT" | "SIGNAL" | "STRUC" | "ENUM" | "CONST" | "DECL" | "INT" | "REAL"
            | "BOOL" | "CHAR" | "FRAME" | "POS" | "E6POS" | "AXIS" | "E6AXIS" | "FDAT" | "LDAT" | "PDAT" | "PULSE" | "MSG_T" => {
                self.src_decl(file, line, kw, m);
                return;
            }
            "$VEL" => {
                // $VEL.CP = v (other components: no effect)
                if n >= 3 && is_punct(&self.toks[1], b'.') && is_word(text, &self.toks[2], "CP") {
                    if let Some(v) = self.assigned_value(file, line, 3) {
                        m.stmts.push(Stmt::VelCp { value: v, line: *line });
                    }
                }
                return;
            }
            "$VEL_AXIS" => {
                if let Some((idx, after)) = self.index_at(file, line, 1) {
                    if (1..=6).contains(&idx) {
                        if let Some(v) = self.assigned_value(file, line, after) {
                            m.stmts.push(Stmt::VelAxis { axis: idx as usize - 1, value: v, line: *line });
                        }
                    }
                }
                return;
            }
            "$BASE" | "$TOOL" => {
                if let Some(sel) = self.frame_sel(file, line, 1, kw == "$BASE") {
                    m.stmts.push(if kw == "$BASE" { Stmt::Base { sel, line: *line } } else { Stmt::Tool { sel, line: *line } });
                }
                return;
            }
            "$IPO_MODE" => {
                if let Some(t) = self.toks.get(2) {
                    if is_word(text, t, "#TCP") {
                        self.err(file, line, t.s, "$IPO_MODE = #TCP (external TCP) is not supported: expected #BASE");
                    }
                }
                return;
            }
            "BASE_DATA" | "TOOL_DATA" => {
                let Some((idx, after)) = self.index_at(file, line, 1) else { return };
                let Some(eq) = self.toks.get(after).filter(|t| is_punct(t, b'=')) else {
                    return self.err(
                        file,
                        line,
                        self.toks.get(after).map_or(line.end, |t| t.s),
                        format!("expected '=' after {kw}[{idx}]"),
                    );
                };
                let _ = eq;
                if self.toks.get(after + 1).is_some_and(|t| t.t == T::Agg) {
                    if let Some((p, next)) = self.point_at(file, line, after + 1, Want::Frame) {
                        self.no_trailing(file, line, next);
                        if kw == "BASE_DATA" {
                            m.stmts.push(Stmt::BaseData { n: idx, point: p, line: *line });
                        }
                    }
                } else if kw == "BASE_DATA" {
                    self.err(
                        file,
                        line,
                        self.toks.get(after + 1).map_or(line.end, |t| t.s),
                        "expected a frame aggregate {X ..,Y ..,Z ..,A ..,B ..,C ..} for BASE_DATA",
                    );
                }
                return;
            }
            _ => {}
        }
        match t0.t {
            T::Sys => {} // other system variables: no effect on the motions
            T::Ident => {
                let t1 = self.toks.get(1).copied();
                match t1 {
                    Some(t) if is_punct(&t, b'(') => self.call(file, line, ilf, m),
                    Some(t) if is_punct(&t, b'=') => self.assignment(file, line, m),
                    Some(t) if is_punct(&t, b'[') => {
                        // NAME[i] = {...}: array element of a point
                        let Some((idx, after)) = self.index_at(file, line, 1) else { return };
                        if self.toks.get(after).is_some_and(|t| is_punct(t, b'='))
                            && self.toks.get(after + 1).is_some_and(|t| t.t == T::Agg)
                        {
                            if let Some((p, next)) = self.point_at(file, line, after + 1, Want::Any) {
                                self.no_trailing(file, line, next);
                                m.stmts.push(Stmt::PointAssign { name: (t0.s, t0.e), index: idx, point: p, line: *line });
                            }
                        }
                    }
                    Some(t) if is_punct(&t, b'.') => {
                        // component assignment: fine unless it changes a point
                        m.stmts.push(Stmt::Touch { name: (t0.s, t0.e), line: *line });
                    }
                    Some(t) if is_punct(&t, b':') => {
                        self.err(
                            file,
                            line,
                            t0.s,
                            "labels (GOTO targets) are not supported: the reader needs a straight sequence of motions",
                        );
                    }
                    _ => self.err(
                        file,
                        line,
                        t0.s,
                        "expected a statement: a motion (PTP, LIN, CIRC), an assignment or a subprogram call",
                    ),
                }
            }
            _ => {
                self.err(file, line, t0.s, "expected a statement: a motion (PTP, LIN, CIRC), an assignment or a subprogram call")
            }
        }
    }

    fn no_trailing(&mut self, file: usize, line: &Line, next: usize) {
        if let Some(t) = self.toks.get(next) {
            let at = t.s;
            self.err(file, line, at, "unexpected text after the statement");
        }
    }

    /// `[n]` at token `i`: (n, index after `]`).
    fn index_at(&mut self, file: usize, line: &Line, i: usize) -> Option<(u32, usize)> {
        let text = self.text(file);
        let toks = &self.toks;
        let ok = toks.get(i).is_some_and(|t| is_punct(t, b'['))
            && toks.get(i + 1).is_some_and(|t| t.t == T::Num)
            && toks.get(i + 2).is_some_and(|t| is_punct(t, b']'));
        if !ok {
            let at = toks.get(i + 1).map_or(line.end, |t| t.s);
            self.err(file, line, at, "expected an index [n] with a whole number n");
            return None;
        }
        let t = toks[i + 1];
        match text[t.s..t.e].parse::<u32>() {
            Ok(v) if v < u32::MAX - 1 => Some((v, i + 3)),
            _ => {
                self.err(file, line, t.s, "expected a whole number index");
                None
            }
        }
    }

    /// `= value` at token `i` where value is a number or a variable name, ending the statement.
    fn assigned_value(&mut self, file: usize, line: &Line, i: usize) -> Option<VExpr> {
        if !self.toks.get(i).is_some_and(|t| is_punct(t, b'=')) {
            let at = self.toks.get(i).map_or(line.end, |t| t.s);
            self.err(file, line, at, "expected '=' and a value");
            return None;
        }
        let v = self.value_at(file, line, i + 1)?;
        Some(v.0).filter(|_| {
            if let Some(t) = self.toks.get(v.1) {
                let at = t.s;
                self.err(file, line, at, "expected a number or a variable name (expressions are not supported)");
                false
            } else {
                true
            }
        })
    }

    fn value_at(&mut self, file: usize, line: &Line, i: usize) -> Option<(VExpr, usize)> {
        let text = self.text(file);
        if let Some((v, s, e, next)) = lex::signed_number(text, &self.toks, i) {
            return Some((VExpr::Num(v, s, e), next));
        }
        match self.toks.get(i) {
            Some(t) if t.t == T::Ident => Some((VExpr::Name(t.s, t.e), i + 1)),
            other => {
                let at = other.map_or(line.end, |t| t.s);
                self.err(file, line, at, "expected a number or a variable name");
                None
            }
        }
    }

    /// `= {frame} | BASE_DATA[n] | TOOL_DATA[n] | $NULLFRAME` at token `i`.
    fn frame_sel(&mut self, file: usize, line: &Line, i: usize, base: bool) -> Option<Sel> {
        let text = self.text(file);
        let what = if base { "$BASE" } else { "$TOOL" };
        if !self.toks.get(i).is_some_and(|t| is_punct(t, b'=')) {
            // e.g. $BASE.X = ...: component assignment
            let at = self.toks.get(i).map_or(line.end, |t| t.s);
            self.err(file, line, at, format!("expected '=' after {what} (assigning components of {what} is not supported)"));
            return None;
        }
        let t = self.toks.get(i + 1).copied();
        let data = if base { "BASE_DATA" } else { "TOOL_DATA" };
        let sel = match t {
            Some(t) if t.t == T::Agg => {
                let (p, next) = self.point_at(file, line, i + 1, Want::Frame)?;
                if let Some(x) = self.toks.get(next) {
                    let at = x.s;
                    self.err(
                        file,
                        line,
                        at,
                        format!("expected the end of the statement: geometric operations on {what} are not supported"),
                    );
                    return None;
                }
                return Some(Sel::Literal(p));
            }
            Some(t) if is_word(text, &t, data) => {
                let (n, next) = self.index_at(file, line, i + 2)?;
                if let Some(x) = self.toks.get(next) {
                    let at = x.s;
                    self.err(
                        file,
                        line,
                        at,
                        format!("expected the end of the statement: geometric operations on {what} are not supported"),
                    );
                    return None;
                }
                Sel::Data(n)
            }
            Some(t) if is_word(text, &t, "$NULLFRAME") || is_word(text, &t, "$WORLD") || is_word(text, &t, "$ROBROOT") => {
                if self.toks.len() > i + 2 {
                    let at = self.toks[i + 2].s;
                    self.err(
                        file,
                        line,
                        at,
                        format!("expected the end of the statement: geometric operations on {what} are not supported"),
                    );
                    return None;
                }
                Sel::Null
            }
            other => {
                let at = other.map_or(line.end, |t| t.s);
                self.err(
                    file,
                    line,
                    at,
                    format!(
                        "expected a frame aggregate {{X ..,Y ..,Z ..,A ..,B ..,C ..}}, {data}[n] or $NULLFRAME after {what} ="
                    ),
                );
                return None;
            }
        };
        Some(sel)
    }

    fn target(&mut self, file: usize, line: &Line, i: usize, want: Want) -> Option<(TExpr, usize)> {
        let text = self.text(file);
        let t = self.toks.get(i).copied();
        let (e, next) = match t {
            Some(t) if t.t == T::Agg => {
                let (p, next) = self.point_at(file, line, i, want)?;
                (TExpr::Inline(p), next)
            }
            Some(t) if t.t == T::Ident => {
                if self.toks.get(i + 1).is_some_and(|x| is_punct(x, b'[')) {
                    let (idx, next) = self.index_at(file, line, i + 1)?;
                    (TExpr::Named { name: (t.s, t.e), index: idx }, next)
                } else {
                    (TExpr::Named { name: (t.s, t.e), index: NO_INDEX }, i + 1)
                }
            }
            other => {
                let at = other.map_or(line.end, |t| t.s);
                let what = other.map_or("", |t| &text[t.s..t.e]);
                self.err(
                    file,
                    line,
                    at,
                    format!(
                        "expected a point name or an aggregate {{X ..,Y ..,Z ..,A ..,B ..,C ..}}{}",
                        if what.starts_with('$') { " (system variables as targets are not supported)" } else { "" }
                    ),
                );
                return None;
            }
        };
        if let Some(x) = self.toks.get(next).filter(|x| is_punct(x, b':')) {
            let at = x.s;
            self.err(
                file,
                line,
                at,
                "geometric operator ':' in a motion target is not supported: expected a point name or an aggregate",
            );
            return None;
        }
        Some((e, next))
    }

    fn motion(&mut self, file: usize, line: &Line, kind: MoveKind, ilf: Option<u32>) -> Option<Stmt> {
        let text = self.text(file);
        let want = if kind == MoveKind::Ptp { Want::Any } else { Want::Pos };
        let (target, mut next) = self.target(file, line, 1, want)?;
        let mut via = None;
        let mut target = target;
        if kind == MoveKind::Circ {
            let aux_start = self.toks.get(1).map_or(line.end, |t| t.s);
            let aux_end = self.toks.get(next.saturating_sub(1)).map_or(line.end, |t| t.e);
            if !self.toks.get(next).is_some_and(|t| is_punct(t, b',')) {
                let at = self.toks.get(next).map_or(line.end, |t| t.s);
                self.err(file, line, at, "expected ',' and the end point: CIRC auxiliary_point, end_point");
                return None;
            }
            let (end, n2) = self.target(file, line, next + 1, want)?;
            via = Some((target, aux_start, aux_end));
            target = end;
            next = n2;
            if let Some(t) = self.toks.get(next).filter(|t| is_punct(t, b',')) {
                let at = self.toks.get(next + 1).map_or(t.s, |x| x.s);
                self.err(file, line, at, "CIRC with a circular angle (CA) is not supported: expected CIRC aux, end");
                return None;
            }
        }
        for t in &self.toks[next..] {
            let w = &text[t.s..t.e];
            let ok = t.t == T::Ident && ["C_PTP", "C_DIS", "C_VEL", "C_ORI"].iter().any(|a| w.eq_ignore_ascii_case(a));
            if !ok {
                self.err(file, line, t.s, "expected an approximation (C_DIS, C_VEL, C_ORI, C_PTP) or the end of the motion");
                return None;
            }
        }
        let first = self.toks[0].s;
        let last = self.toks.last().map_or(line.end, |t| t.e);
        Some(Stmt::Move { kind, target, via, span: (first, last), line: *line, ilf })
    }

    fn call(&mut self, file: usize, line: &Line, ilf: Option<u32>, m: &mut Module<'a>) {
        let text = self.text(file);
        let t0 = self.toks[0];
        let Some(close) = self.toks.iter().rposition(|t| is_punct(t, b')')) else {
            return self.err(file, line, line.end, "expected ')' to close the call");
        };
        if let Some(t) = self.toks.get(close + 1) {
            let at = t.s;
            return self.err(file, line, at, "unexpected text after the call");
        }
        if is_word(text, &t0, "BAS") {
            // BAS(#CMD, value)
            let Some(cmd_t) = self.toks.get(2).filter(|t| t.t == T::Enum).copied() else {
                let at = self.toks.get(2).map_or(line.end, |t| t.s);
                return self.err(
                    file,
                    line,
                    at,
                    "expected a BAS command (#INITMOV, #CP_PARAMS, #PTP_PARAMS, #VEL_CP, #BASE, ...)",
                );
            };
            let mut b = [0u8; 20];
            let cmd = match upper(&text[cmd_t.s..cmd_t.e], &mut b).unwrap_or("") {
                "#INITMOV" => BasCmd::InitMov,
                "#VEL_CP" => BasCmd::VelCp,
                "#VEL_PTP" => BasCmd::VelPtp,
                "#CP_PARAMS" => BasCmd::CpParams,
                "#PTP_PARAMS" => BasCmd::PtpParams,
                "#FRAMES" => BasCmd::Frames,
                "#BASE" => BasCmd::Base,
                "#TOOL" => BasCmd::Tool,
                _ => BasCmd::Other,
            };
            let mut arg = None;
            if self.toks.get(3).is_some_and(|t| is_punct(t, b',')) {
                let Some((v, next)) = self.value_at(file, line, 4) else { return };
                if next != close {
                    let at = self.toks.get(next).map_or(line.end, |t| t.s);
                    return self.err(file, line, at, "expected ')' after the BAS value (expressions are not supported)");
                }
                arg = Some(v);
            } else if close != 3 && cmd != BasCmd::Other {
                let at = self.toks.get(3).map_or(line.end, |t| t.s);
                return self.err(file, line, at, "expected ',' and a value after the BAS command");
            }
            let needs_arg = matches!(
                cmd,
                BasCmd::VelCp | BasCmd::VelPtp | BasCmd::CpParams | BasCmd::PtpParams | BasCmd::Base | BasCmd::Tool
            );
            if needs_arg && arg.is_none() {
                return self.err(file, line, cmd_t.e, "expected ',' and a value after the BAS command");
            }
            if cmd == BasCmd::CpParams {
                if let (Some(i), Some(VExpr::Num(v, s, _))) = (ilf, arg) {
                    if let Some(h) = m.ilf.get(i as usize).and_then(|f| f.vel_value) {
                        if (h - v).abs() > 1e-9 * v.abs().max(1.0) {
                            self.sink.warn(
                                format!("ilf-vel {file}:{s}"),
                                file,
                                line,
                                s,
                                format!("the inline form's header says Vel={h} but BAS sets {v}: the BAS value is used"),
                            );
                        }
                    }
                }
            }
            m.stmts.push(Stmt::Bas { cmd, arg, line: *line, ilf });
            return;
        }
        let args = close > 2;
        m.stmts.push(Stmt::Call { name: (t0.s, t0.e), args, line: *line });
    }

    fn assignment(&mut self, file: usize, line: &Line, m: &mut Module<'a>) {
        let text = self.text(file);
        let t0 = self.toks[0];
        let name = &text[t0.s..t0.e];
        let act = if name.eq_ignore_ascii_case("FDAT_ACT") {
            Some(Act::Fdat)
        } else if name.eq_ignore_ascii_case("LDAT_ACT") {
            Some(Act::Ldat)
        } else if name.eq_ignore_ascii_case("PDAT_ACT") {
            Some(Act::Pdat)
        } else {
            None
        };
        if let Some(which) = act {
            match self.toks.get(2) {
                Some(t) if t.t == T::Ident && self.toks.len() == 3 => {
                    m.stmts.push(Stmt::Act { which, name: (t.s, t.e), line: *line })
                }
                Some(t) if t.t == T::Agg => {
                    let at = t.s;
                    self.err(
                        file,
                        line,
                        at,
                        format!("{name} = {{...}} is not supported: expected the name of a data set declared in the .dat"),
                    );
                }
                other => {
                    let at = other.map_or(line.end, |t| t.s);
                    self.err(file, line, at, format!("expected the name of a data set after {name} ="));
                }
            }
            return;
        }
        if self.toks.get(2).is_some_and(|t| t.t == T::Agg) {
            if let Some((p, next)) = self.point_at(file, line, 2, Want::Any) {
                self.no_trailing(file, line, next);
                m.stmts.push(Stmt::PointAssign { name: (t0.s, t0.e), index: NO_INDEX, point: p, line: *line });
            }
        } else {
            // other assignments (counters, flags, point copies): recorded to check point changes
            m.stmts.push(Stmt::Touch { name: (t0.s, t0.e), line: *line });
        }
    }

    /// Declarations in the .src (`DECL E6POS P1`): names only (values come from the .dat or
    /// assignments); other no-effect statements.
    fn src_decl(&mut self, file: usize, line: &Line, kw: &str, m: &mut Module<'a>) {
        let text = self.text(file);
        let mut i = 0;
        if kw == "DECL" {
            i = 1;
        } else if !matches!(
            kw,
            "INT" | "REAL" | "BOOL" | "CHAR" | "FRAME" | "POS" | "E6POS" | "AXIS" | "E6AXIS" | "FDAT" | "LDAT" | "PDAT"
        ) {
            return;
        }
        let (Some(ty), Some(name)) = (self.toks.get(i).copied(), self.toks.get(i + 1).copied()) else { return };
        if name.t != T::Ident || ty.t != T::Ident {
            return;
        }
        if self.toks.get(i + 2).is_some_and(|t| is_punct(t, b'=')) {
            self.err(
                file,
                line,
                self.toks[i + 2].s,
                "a declaration in a .src cannot have a value: declare the value in the .dat, or assign it in a statement",
            );
            return;
        }
        let kind = decl_kind(&text[ty.s..ty.e]);
        // names separated by commas: DECL E6POS P1, P2
        let mut j = i + 1;
        while let Some(t) = self.toks.get(j).copied() {
            if t.t != T::Ident {
                break;
            }
            let key = Key { name: &text[t.s..t.e], index: NO_INDEX };
            m.decls.entry(key).or_insert(Decl { kind, point: u32::MAX, number: None, fdat: None, file, line: *line });
            j += 1;
            while self.toks.get(j).is_some_and(|t| !is_punct(t, b',')) {
                j += 1;
            }
            j += 1;
        }
    }

    /// Parse a `.dat`. Declarations go to `local` (and `globals` for GLOBAL ones, or all when
    /// `all_global`).
    #[allow(clippy::too_many_arguments)]
    fn parse_dat(
        &mut self,
        file: usize,
        local: &mut DeclMap<'a>,
        globals: &mut DeclMap<'a>,
        all_global: bool,
        entries: &mut Vec<(&'a str, Line)>,
        ext: &mut Vec<Line>,
    ) -> (Option<Line>, Option<Line>) {
        let text = self.text(file);
        let mut defdat: Option<Line> = None;
        let mut enddat: Option<Line> = None;
        for line in lines(text) {
            if self.sink.stop {
                break;
            }
            if let Some(at) = header_line(text, &line) {
                if defdat.is_some() {
                    self.err(file, &line, at, "'&' header lines belong at the top of the file, before DEFDAT");
                }
                continue;
            }
            if self.lex(file, &line).is_none() {
                continue;
            }
            if self.toks.is_empty() {
                continue;
            }
            let t0 = self.toks[0];
            if enddat.is_some() {
                self.err(file, &line, t0.s, "unexpected text after ENDDAT");
                continue;
            }
            if defdat.is_none() {
                if is_word(text, &t0, "DEFDAT") {
                    if !self.toks.get(1).is_some_and(|t| matches!(t.t, T::Ident | T::Sys)) {
                        self.err(
                            file,
                            &line,
                            self.toks.get(1).map_or(line.end, |t| t.s),
                            "expected the module name after DEFDAT",
                        );
                    }
                    defdat = Some(line);
                } else {
                    self.err(file, &line, t0.s, "expected DEFDAT Name at the start of the .dat");
                    defdat = Some(line);
                }
                continue;
            }
            if is_word(text, &t0, "ENDDAT") {
                enddat = Some(line);
                continue;
            }
            if is_word(text, &t0, "EXT")
                || is_word(text, &t0, "EXTFCT")
                || is_word(text, &t0, "EXTP")
                || is_word(text, &t0, "EXTFCTP")
            {
                ext.push(line);
                continue;
            }
            if ["IMPORT", "STRUC", "ENUM", "SIGNAL", "GLOBAL"].iter().any(|w| is_word(text, &t0, w))
                && !self.toks.get(1).is_some_and(|t| is_word(text, t, "DECL"))
            {
                continue;
            }
            self.dat_decl(file, &line, local, globals, all_global, entries);
        }
        if defdat.is_none() && !self.sink.stop {
            let l = Line { start: 0, end: text.find('\n').unwrap_or(text.len()), next: 0, no: 1 };
            self.err(file, &l, 0, "no DEFDAT in the .dat: expected DEFDAT Name ... ENDDAT");
        } else if enddat.is_none() && !self.sink.stop {
            if let Some(l) = defdat {
                self.err(file, &l, l.start, "the .dat has no ENDDAT: expected ENDDAT at its end");
            }
        }
        (defdat, enddat)
    }

    #[allow(clippy::too_many_arguments)]
    fn dat_decl(
        &mut self,
        file: usize,
        line: &Line,
        local: &mut DeclMap<'a>,
        globals: &mut DeclMap<'a>,
        all_global: bool,
        entries: &mut Vec<(&'a str, Line)>,
    ) {
        let text = self.text(file);
        let mut i = 0;
        let mut global = all_global;
        if is_word(text, &self.toks[0], "GLOBAL") {
            global = true;
            i += 1;
        }
        let has_decl = self.toks.get(i).is_some_and(|t| is_word(text, t, "DECL"));
        if has_decl {
            i += 1;
            if self.toks.get(i).is_some_and(|t| is_word(text, t, "GLOBAL")) {
                global = true;
                i += 1;
            }
        }
        if self.toks.get(i).is_some_and(|t| is_word(text, t, "CONST")) {
            i += 1;
        }
        let (Some(a), Some(b)) = (self.toks.get(i).copied(), self.toks.get(i + 1).copied()) else {
            let at = self.toks.get(i).map_or(line.end, |t| t.s);
            return self.err(file, line, at, "expected a declaration: DECL TYPE Name = value");
        };
        // NAME[i] = value (array element) vs TYPE NAME ...
        let (ty, name, mut j, index) = if !has_decl && a.t == T::Ident && is_punct(&b, b'[') {
            let Some((idx, after)) = self.index_at(file, line, i + 1) else { return };
            let kind = local
                .get(&Key { name: &text[a.s..a.e], index: NO_INDEX })
                .or_else(|| globals.get(&Key { name: &text[a.s..a.e], index: NO_INDEX }))
                .map_or(DeclKind::Other, |d| d.kind);
            (kind, a, after, idx)
        } else {
            if a.t != T::Ident || b.t != T::Ident {
                return self.err(file, line, a.s, "expected a declaration: DECL TYPE Name = value");
            }
            let kind = decl_kind(&text[a.s..a.e]);
            if !has_decl && kind == DeclKind::Other {
                return self.err(file, line, a.s, "expected a declaration: DECL TYPE Name = value");
            }
            let mut j = i + 2;
            if self.toks.get(j).is_some_and(|t| is_punct(t, b'[')) {
                // array declaration: DECL E6POS P[10] (elements assigned on their own lines)
                while self.toks.get(j).is_some_and(|t| !is_punct(t, b']')) {
                    j += 1;
                }
                j += 1;
            }
            (kind, b, j, NO_INDEX)
        };
        let name_str = &text[name.s..name.e];
        let mut d = Decl { kind: ty, point: u32::MAX, number: None, fdat: None, file, line: *line };
        if self.toks.get(j).is_some_and(|t| is_punct(t, b'=')) {
            j += 1;
            match ty {
                DeclKind::Pos | DeclKind::Axis => {
                    let want = if ty == DeclKind::Pos { Want::Pos } else { Want::Axis };
                    if !self.toks.get(j).is_some_and(|t| t.t == T::Agg) {
                        let at = self.toks.get(j).map_or(line.end, |t| t.s);
                        return self.err(file, line, at, "expected an aggregate {...} as the point's value");
                    }
                    let Some((p, next)) = self.point_at(file, line, j, want) else { return };
                    self.no_trailing(file, line, next);
                    d.point = p;
                }
                DeclKind::Fdat | DeclKind::Ldat | DeclKind::Pdat | DeclKind::Other
                    if self.toks.get(j).is_some_and(|t| t.t == T::Agg) =>
                {
                    let (_, next) = match lex::parse_aggregate(text, &self.toks, j, &mut self.items) {
                        Ok(x) => x,
                        Err((at, msg)) => return self.err(file, line, at, msg),
                    };
                    self.no_trailing(file, line, next);
                    if ty == DeclKind::Fdat {
                        let mut tool = 0u32;
                        let mut base = 0u32;
                        let mut ext_tcp = false;
                        for it in &self.items {
                            let n = &text[it.name.0..it.name.1];
                            let num = |v: &Val| match *v {
                                Val::Num(x, _, _) if x >= 0.0 && x.fract() == 0.0 && x < 1e6 => Some(x as u32),
                                _ => None,
                            };
                            if n.eq_ignore_ascii_case("TOOL_NO") {
                                match num(&it.val) {
                                    Some(v) => tool = v,
                                    None => return self.err(file, line, it.name.0, "expected a whole number after TOOL_NO"),
                                }
                            } else if n.eq_ignore_ascii_case("BASE_NO") {
                                match num(&it.val) {
                                    Some(v) => base = v,
                                    None => return self.err(file, line, it.name.0, "expected a whole number after BASE_NO"),
                                }
                            } else if n.eq_ignore_ascii_case("IPO_FRAME") {
                                if let Val::Word(s, e) = it.val {
                                    ext_tcp = text[s..e].eq_ignore_ascii_case("#TCP");
                                }
                            }
                        }
                        d.fdat = Some((tool, base, ext_tcp));
                    }
                }
                DeclKind::Number => {
                    if let Some((v, _, _, next)) = lex::signed_number(text, &self.toks, j) {
                        self.no_trailing(file, line, next);
                        d.number = Some(v);
                    }
                }
                _ => {}
            }
        }
        let key = Key { name: name_str, index };
        entries.push((name_str, *line));
        if local.insert(key, d).is_some() && index == NO_INDEX {
            self.err(file, line, name.s, format!("{name_str} is declared twice in this .dat"));
        }
        if global {
            globals.insert(key, d);
        }
    }
}

/// A comment's text after `;`: `Some(true)` for `FOLD ...`, `Some(false)` for `ENDFOLD ...`.
pub(crate) fn fold_marker_kind(comment: &str) -> Option<bool> {
    let ct = comment.trim_start();
    let word_end = ct.find(|ch: char| !ch.is_ascii_alphabetic()).unwrap_or(ct.len());
    let word = &ct[..word_end];
    if word.eq_ignore_ascii_case("FOLD") {
        Some(true)
    } else if word.eq_ignore_ascii_case("ENDFOLD") {
        Some(false)
    } else {
        None
    }
}

/// `&ACCESS`, `&REL`, `&PARAM`, `&COMMENT` lines: the offset of the `&`.
pub(crate) fn header_line(text: &str, line: &Line) -> Option<usize> {
    let l = &text[line.start..line.end];
    let t = l.trim_start_matches('\u{feff}').trim_start();
    t.starts_with('&').then(|| line.end - t.len())
}

fn decl_kind(ty: &str) -> DeclKind {
    let mut b = [0u8; 20];
    match upper(ty, &mut b).unwrap_or("") {
        "E6POS" | "POS" | "FRAME" => DeclKind::Pos,
        "E6AXIS" | "AXIS" => DeclKind::Axis,
        "FDAT" => DeclKind::Fdat,
        "LDAT" => DeclKind::Ldat,
        "PDAT" => DeclKind::Pdat,
        "REAL" | "INT" => DeclKind::Number,
        _ => DeclKind::Other,
    }
}

fn find_ci(h: &str, needle: &str) -> Option<usize> {
    let hb = h.as_bytes();
    let nb = needle.as_bytes();
    if nb.is_empty() || hb.len() < nb.len() {
        return None;
    }
    (0..=hb.len() - nb.len()).find(|&i| hb[i..i + nb.len()].eq_ignore_ascii_case(nb))
}

fn contains_ci(h: &str, needle: &str) -> bool {
    find_ci(h, needle).is_some()
}

// ---------------------------------------------------------------------------------------------
// Execution
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum BaseState {
    Unknown,
    Null,
    /// A frame the program defines: index into `frames`.
    Defined(usize),
    /// A numbered controller frame not defined by the program (with its selecting statement).
    Data(u32, Option<usize>),
}

#[derive(Debug, Clone)]
struct State {
    vel_cp: Option<(f64, usize)>,
    vel_axis: [Option<(f64, SourceSpan)>; 6],
    base: BaseState,
    tool: Option<FrameId>,
    fdat: Option<Decl>,
}

struct Exec<'p, 'a, 's> {
    files: &'a [SourceFile],
    parsed: &'p Parsed<'a>,
    sink: &'s mut Sink<'a>,
    out: Analysis,
    st: State,
    depth: usize,
    executed: usize,
    counts: Vec<Vec<u32>>,
    /// Per module and statement: site index, frame index (literal $BASE / BASE_DATA).
    site_of: HashMap<(usize, usize), usize, FnvBuild>,
    frame_of: HashMap<(usize, usize), usize, FnvBuild>,
    tool_name_of: HashMap<(usize, usize), String, FnvBuild>,
    select_of: HashMap<(usize, usize), usize, FnvBuild>,
    base_data: HashMap<u32, usize, FnvBuild>,
    /// Runtime point values: (declaring scope, key) -> point index.
    overrides: HashMap<(usize, Key<'a>), u32, FnvBuild>,
    base_literal_count: usize,
    tool_literal_count: usize,
    too_many: bool,
    mode: Mode,
    n_motions: usize,
    /// Cap on executed statements: [`MAX_CALLS_PER_STATEMENT`] per written statement, at most
    /// [`MAX_EXECUTED_STATEMENTS`].
    max_executed: usize,
}

/// How often a written statement may run on average (subprograms called repeatedly).
const MAX_CALLS_PER_STATEMENT: usize = 100;

/// What [`analyze`] builds: the common motion model ([`Analysis::motions`]) or the writer's
/// tables ([`Analysis::extra`], [`Analysis::events`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Mode {
    Model,
    Writer,
}

/// Read and execute the program: the main routine is the first routine of the first file.
pub(crate) fn analyze<'a>(files: &'a [SourceFile], sink: &mut Sink<'a>, mode: Mode) -> (Analysis, Parsed<'a>) {
    let parsed = parse_modules(files, sink, mode == Mode::Model);
    let mut ex = Exec {
        files,
        parsed: &parsed,
        sink,
        out: Analysis::default(),
        st: State { vel_cp: None, vel_axis: [None; 6], base: BaseState::Unknown, tool: None, fdat: None },
        depth: 0,
        executed: 0,
        counts: parsed.modules.iter().map(|m| vec![0u32; m.stmts.len()]).collect(),
        site_of: HashMap::default(),
        frame_of: HashMap::default(),
        tool_name_of: HashMap::default(),
        select_of: HashMap::default(),
        base_data: HashMap::default(),
        overrides: HashMap::default(),
        base_literal_count: 0,
        tool_literal_count: 0,
        too_many: false,
        mode,
        n_motions: 0,
        max_executed: parsed
            .modules
            .iter()
            .map(|m| m.stmts.len())
            .sum::<usize>()
            .saturating_mul(MAX_CALLS_PER_STATEMENT)
            .saturating_add(10_000)
            .min(MAX_EXECUTED_STATEMENTS),
    };
    let main = parsed.modules.first().filter(|m| m.src == 0 && !m.routines.is_empty());
    let moves = parsed.modules.iter().flat_map(|m| &m.stmts).filter(|s| matches!(s, Stmt::Move { .. })).count();
    match mode {
        Mode::Model => ex.out.motions.reserve(moves.min(MAX_MOTIONS)),
        Mode::Writer => {
            ex.out.extra.reserve(moves.min(MAX_MOTIONS));
            ex.out.events.reserve(moves.min(MAX_MOTIONS));
        }
    }
    if main.is_some() && !ex.sink.stop {
        ex.run(0, 0);
    }
    let mut out = ex.out;
    let counts = ex.counts;
    for x in &mut out.extra {
        x.multi = counts.get(x.module as usize).and_then(|c| c.get(x.stmt as usize)).is_some_and(|&n| n > 1);
    }
    (out, parsed)
}

impl<'p, 'a> Exec<'p, 'a, '_> {
    fn text(&self, file: usize) -> &'a str {
        self.files.get(file).map_or("", |f| f.text.as_str())
    }

    fn span(&self, file: usize, s: usize, e: usize, line: usize) -> SourceSpan {
        SourceSpan { file, start: s, end: e, line }
    }

    fn lookup(&self, m: usize, key: &Key<'a>) -> Option<(usize, Decl)> {
        let module = self.parsed.modules.get(m)?;
        if let Some(d) = module.decls.get(key) {
            return Some((m, *d));
        }
        self.parsed.globals.get(key).map(|d| (usize::MAX, *d))
    }

    fn run(&mut self, m: usize, r: usize) {
        let parsed = self.parsed;
        let Some(module) = parsed.modules.get(m) else { return };
        let Some(routine) = module.routines.get(r) else { return };
        let range = routine.stmts.clone();
        for si in range {
            if self.sink.stop || self.too_many {
                return;
            }
            self.executed += 1;
            if self.executed > self.max_executed {
                let l = routine.def_line;
                let max = self.max_executed;
                self.sink.error(
                    module.src,
                    &l,
                    l.start,
                    format!("more than {max} statements executed (subprograms called too often): the program is too large"),
                );
                self.too_many = true;
                return;
            }
            if let Some(c) = self.counts.get_mut(m).and_then(|c| c.get_mut(si)) {
                *c += 1;
            }
            let Some(stmt) = module.stmts.get(si) else { return };
            self.exec(m, si, stmt);
        }
    }

    fn value(&mut self, m: usize, file: usize, line: &Line, v: &VExpr) -> Option<(f64, usize, usize)> {
        match *v {
            VExpr::Num(x, s, e) => Some((x, s, e)),
            VExpr::Name(s, e) => {
                let text = self.text(file);
                let key = Key { name: &text[s..e], index: NO_INDEX };
                match self.lookup(m, &key) {
                    Some((_, d)) if d.number.is_some() => d.number.map(|x| (x, s, e)),
                    _ => {
                        self.sink.error(
                            file,
                            line,
                            s,
                            format!("{} is not a REAL/INT declared with a value in the .dat: expected a number", &text[s..e]),
                        );
                        None
                    }
                }
            }
        }
    }

    fn indent(&self, file: usize, line: &Line) -> (usize, usize) {
        let text = self.text(file);
        let l = &text[line.start..line.end];
        let n = l.len() - l.trim_start().len();
        (line.start, line.start + n)
    }

    fn set_vel_cp(&mut self, m: usize, si: usize, file: usize, line: &Line, v: &VExpr, ilf: Option<u32>) {
        let Some((x, s, e)) = self.value(m, file, line, v) else { return };
        if !(x > 0.0 && x.is_finite()) {
            return self.sink.error(file, line, s, "expected a positive TCP velocity in m/s");
        }
        let idx = match self.site_of.get(&(m, si)) {
            Some(&i) => i,
            None => {
                let meta = ilf.and_then(|i| self.parsed.modules.get(m).and_then(|md| md.ilf.get(i as usize))).map(|f| {
                    (f.vel.map(|(a, b)| self.span(file, a, b, f.line)), f.p.map(|(a, b)| self.span(file, a, b, f.line)))
                });
                let (is, ie) = self.indent(file, line);
                self.out.sites.push(VelSite {
                    span: self.span(file, s, e, line.no),
                    value: x,
                    ilf: meta,
                    ilf_motion: None,
                    executed: 0,
                    indent: self.span(file, is, ie, line.no),
                    fold: ilf.map(|f| (m, f)),
                });
                let i = self.out.sites.len() - 1;
                self.site_of.insert((m, si), i);
                i
            }
        };
        if let Some(site) = self.out.sites.get_mut(idx) {
            site.executed += 1;
        }
        if self.mode == Mode::Writer {
            self.out.events.push(Event::Site(idx));
        }
        self.st.vel_cp = Some((x, idx));
    }

    fn set_vel_ptp(&mut self, m: usize, file: usize, line: &Line, axis: Option<usize>, v: &VExpr) {
        let Some((x, s, e)) = self.value(m, file, line, v) else { return };
        if !(x > 0.0 && x <= 100.0) {
            return self.sink.error(file, line, s, "expected a PTP velocity in percent (0 < v <= 100)");
        }
        let span = self.span(file, s, e, line.no);
        match axis {
            Some(a) => {
                if let Some(slot) = self.st.vel_axis.get_mut(a) {
                    *slot = Some((x, span));
                }
            }
            None => self.st.vel_axis = [Some((x, span)); 6],
        }
    }

    fn select_stmt(&mut self, m: usize, si: usize, file: usize, line: &Line) -> usize {
        if let Some(&i) = self.select_of.get(&(m, si)) {
            return i;
        }
        let indent = self.indent(file, line);
        self.out.base_selects.push(BaseSelect { file, after: line.next, line: line.no, indent });
        let i = self.out.base_selects.len() - 1;
        self.select_of.insert((m, si), i);
        i
    }

    fn base_number(&mut self, m: usize, si: usize, file: usize, line: &Line, n: u32) {
        self.st.base = if n == 0 {
            BaseState::Null
        } else if let Some(&f) = self.base_data.get(&n) {
            BaseState::Defined(f)
        } else {
            let sel = self.select_stmt(m, si, file, line);
            BaseState::Data(n, Some(sel))
        };
    }

    fn frames_from_fdat(&mut self, m: usize, si: usize, file: usize, line: &Line) {
        let Some(d) = self.st.fdat else {
            return self.sink.error(
                file,
                line,
                line.start,
                "BAS needs FDAT_ACT (the frame data of the motion) set before it: expected FDAT_ACT = Fname",
            );
        };
        let Some((tool, base, ext)) = d.fdat else {
            return self.sink.error(
                file,
                line,
                line.start,
                "the FDAT_ACT data set has no value in the .dat: expected DECL FDAT F..={TOOL_NO n,BASE_NO n,IPO_FRAME #BASE}",
            );
        };
        if ext {
            return self.sink.error(
                file,
                line,
                line.start,
                "IPO_FRAME #TCP (external TCP) is not supported: expected IPO_FRAME #BASE",
            );
        }
        self.st.tool = Some(FrameId::Number(tool));
        self.base_number(m, si, file, line, base);
    }

    fn exec(&mut self, m: usize, si: usize, stmt: &'p Stmt) {
        let file = self.parsed.modules.get(m).map_or(0, |md| md.src);
        match *stmt {
            Stmt::VelCp { value, line } => self.set_vel_cp(m, si, file, &line, &value, None),
            Stmt::VelAxis { axis, value, line } => self.set_vel_ptp(m, file, &line, Some(axis), &value),
            Stmt::Bas { cmd, arg, line, ilf } => match (cmd, arg) {
                (BasCmd::InitMov, _) => {
                    self.st.vel_cp = None;
                    self.st.vel_axis = [None; 6];
                }
                (BasCmd::VelCp, Some(v)) => self.set_vel_cp(m, si, file, &line, &v, ilf),
                (BasCmd::CpParams, Some(v)) => {
                    self.frames_from_fdat(m, si, file, &line);
                    self.set_vel_cp(m, si, file, &line, &v, ilf);
                }
                (BasCmd::VelPtp, Some(v)) => self.set_vel_ptp(m, file, &line, None, &v),
                (BasCmd::PtpParams, Some(v)) => {
                    self.frames_from_fdat(m, si, file, &line);
                    self.set_vel_ptp(m, file, &line, None, &v);
                }
                (BasCmd::Frames, _) => self.frames_from_fdat(m, si, file, &line),
                (BasCmd::Base | BasCmd::Tool, Some(v)) => {
                    let Some((x, s, _)) = self.value(m, file, &line, &v) else { return };
                    if !(x >= 0.0 && x.fract() == 0.0 && x < 1e6) {
                        return self.sink.error(file, &line, s, "expected a frame number 0, 1, 2, ...");
                    }
                    let n = x as u32;
                    if cmd == BasCmd::Base {
                        self.base_number(m, si, file, &line, n);
                    } else {
                        self.st.tool = Some(FrameId::Number(n));
                    }
                }
                _ => {}
            },
            Stmt::Base { sel, line } => match sel {
                Sel::Null => self.st.base = BaseState::Null,
                Sel::Data(n) => self.base_number(m, si, file, &line, n),
                Sel::Literal(p) => {
                    let idx = match self.frame_of.get(&(m, si)) {
                        Some(&i) => i,
                        None => {
                            let Some(pv) = self.parsed.points.get(p as usize).copied() else { return };
                            let Geo::Pose(pose) = pv.geo else { return };
                            self.base_literal_count += 1;
                            let name = if self.base_literal_count == 1 {
                                "$BASE".to_owned()
                            } else {
                                format!("$BASE#{}", self.base_literal_count)
                            };
                            let span = self.span(file, pv.agg().0, pv.agg().1, line.no);
                            self.out.frames.push(FrameDefinition { id: FrameId::Name(name), pose, span });
                            self.out.base_literals.push(span);
                            let i = self.out.frames.len() - 1;
                            self.frame_of.insert((m, si), i);
                            i
                        }
                    };
                    self.st.base = BaseState::Defined(idx);
                }
            },
            Stmt::Tool { sel, line: _ } => {
                self.st.tool = Some(match sel {
                    Sel::Null => FrameId::Number(0),
                    Sel::Data(n) => FrameId::Number(n),
                    Sel::Literal(_) => {
                        let name = match self.tool_name_of.get(&(m, si)) {
                            Some(n) => n.clone(),
                            None => {
                                self.tool_literal_count += 1;
                                let n = if self.tool_literal_count == 1 {
                                    "$TOOL".to_owned()
                                } else {
                                    format!("$TOOL#{}", self.tool_literal_count)
                                };
                                self.tool_name_of.insert((m, si), n.clone());
                                n
                            }
                        };
                        FrameId::Name(name)
                    }
                });
            }
            Stmt::BaseData { n, point, line } => {
                if self.frame_of.contains_key(&(m, si)) {
                    return;
                }
                if self.base_data.contains_key(&n) {
                    return self.sink.error(
                        file,
                        &line,
                        line.start,
                        format!(
                            "BASE_DATA[{n}] is assigned a second time: assigning a base frame more than once is not supported"
                        ),
                    );
                }
                let Some(pv) = self.parsed.points.get(point as usize).copied() else { return };
                let Geo::Pose(pose) = pv.geo else { return };
                let span = self.span(file, pv.agg().0, pv.agg().1, line.no);
                self.out.frames.push(FrameDefinition { id: FrameId::Number(n), pose, span });
                self.out.base_literals.push(span);
                let i = self.out.frames.len() - 1;
                self.frame_of.insert((m, si), i);
                self.base_data.insert(n, i);
            }
            Stmt::Act { which, name, line } => {
                let text = self.text(file);
                let key = Key { name: &text[name.0..name.1], index: NO_INDEX };
                let want = match which {
                    Act::Fdat => DeclKind::Fdat,
                    Act::Ldat => DeclKind::Ldat,
                    Act::Pdat => DeclKind::Pdat,
                };
                match self.lookup(m, &key) {
                    Some((_, d)) if d.kind == want => {
                        if which == Act::Fdat {
                            self.st.fdat = Some(d);
                        }
                    }
                    Some(_) => self.sink.error(file, &line, name.0, format!("{} is not declared as {:?}DAT: expected a {} data set", key.name, which, match which {
                        Act::Fdat => "FDAT",
                        Act::Ldat => "LDAT",
                        Act::Pdat => "PDAT",
                    })),
                    None => self.sink.error(file, &line, name.0, format!("{} is not declared in the .dat (global data sets come from the $config.dat in the program's folder, or the one --config-dat or the job's [program] krl_config_dat names)", key.name)),
                }
            }
            Stmt::PointAssign { name, index, point, line } => {
                let text = self.text(file);
                let key = Key { name: &text[name.0..name.1], index };
                let decl = self.lookup(m, &key).or_else(|| self.lookup(m, &Key { name: key.name, index: NO_INDEX }));
                let Some((scope, d)) = decl else {
                    return self.sink.error(
                        file,
                        &line,
                        name.0,
                        format!("{} is not declared: expected a point declared in the .dat or the .src", key.name),
                    );
                };
                if !matches!(d.kind, DeclKind::Pos | DeclKind::Axis) {
                    return self.sink.error(
                        file,
                        &line,
                        name.0,
                        format!("{} is not a point (E6POS, POS, FRAME, E6AXIS or AXIS)", key.name),
                    );
                }
                let fits = match self.parsed.points.get(point as usize).map(|p| p.geo) {
                    Some(Geo::Pose(_)) => d.kind == DeclKind::Pos,
                    Some(Geo::Joints(_)) => d.kind == DeclKind::Axis,
                    None => false,
                };
                if !fits {
                    return self.sink.error(
                        file,
                        &line,
                        name.0,
                        format!("the aggregate does not match the type of {}", key.name),
                    );
                }
                self.overrides.insert((scope, key), point);
            }
            Stmt::Touch { name, line } => {
                let text = self.text(file);
                let key = Key { name: &text[name.0..name.1], index: NO_INDEX };
                if let Some((_, d)) = self.lookup(m, &key) {
                    if matches!(d.kind, DeclKind::Pos | DeclKind::Axis) {
                        self.sink.error(file, &line, name.0, format!("{} is a point: changing it other than by assigning a full aggregate {{X ..,Y ..,...}} is not supported", key.name));
                    }
                }
            }
            Stmt::Call { name, args, line } => self.call(m, file, &line, name, args),
            Stmt::Move { kind, target, via, span, line, ilf } => self.motion(m, si, file, kind, target, via, span, &line, ilf),
        }
    }

    fn call(&mut self, m: usize, file: usize, line: &Line, name: (usize, usize), args: bool) {
        let text = self.text(file);
        let n = &text[name.0..name.1];
        let modules = &self.parsed.modules;
        let local = modules.get(m).and_then(|md| md.routines.iter().position(|r| r.name.eq_ignore_ascii_case(n) && !r.function));
        let target = match local {
            Some(r) => Some((m, r)),
            None => modules.iter().position(|md| md.name.eq_ignore_ascii_case(n)).map(|mi| (mi, 0)),
        };
        let Some((tm, tr)) = target else {
            if !["SET_CD_PARAMS", "PULSE"].iter().any(|b| n.eq_ignore_ascii_case(b)) {
                self.sink.warn(
                    format!("call {}", n.to_ascii_uppercase()),
                    file,
                    line,
                    name.0,
                    format!("subprogram {n} is not part of the given files: motions in it are not read, and $VEL.CP, $BASE and $TOOL are taken as unchanged by it"),
                );
            }
            return;
        };
        let params = modules.get(tm).and_then(|md| md.routines.get(tr)).is_some_and(|r| r.params);
        if params || args {
            return self.sink.error(
                file,
                line,
                name.0,
                format!("calling {n} with parameters is not supported: expected a subprogram without parameters ( )"),
            );
        }
        if self.depth >= MAX_CALL_DEPTH {
            return self.sink.error(
                file,
                line,
                name.0,
                format!("subprogram calls nested deeper than {MAX_CALL_DEPTH} (recursion?)"),
            );
        }
        self.depth += 1;
        self.run(tm, tr);
        self.depth -= 1;
    }

    fn resolve(&mut self, m: usize, file: usize, line: &Line, t: &TExpr) -> Option<&'p PointVal> {
        let text = self.text(file);
        let parsed = self.parsed;
        match *t {
            TExpr::Inline(p) => parsed.points.get(p as usize),
            TExpr::Named { name, index } => {
                let key = Key { name: &text[name.0..name.1], index };
                let Some((scope, d)) = self.lookup(m, &key) else {
                    let what = if index == NO_INDEX { key.name.to_owned() } else { format!("{}[{index}]", key.name) };
                    self.sink.error(file, line, name.0, format!("point {what} is not declared with a value in the .dat (global points come from the $config.dat in the program's folder, or the one --config-dat or the job's [program] krl_config_dat names)"));
                    return None;
                };
                if !matches!(d.kind, DeclKind::Pos | DeclKind::Axis) {
                    self.sink.error(
                        file,
                        line,
                        name.0,
                        format!("{} is not a point (E6POS, POS, FRAME, E6AXIS or AXIS)", key.name),
                    );
                    return None;
                }
                let p = self.overrides.get(&(scope, key)).copied().unwrap_or(d.point);
                if p == u32::MAX {
                    self.sink.error(
                        file,
                        line,
                        name.0,
                        format!(
                            "point {} has no value: expected DECL E6POS {}={{X ..,Y ..,...}} in the .dat",
                            key.name, key.name
                        ),
                    );
                    return None;
                }
                parsed.points.get(p as usize)
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn motion(
        &mut self,
        m: usize,
        si: usize,
        file: usize,
        kind: MoveKind,
        target: TExpr,
        via: Option<(TExpr, usize, usize)>,
        span: (usize, usize),
        line: &Line,
        ilf: Option<u32>,
    ) {
        if self.n_motions >= MAX_MOTIONS {
            if !self.too_many {
                self.sink.error(file, line, span.0, format!("more than {MAX_MOTIONS} motions: the program is too large"));
            }
            self.too_many = true;
            return;
        }
        let Some(end) = self.resolve(m, file, line, &target) else { return };
        let via_pt = match via {
            Some((v, _, _)) => {
                let Some(p) = self.resolve(m, file, line, &v) else { return };
                Some(p)
            }
            None => None,
        };
        let kw = match kind {
            MoveKind::Ptp => "PTP",
            MoveKind::Lin => "LIN",
            MoveKind::Circ => "CIRC",
        };
        if kind != MoveKind::Ptp {
            let bad = matches!(end.geo, Geo::Joints(_)) || via_pt.is_some_and(|p| matches!(p.geo, Geo::Joints(_)));
            if bad {
                return self.sink.error(
                    file,
                    line,
                    span.0,
                    format!("{kw} needs Cartesian points (E6POS, POS, FRAME): an axis position is only allowed with PTP"),
                );
            }
        }
        if end.ext_nonzero || via_pt.is_some_and(|p| p.ext_nonzero) {
            self.sink.warn(
                "ext-axes".into(),
                file,
                line,
                span.0,
                "external axes E1..E6 are kept in the program but not modelled (the motion model has the robot's six axes only)",
            );
        }
        let cartesian = matches!(end.geo, Geo::Pose(_));
        let model = self.mode == Mode::Model;
        let (frame, base_select) = match self.st.base {
            BaseState::Unknown => {
                if cartesian && model {
                    self.sink.warn("no-base".into(), file, line, span.0, "no $BASE set before this Cartesian motion: the robot base ($NULLFRAME) is assumed; set $BASE, BAS(#BASE, n) or use an inline form with a base");
                }
                (FrameId::Base, None)
            }
            BaseState::Null => (FrameId::Base, None),
            BaseState::Defined(i) if model => (self.out.frames.get(i).map_or(FrameId::Base, |f| f.id.clone()), None),
            BaseState::Defined(_) => (FrameId::Base, None),
            BaseState::Data(n, sel) => (FrameId::Number(n), sel),
        };
        let (feed, feed_span, site) = if kind == MoveKind::Ptp {
            let all: Option<Vec<(f64, SourceSpan)>> = self.st.vel_axis.iter().copied().collect();
            match all {
                Some(v) => {
                    let (mut min, mut sp) = (f64::INFINITY, None);
                    let mut latest: Option<SourceSpan> = None;
                    for (x, s) in &v {
                        if *x < min {
                            min = *x;
                            sp = Some(*s);
                        }
                        if latest.is_none_or(|l| (s.file, s.start) > (l.file, l.start)) {
                            latest = Some(*s);
                        }
                    }
                    if v.iter().any(|(x, _)| (*x - min).abs() > 1e-12) {
                        self.sink.warn("ptp-axes".into(), file, line, span.0, "the axes have different PTP velocities ($VEL_AXIS): the smallest is used as the joint speed fraction");
                    }
                    (Feed::JointFraction(min / 100.0), sp.or(latest), None)
                }
                None => {
                    self.sink.warn("no-ptp-vel".into(), file, line, span.0, "no PTP velocity set before this PTP motion ($VEL_AXIS[n], BAS(#VEL_PTP, v) or an inline form): 100 % is assumed");
                    (Feed::JointFraction(1.0), None, None)
                }
            }
        } else {
            match self.st.vel_cp {
                Some((v, site)) => (Feed::Tcp(v), self.out.sites.get(site).map(|s| s.span), Some(site)),
                None => {
                    return self.sink.error(
                        file,
                        line,
                        span.0,
                        format!("no TCP velocity in force for this {kw}: expected $VEL.CP = <m/s> (or BAS(#VEL_CP, v), or an inline form) before it"),
                    );
                }
            }
        };
        let index = self.n_motions;
        self.n_motions += 1;
        if let (Some(s), Some(f)) = (site, ilf) {
            if let Some(site) = self.out.sites.get_mut(s) {
                // the site is this form's own BAS call
                if site.fold == Some((m, f)) && site.ilf_motion.is_none() {
                    site.ilf_motion = Some(index);
                }
            }
        }
        if model {
            let target_t = target_of(self.text(end.file()), end);
            let interpolation = match kind {
                MoveKind::Ptp => Interpolation::Joint,
                MoveKind::Lin => Interpolation::Linear,
                MoveKind::Circ => {
                    let v = via_pt.map_or_else(|| target_t.clone(), |p| target_of(self.text(p.file()), p));
                    Interpolation::Circular { via: Box::new(v) }
                }
            };
            let motion = Motion {
                interpolation,
                target: target_t,
                feed,
                frame,
                tool: self.st.tool.clone(),
                statement: self.span(file, span.0, span.1, line.no),
                feed_span,
                target_span: Some(self.span(end.file(), end.agg().0, end.agg().1, end.line())),
            };
            self.out.motions.push(motion);
            return;
        }
        let _ = (frame, feed, feed_span);
        let after = ilf
            .and_then(|f| self.parsed.modules.get(m).and_then(|md| md.ilf.get(f as usize)))
            .map_or(line.next, |f| f.end.max(line.next));
        let (is, ie) = self.indent(file, line);
        let circ = match (via_pt, via) {
            (Some(p), Some((_, s, e))) => {
                Some(Box::new((self.span(p.file(), p.agg().0, p.agg().1, p.line()), self.span(file, s, e, line.no))))
            }
            _ => None,
        };
        let extra = MotionExtra {
            kind,
            ilf: ilf.is_some(),
            multi: false,
            module: compact(Some(m)),
            stmt: compact(Some(si)),
            site: compact(site),
            base_select: compact(base_select),
            indent_len: u32::try_from(ie - is).unwrap_or(0),
            statement: self.span(file, span.0, span.1, line.no),
            line_start: line.start,
            after,
            target_agg: self.span(end.file(), end.agg().0, end.agg().1, end.line()),
            circ,
        };
        if kind != MoveKind::Ptp {
            self.out.events.push(Event::Cp(index));
        }
        self.out.extra.push(extra);
    }
}

/// The common-model target of a point.
fn target_of(text: &str, p: &PointVal) -> Target {
    match p.geo {
        Geo::Joints(q) => Target::Joints(q),
        Geo::Pose(pose) => {
            let configuration = if p.s.is_some() || p.t.is_some() {
                let (ps, pt) = (p.s(), p.t());
                let mut raw = String::new();
                if let Some((_, s, e)) = ps {
                    raw.push_str("S ");
                    raw.push_str(text.get(s..e).unwrap_or(""));
                }
                if let Some((_, s, e)) = pt {
                    if !raw.is_empty() {
                        raw.push(',');
                    }
                    raw.push_str("T ");
                    raw.push_str(text.get(s..e).unwrap_or(""));
                }
                Some(ArmConfiguration { raw, decoded: ps.map(|(s, _, _)| decode_status(s)) })
            } else {
                None
            };
            Target::Pose { pose, configuration }
        }
    }
}
