//! RAPID modules to a [`Model`]: modules, data declarations with their parsed values
//! (robtarget, jointtarget, speeddata, wobjdata, tooldata), routines with their statements
//! (motions, calls, blocks) and the byte spans of everything the writer edits.
//!
//! Grammar followed (ABB RAPID reference manual, "basic characteristics"): a module is
//! `MODULE name [(attributes)] ... ENDMODULE`; data are declared
//! `[LOCAL|TASK] CONST|VAR|PERS type name [{dim}] [:= value];`; routines are
//! `[LOCAL] PROC name([params]) ... [ERROR|UNDO|BACKWARD ...] ENDPROC` (also FUNC, TRAP);
//! statements end with `;`, blocks are `IF .. THEN .. ELSEIF .. ELSE .. ENDIF`, compact `IF cond
//! statement;`, `FOR .. DO .. ENDFOR`, `WHILE .. DO .. ENDWHILE`, `TEST .. CASE ..: DEFAULT:
//! ENDTEST`; procedure arguments are separated by commas, optional ones start with `\` (e.g.
//! `v100 \V:=12`). Keywords and names are case-insensitive.

use super::lex::{Kind, Lexer, Skip, Tok, header_end};
use crate::diagnostics::{Diagnostic, Severity};
use std::collections::HashMap;

/// The reader stops after this many errors.
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept; the rest are counted in a last warning.
pub const MAX_WARNINGS: usize = 200;
/// Most tokens kept of one statement (longer statements are skipped and, if they move, errors).
const MAX_STATEMENT_TOKENS: usize = 100_000;
/// Deepest nesting of IF/FOR/WHILE/TEST blocks.
const MAX_BLOCK_DEPTH: usize = 100;
/// Most declarations of one name (in different modules, LOCAL).
const MAX_SAME_NAME: usize = 64;

/// Byte range in one file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub(crate) struct Sp {
    pub start: u32,
    pub end: u32,
}

impl Sp {
    pub fn of(t: &Tok) -> Sp {
        Sp { start: t.start, end: t.end }
    }
    pub fn to(a: &Tok, b: &Tok) -> Sp {
        Sp { start: a.start, end: b.end.max(a.end) }
    }
    pub fn s(&self) -> usize {
        self.start as usize
    }
    pub fn e(&self) -> usize {
        self.end as usize
    }
    pub fn text<'t>(&self, text: &'t str) -> &'t str {
        text.get(self.s()..self.e()).unwrap_or("")
    }
}

// ---------------------------------------------------------------------------------------------
// Diagnostics
// ---------------------------------------------------------------------------------------------

/// Errors and warnings of one read, capped.
#[derive(Debug, Default)]
pub(crate) struct Diags {
    pub errors: Vec<Diagnostic>,
    pub warnings: Vec<Diagnostic>,
    pub dropped_warnings: usize,
}

/// A diagnostic at byte `offset` (on 1-based `line`) of `text`, found without scanning the
/// whole file: the line start is searched at most 1 MiB back (column 0 = unknown beyond).
pub(crate) fn diag_at(severity: Severity, name: &str, text: &str, offset: usize, line: u32, msg: String) -> Diagnostic {
    const BACK: usize = 1 << 20;
    const AHEAD: usize = 16 << 10;
    let mut off = offset.min(text.len());
    while !text.is_char_boundary(off) {
        off -= 1;
    }
    let bytes = text.as_bytes();
    let mut window = off.saturating_sub(BACK);
    while !text.is_char_boundary(window) {
        window += 1;
    }
    let (line_start, known) = match bytes[window..off].iter().rposition(|&b| b == b'\n') {
        Some(p) => (window + p + 1, true),
        None => (window, window == 0),
    };
    let mut ahead = (off + AHEAD).min(text.len());
    while !text.is_char_boundary(ahead) {
        ahead -= 1;
    }
    let line_end = bytes[off..ahead].iter().position(|&b| b == b'\n').map_or(ahead, |p| off + p);
    let column = if known { text[line_start..off].chars().count() + 1 } else { 0 };
    Diagnostic::new(severity, name, line as usize, column, &text[line_start..line_end], msg)
}

impl Diags {
    pub fn full(&self) -> bool {
        self.errors.len() >= MAX_ERRORS
    }
    pub fn error(&mut self, name: &str, text: &str, offset: usize, line: u32, msg: String) {
        if self.errors.len() < MAX_ERRORS {
            self.errors.push(diag_at(Severity::Error, name, text, offset, line, msg));
        }
    }
    pub fn warning(&mut self, name: &str, text: &str, offset: usize, line: u32, msg: String) {
        if self.warnings.len() < MAX_WARNINGS {
            self.warnings.push(diag_at(Severity::Warning, name, text, offset, line, msg));
        } else {
            self.dropped_warnings += 1;
        }
    }
    /// Errors (if any) then warnings, the cap noted.
    pub fn finish_warnings(&mut self) {
        if self.dropped_warnings > 0 {
            let n = self.dropped_warnings;
            self.warnings.push(Diagnostic::warning("", 0, 0, "", format!("{n} more warnings not shown")));
            self.dropped_warnings = 0;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Model
// ---------------------------------------------------------------------------------------------

/// Data types the reader understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DType {
    Robtarget,
    Jointtarget,
    Speeddata,
    Wobjdata,
    Tooldata,
    Other,
}

impl DType {
    fn from_lc(s: &str) -> DType {
        match s {
            "robtarget" => DType::Robtarget,
            "jointtarget" => DType::Jointtarget,
            "speeddata" => DType::Speeddata,
            "wobjdata" => DType::Wobjdata,
            "tooldata" => DType::Tooldata,
            _ => DType::Other,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            DType::Robtarget => "robtarget",
            DType::Jointtarget => "jointtarget",
            DType::Speeddata => "speeddata",
            DType::Wobjdata => "wobjdata",
            DType::Tooldata => "tooldata",
            DType::Other => "data of another type",
        }
    }
}

/// A pose `[[x,y,z],[q1,q2,q3,q4]]` as written: mm and quaternion (q1 = w), not normalized.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Pose {
    pub pos: [f64; 3],
    pub quat: [f64; 4],
    pub pos_span: Sp,
    pub rot_span: Sp,
}

/// `[[x,y,z],[q1,q2,q3,q4],[cf1,cf4,cf6,cfx],[eax_a,...,eax_f]]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RobTarget {
    pub pose: Pose,
    pub conf: [f64; 4],
    pub conf_span: Sp,
    pub extax_used: bool,
    pub extax_span: Sp,
    pub span: Sp,
}

/// `[[j1..j6],[eax_a..eax_f]]` (degrees, mm for linear external axes).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct JointTarget {
    pub robax: [f64; 6],
    pub extax_used: bool,
    pub span: Sp,
}

/// `[v_tcp, v_ori, v_leax, v_reax]` (mm/s, deg/s, mm/s, deg/s).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SpeedData {
    pub v: [f64; 4],
    pub elems: [Sp; 4],
    pub span: Sp,
}

/// `[robhold, ufprog, ufmec, uframe, oframe]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct WobjData {
    pub robhold: bool,
    pub ufprog: bool,
    pub ufmec: Sp,
    pub uframe: Pose,
    pub oframe: Pose,
    pub span: Sp,
}

/// `[robhold, tframe, tload]` (tload kept, not read).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ToolData {
    pub robhold: bool,
    pub tframe: Pose,
    pub span: Sp,
}

/// The initial value of a declaration.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Value {
    /// No `:=` value.
    Missing,
    /// A type the reader does not read, or a value that had an error (reported).
    Unread,
    /// A multi-dimensional array (not supported).
    MultiDim,
    Robtarget(Box<RobTarget>),
    Robtargets(Vec<RobTarget>),
    Jointtarget(Box<JointTarget>),
    Jointtargets(Vec<JointTarget>),
    Speed(Box<SpeedData>),
    Wobj(Box<WobjData>),
    Tool(Box<ToolData>),
}

/// One data declaration (module level or inside a routine).
#[derive(Debug, Clone)]
pub(crate) struct Decl {
    pub file: usize,
    pub module: usize,
    pub routine: Option<usize>,
    pub local: bool,
    /// The `CONST`/`VAR`/`PERS` keyword.
    pub storage_tok: Sp,
    pub dtype: DType,
    pub type_tok: Sp,
    pub name: Sp,
    pub name_lc: String,
    /// From the end of the name (or dimensions) to the start of the value: e.g. ` := `.
    pub assign_gap: Sp,
    /// The whole statement, first keyword to `;`.
    pub stmt: Sp,
    pub line: u32,
    pub last_line: u32,
    pub value: Value,
}

/// Routine kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RKind {
    Proc,
    Func,
    Trap,
}

/// Which part of a routine a statement is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Section {
    Normal,
    Handler,
}

/// A statement of a routine at nesting level 0 (a whole IF..ENDIF counts as one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Top {
    pub start: u32,
    pub end: u32,
    pub line: u32,
    pub last_line: u32,
}

/// Motion instructions read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Instr {
    MoveL,
    MoveJ,
    MoveC,
    MoveAbsJ,
    MoveLDO,
    MoveJDO,
    MoveCDO,
    MoveLSync,
    MoveJSync,
    MoveCSync,
    TriggL,
    TriggJ,
    TriggC,
}

/// Positions of the required arguments of a motion instruction.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub via: Option<usize>,
    pub target: usize,
    pub speed: usize,
    pub zone: usize,
    pub tool: usize,
    pub required: usize,
    pub names: &'static str,
}

impl Instr {
    pub fn from_lc(s: &str) -> Option<Instr> {
        Some(match s {
            "movel" => Instr::MoveL,
            "movej" => Instr::MoveJ,
            "movec" => Instr::MoveC,
            "moveabsj" => Instr::MoveAbsJ,
            "moveldo" => Instr::MoveLDO,
            "movejdo" => Instr::MoveJDO,
            "movecdo" => Instr::MoveCDO,
            "movelsync" => Instr::MoveLSync,
            "movejsync" => Instr::MoveJSync,
            "movecsync" => Instr::MoveCSync,
            "triggl" => Instr::TriggL,
            "triggj" => Instr::TriggJ,
            "triggc" => Instr::TriggC,
            _ => return None,
        })
    }
    pub fn layout(self) -> Layout {
        let l = |via, target, speed, zone, tool, required, names| Layout { via, target, speed, zone, tool, required, names };
        match self {
            Instr::MoveL | Instr::MoveJ => l(None, 0, 1, 2, 3, 4, "ToPoint, Speed, Zone, Tool"),
            Instr::MoveAbsJ => l(None, 0, 1, 2, 3, 4, "ToJointPos, Speed, Zone, Tool"),
            Instr::MoveC => l(Some(0), 1, 2, 3, 4, 5, "CirPoint, ToPoint, Speed, Zone, Tool"),
            Instr::MoveLDO | Instr::MoveJDO => l(None, 0, 1, 2, 3, 6, "ToPoint, Speed, Zone, Tool, Signal, Value"),
            Instr::MoveCDO => l(Some(0), 1, 2, 3, 4, 7, "CirPoint, ToPoint, Speed, Zone, Tool, Signal, Value"),
            Instr::MoveLSync | Instr::MoveJSync => l(None, 0, 1, 2, 3, 5, "ToPoint, Speed, Zone, Tool, ProcName"),
            Instr::MoveCSync => l(Some(0), 1, 2, 3, 4, 6, "CirPoint, ToPoint, Speed, Zone, Tool, ProcName"),
            Instr::TriggL | Instr::TriggJ => l(None, 0, 1, 3, 4, 5, "ToPoint, Speed, Trigg_1, Zone, Tool"),
            Instr::TriggC => l(Some(0), 1, 2, 4, 5, 6, "CirPoint, ToPoint, Speed, Trigg_1, Zone, Tool"),
        }
    }
    pub fn is_joint(self) -> bool {
        matches!(self, Instr::MoveJ | Instr::MoveJDO | Instr::MoveJSync | Instr::TriggJ | Instr::MoveAbsJ)
    }
}

/// Motion-like instructions that are recognized but not supported (an error names them).
fn unsupported_motion(lc: &str) -> bool {
    matches!(
        lc,
        "searchl"
            | "searchc"
            | "searchj"
            | "searchextj"
            | "moveextj"
            | "contactl"
            | "trigglios"
            | "triggjios"
            | "arcl"
            | "arcc"
            | "arcl1"
            | "arcl2"
            | "arcc1"
            | "arcc2"
            | "arclstart"
            | "arclend"
            | "arccstart"
            | "arccend"
            | "capl"
            | "capc"
            | "paintl"
            | "paintc"
            | "spotl"
            | "spotj"
            | "spotml"
            | "displ"
            | "dispc"
            | "stepbwdpath"
            | "pathrecmovebwd"
            | "pathrecmovefwd"
    )
}

/// Instructions that change where targets are (program displacement, external offsets).
fn displacing(lc: &str) -> bool {
    matches!(lc, "pdispon" | "pdispset" | "eoffson" | "eoffsset")
}

/// Where a motion goes, as written.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum TargetRef {
    Inline(Box<RobTarget>),
    InlineJoint(Box<JointTarget>),
    /// `name` or `name{index}` (1-based).
    Named {
        name: Sp,
        index: Option<usize>,
        span: Sp,
    },
}

/// The speed argument as written.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum SpeedKind {
    Named(Sp),
    Inline(Box<SpeedData>),
}

/// The speed argument and its `\V` / `\T` optional arguments.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SpeedArg {
    pub expr: Sp,
    pub kind: SpeedKind,
    /// `\V:=value` [mm/s]: value and the span of the number.
    pub v: Option<(f64, Sp)>,
    /// `\T:=value` [s].
    pub t: Option<(f64, Sp)>,
    /// From the speed expression to the end of its last `\V`/`\T`.
    pub full: Sp,
}

/// A motion statement.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MotionStmt {
    pub instr: Instr,
    pub target: TargetRef,
    pub via: Option<TargetRef>,
    pub speed: SpeedArg,
    /// The zone expression (e.g. `z1`, `fine`).
    pub zone: Sp,
    /// The zone with its optional arguments (`\Z`, `\Inpos`).
    pub zone_full: Sp,
    /// The tool name.
    pub tool: Sp,
    /// Text after the tool through its optional arguments (`\WObj:=..`, `\TLoad`, ...).
    pub after_tool: Sp,
    /// The `\WObj` name.
    pub wobj: Option<Sp>,
}

/// What a statement is, as far as the motion sequence cares.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum ItemKind {
    Motion(Box<MotionStmt>),
    /// Procedure call `name [args];`.
    Call {
        name: Sp,
        args: bool,
    },
    /// Compact `IF cond statement;` with the names it uses.
    CompactIf(Vec<Sp>),
    Return,
    Exit,
    Goto,
    LateCall,
}

/// A statement of a routine that matters for the motion sequence.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Item {
    pub kind: ItemKind,
    pub depth: u16,
    pub section: Section,
    pub stmt: Sp,
    pub line: u32,
}

/// A PROC, FUNC or TRAP.
#[derive(Debug, Clone)]
pub(crate) struct Routine {
    pub file: usize,
    pub module: usize,
    pub kind: RKind,
    pub local: bool,
    pub name: Sp,
    pub name_lc: String,
    pub has_params: bool,
    pub start: u32,
    pub line: u32,
    /// Line of the `)` closing the parameter list (the header's last line).
    pub header_line: u32,
    /// Offset just after the header's last token.
    pub header_end: u32,
    /// Start of the `ENDPROC` keyword (or the first handler keyword) ending the normal body.
    pub body_end: u32,
    pub body_end_line: u32,
    pub end: u32,
    pub end_line: u32,
    pub decls: Vec<usize>,
    pub items: Vec<Item>,
    pub tops: Vec<Top>,
    pub has_handler: bool,
    pub has_label_or_goto: bool,
    pub has_return: bool,
}

/// A module.
#[derive(Debug, Clone)]
pub(crate) struct ModuleInfo {
    pub file: usize,
    pub name: Sp,
    pub name_lc: String,
    /// Offset just after the module header (name and attributes).
    pub header_end: u32,
    pub end: u32,
    pub end_line: u32,
    /// Start of the `ENDMODULE` keyword.
    pub endmodule: u32,
    pub decls: Vec<usize>,
    pub routines: Vec<usize>,
}

/// One file as read.
#[derive(Debug, Clone)]
pub(crate) struct FileInfo {
    pub header_end: usize,
}

/// Everything read from the program's files.
#[derive(Debug, Default)]
pub(crate) struct Model {
    pub files: Vec<FileInfo>,
    pub modules: Vec<ModuleInfo>,
    pub decls: Vec<Decl>,
    pub routines: Vec<Routine>,
    /// Module-level declarations by lower-case name.
    pub globals: HashMap<String, Vec<usize>>,
    /// Routines by lower-case name.
    pub routine_names: HashMap<String, Vec<usize>>,
    /// Routine-level declarations by routine and lower-case name.
    pub locals: HashMap<(usize, String), usize>,
    /// Names assigned by a statement (`name := ..`, `name.x := ..`): first place.
    pub assigned: HashMap<String, (usize, u32, u32)>,
}

/// Result of a name lookup.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Lookup {
    Found(usize),
    NotFound,
    Ambiguous,
}

impl Model {
    /// The data declaration `name_lc` seen from routine `routine` (its own data first, then its
    /// module's, then global data of other modules).
    pub fn lookup_decl(&self, routine: usize, name_lc: &str) -> Lookup {
        let Some(r) = self.routines.get(routine) else { return Lookup::NotFound };
        if !r.decls.is_empty() {
            if let Some(&d) = self.locals.get(&(routine, name_lc.to_owned())) {
                return Lookup::Found(d);
            }
        }
        self.lookup_global(r.module, name_lc, &self.globals)
    }

    /// The routine `name_lc` seen from module `module`.
    pub fn lookup_routine(&self, module: usize, name_lc: &str) -> Lookup {
        self.lookup_global(module, name_lc, &self.routine_names)
    }

    fn lookup_global(&self, module: usize, name_lc: &str, map: &HashMap<String, Vec<usize>>) -> Lookup {
        let Some(list) = map.get(name_lc) else { return Lookup::NotFound };
        let module_of = |i: usize| if std::ptr::eq(map, &self.globals) { self.decls[i].module } else { self.routines[i].module };
        let local_of = |i: usize| if std::ptr::eq(map, &self.globals) { self.decls[i].local } else { self.routines[i].local };
        if let Some(&i) = list.iter().find(|&&i| module_of(i) == module) {
            return Lookup::Found(i);
        }
        let mut visible = list.iter().filter(|&&i| !local_of(i));
        match (visible.next(), visible.next()) {
            (Some(&i), None) => Lookup::Found(i),
            (None, _) => Lookup::NotFound,
            _ => Lookup::Ambiguous,
        }
    }

    /// Every declared name (data, routines, modules), lower case.
    pub fn declared_names(&self) -> std::collections::HashSet<String> {
        let mut s: std::collections::HashSet<String> = self.decls.iter().map(|d| d.name_lc.clone()).collect();
        s.extend(self.routines.iter().map(|r| r.name_lc.clone()));
        s.extend(self.modules.iter().map(|m| m.name_lc.clone()));
        s
    }
}

/// Lower-case copy of an identifier into `buf` (ASCII).
pub(crate) fn lower<'b>(s: &str, buf: &'b mut String) -> &'b str {
    buf.clear();
    buf.extend(s.chars().map(|c| c.to_ascii_lowercase()));
    buf.as_str()
}

/// Lower-case form of a name, on the stack for names of up to 32 characters (RAPID's limit).
#[derive(Debug, Clone)]
pub(crate) enum LcName {
    Small([u8; 32], u8),
    Big(String),
}

impl LcName {
    pub fn of(s: &str) -> LcName {
        if s.len() <= 32 && s.is_ascii() {
            let mut b = [0u8; 32];
            for (d, c) in b.iter_mut().zip(s.bytes()) {
                *d = c.to_ascii_lowercase();
            }
            LcName::Small(b, s.len() as u8)
        } else {
            LcName::Big(s.to_ascii_lowercase())
        }
    }
    pub fn as_str(&self) -> &str {
        match self {
            LcName::Small(b, n) => std::str::from_utf8(&b[..usize::from(*n)]).unwrap_or(""),
            LcName::Big(s) => s,
        }
    }
}

/// Lower-case form of a short identifier on the stack (keywords and instruction names are at
/// most 16 characters; longer identifiers and other tokens give "").
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lc {
    buf: [u8; 16],
    len: u8,
}

impl Lc {
    pub fn of(text: &str, t: &Tok) -> Lc {
        let mut lc = Lc { buf: [0; 16], len: 0 };
        let s = t_text(text, t).as_bytes();
        if t.kind == Kind::Ident && s.len() <= 16 {
            for (d, c) in lc.buf.iter_mut().zip(s) {
                *d = c.to_ascii_lowercase();
            }
            lc.len = s.len() as u8;
        }
        lc
    }
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.buf[..usize::from(self.len)]).unwrap_or("")
    }
}

// ---------------------------------------------------------------------------------------------
// Token cursors and value parsers (shared by declarations and inline values)
// ---------------------------------------------------------------------------------------------

/// A parse error at a token.
#[derive(Debug, Clone)]
pub(crate) struct PErr {
    pub at: Tok,
    pub msg: String,
}

fn perr(at: Tok, msg: impl Into<String>) -> PErr {
    PErr { at, msg: msg.into() }
}

/// A source of tokens with one token of lookahead.
pub(crate) trait Cursor {
    fn peek(&mut self) -> Tok;
    fn bump(&mut self) -> Tok;
    fn src(&self) -> &str;
    /// A robtarget read straight from the bytes when it is simple (see [`fast_robtarget`]).
    fn fast_robtarget(&mut self) -> Option<RobTarget> {
        None
    }
}

/// Byte-level reader of a robtarget written on one line without comments:
/// `[[x,y,z],[q1,q2,q3,q4],[cf1,cf4,cf6,cfx],[e1,..,e6]]` with spaces or tabs anywhere and
/// signs directly before numbers. Gives the same value and spans as the token parser, or `None`
/// (then the token parser reads it and reports any error). Returns the end offset.
pub(crate) fn fast_robtarget(b: &[u8], start: usize) -> Option<(RobTarget, usize)> {
    struct R<'a> {
        b: &'a [u8],
        p: usize,
    }
    impl R<'_> {
        fn ws(&mut self) {
            while matches!(self.b.get(self.p), Some(b' ' | b'\t')) {
                self.p += 1;
            }
        }
        fn ch(&mut self, c: u8) -> Option<u32> {
            self.ws();
            if self.b.get(self.p) == Some(&c) {
                self.p += 1;
                Some(self.p as u32 - 1)
            } else {
                None
            }
        }
        fn num(&mut self) -> Option<f64> {
            self.ws();
            let neg = match self.b.get(self.p) {
                Some(b'-') => {
                    self.p += 1;
                    true
                }
                Some(b'+') => {
                    self.p += 1;
                    false
                }
                _ => false,
            };
            let s = self.p;
            while matches!(self.b.get(self.p), Some(b'0'..=b'9' | b'.' | b'e' | b'E')) {
                // an exponent sign
                self.p += 1;
                if matches!(self.b.get(self.p - 1), Some(b'e' | b'E')) && matches!(self.b.get(self.p), Some(b'+' | b'-')) {
                    self.p += 1;
                }
            }
            let lit = self.b.get(s..self.p)?;
            // the lexer's number shape: digits [. digits] [e [+-] digits], or . digits
            let v = fast_f64_bytes(lit)?;
            let first = *lit.first()?;
            if !(first.is_ascii_digit() || (first == b'.' && lit.len() > 1 && lit[1].is_ascii_digit())) {
                return None;
            }
            Some(if neg { -v } else { v })
        }
        fn list<const N: usize>(&mut self) -> Option<([f64; N], Sp)> {
            let open = self.ch(b'[')?;
            let mut v = [0.0; N];
            for (i, x) in v.iter_mut().enumerate() {
                if i > 0 {
                    self.ch(b',')?;
                }
                *x = self.num()?;
            }
            let close = self.ch(b']')?;
            Some((v, Sp { start: open, end: close + 1 }))
        }
    }
    let mut r = R { b, p: start };
    let open = r.ch(b'[')?;
    let (pos, pos_span) = r.list::<3>()?;
    r.ch(b',')?;
    let (quat, rot_span) = r.list::<4>()?;
    r.ch(b',')?;
    let (conf, conf_span) = r.list::<4>()?;
    r.ch(b',')?;
    let (extax, extax_span) = r.list::<6>()?;
    let close = r.ch(b']')?;
    let n2: f64 = quat.iter().map(|q| q * q).sum();
    if n2.is_nan() || n2 <= 1e-12 {
        return None;
    }
    // the next byte must end the number/identifier-free aggregate cleanly for the lexer
    Some((
        RobTarget {
            pose: Pose { pos, quat, pos_span, rot_span },
            conf,
            conf_span,
            extax_used: extax.iter().any(|&e| e.abs() < 8.9e9),
            extax_span,
            span: Sp { start: open, end: close + 1 },
        },
        close as usize + 1,
    ))
}

/// Tokens of one collected statement.
pub(crate) struct SliceCursor<'a> {
    pub toks: &'a [Tok],
    pub i: usize,
    pub text: &'a str,
    pub end: Tok,
}

impl<'a> SliceCursor<'a> {
    pub fn new(toks: &'a [Tok], text: &'a str, end_at: u32, line: u32) -> Self {
        SliceCursor { toks, i: 0, text, end: Tok { kind: Kind::Eof, start: end_at, end: end_at, line } }
    }
}

impl Cursor for SliceCursor<'_> {
    fn peek(&mut self) -> Tok {
        self.toks.get(self.i).copied().unwrap_or(self.end)
    }
    fn bump(&mut self) -> Tok {
        let t = self.peek();
        if self.i < self.toks.len() {
            self.i += 1;
        }
        t
    }
    fn src(&self) -> &str {
        self.text
    }
}

fn describe(c: &impl Cursor, t: &Tok) -> String {
    match t.kind {
        Kind::Eof => "the end of the statement".to_owned(),
        _ => {
            let s: String = t_text(c.src(), t).chars().take(40).collect();
            format!("'{s}'")
        }
    }
}

pub(crate) fn t_text<'t>(text: &'t str, t: &Tok) -> &'t str {
    text.get(t.s()..t.e()).unwrap_or("")
}

fn expect<C: Cursor>(c: &mut C, kind: Kind, what: &str) -> Result<Tok, PErr> {
    let t = c.peek();
    if t.kind == kind { Ok(c.bump()) } else { Err(perr(t, format!("expected {what}, found {}", describe(c, &t)))) }
}

/// Powers of ten exact in f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21,
    1e22,
];

/// Short decimal literals (at most 15 digits, exponent within +-22) without the general
/// parser: the mantissa and the power of ten are exact, so one multiplication or division
/// rounds correctly (Clinger's fast path). `None` = use `str::parse`.
pub(crate) fn fast_f64(s: &str) -> Option<f64> {
    fast_f64_bytes(s.as_bytes())
}

/// [`fast_f64`] of ASCII bytes.
pub(crate) fn fast_f64_bytes(b: &[u8]) -> Option<f64> {
    let (mut mant, mut digits, mut frac, mut dot, mut i) = (0u64, 0u32, 0i32, false, 0usize);
    while i < b.len() {
        match b[i] {
            c @ b'0'..=b'9' => {
                if digits >= 15 {
                    return None;
                }
                mant = mant * 10 + u64::from(c - b'0');
                if mant > 0 {
                    digits += 1;
                }
                if dot {
                    frac += 1;
                }
            }
            b'.' if !dot => dot = true,
            b'e' | b'E' => break,
            _ => return None,
        }
        i += 1;
    }
    let mut exp = 0i32;
    if i < b.len() {
        i += 1;
        let neg = match b.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let rest = b.get(i..)?;
        if rest.is_empty() || rest.len() > 3 || !rest.iter().all(u8::is_ascii_digit) {
            return None;
        }
        exp = rest.iter().fold(0i32, |a, &c| a * 10 + i32::from(c - b'0'));
        if neg {
            exp = -exp;
        }
    }
    let e = exp - frac;
    let p = *POW10.get(e.unsigned_abs() as usize)?;
    let m = mant as f64;
    Some(if e >= 0 { m * p } else { m / p })
}

/// A number with an optional sign.
pub(crate) fn number<C: Cursor>(c: &mut C, what: &str) -> Result<(f64, Sp), PErr> {
    let first = c.peek();
    let neg = match first.kind {
        Kind::Minus => {
            c.bump();
            true
        }
        Kind::Plus => {
            c.bump();
            false
        }
        _ => false,
    };
    let t = c.peek();
    if t.kind != Kind::Num {
        return Err(perr(t, format!("expected a number for {what}, found {}", describe(c, &t))));
    }
    c.bump();
    let s = t_text(c.src(), &t);
    let v = match fast_f64(s) {
        Some(v) => v,
        None => s.parse().map_err(|_| perr(t, format!("expected a number for {what}")))?,
    };
    if !v.is_finite() {
        return Err(perr(t, format!("number out of range for {what}")));
    }
    Ok((if neg { -v } else { v }, Sp::to(&first, &t)))
}

/// `[n1, ..., nN]`.
fn num_list<C: Cursor, const N: usize>(c: &mut C, what: &str) -> Result<([f64; N], [Sp; N], Sp), PErr> {
    let open = expect(c, Kind::LBrack, &format!("'[' starting {what}"))?;
    let mut v = [0.0; N];
    let mut spans = [Sp::default(); N];
    for i in 0..N {
        if i > 0 {
            let t = c.peek();
            if t.kind != Kind::Comma {
                return Err(perr(
                    t,
                    format!("expected ',' and {} more values in {what} ({N} values), found {}", N - i, describe(c, &t)),
                ));
            }
            c.bump();
        }
        let (x, s) = number(c, what)?;
        v[i] = x;
        spans[i] = s;
    }
    let t = c.peek();
    if t.kind != Kind::RBrack {
        return Err(perr(t, format!("expected ']' after the {N} values of {what}, found {}", describe(c, &t))));
    }
    let close = c.bump();
    Ok((v, spans, Sp::to(&open, &close)))
}

fn boolean<C: Cursor>(c: &mut C, what: &str) -> Result<bool, PErr> {
    let t = c.peek();
    let s = t_text(c.src(), &t);
    if t.kind == Kind::Ident && s.eq_ignore_ascii_case("true") {
        c.bump();
        Ok(true)
    } else if t.kind == Kind::Ident && s.eq_ignore_ascii_case("false") {
        c.bump();
        Ok(false)
    } else {
        Err(perr(t, format!("expected TRUE or FALSE for {what}, found {}", describe(c, &t))))
    }
}

fn comma<C: Cursor>(c: &mut C, what: &str) -> Result<(), PErr> {
    expect(c, Kind::Comma, &format!("',' before {what}")).map(|_| ())
}

/// `[[x,y,z],[q1,q2,q3,q4]]`; the quaternion must have a non-zero length.
pub(crate) fn pose<C: Cursor>(c: &mut C, what: &str) -> Result<(Pose, Sp), PErr> {
    let open = expect(c, Kind::LBrack, &format!("'[' starting {what} [[x,y,z],[q1,q2,q3,q4]]"))?;
    let (pos, _, pos_span) = num_list::<C, 3>(c, "the position [x,y,z]")?;
    comma(c, "the orientation [q1,q2,q3,q4]")?;
    let rot_tok = c.peek();
    let (quat, _, rot_span) = num_list::<C, 4>(c, "the orientation quaternion [q1,q2,q3,q4]")?;
    let n2: f64 = quat.iter().map(|q| q * q).sum();
    if n2.is_nan() || n2 <= 1e-12 {
        return Err(perr(rot_tok, "the orientation quaternion [q1,q2,q3,q4] has length 0: expected a unit quaternion"));
    }
    let close = expect(c, Kind::RBrack, &format!("']' closing {what}"))?;
    Ok((Pose { pos, quat, pos_span, rot_span }, Sp::to(&open, &close)))
}

/// A robtarget aggregate.
pub(crate) fn robtarget<C: Cursor>(c: &mut C) -> Result<RobTarget, PErr> {
    if let Some(r) = c.fast_robtarget() {
        return Ok(r);
    }
    let open = expect(c, Kind::LBrack, "'[' starting a robtarget [[x,y,z],[q1,q2,q3,q4],[cf1,cf4,cf6,cfx],[eax_a,..,eax_f]]")?;
    let (pos, _, pos_span) = num_list::<C, 3>(c, "the position [x,y,z]")?;
    comma(c, "the orientation [q1,q2,q3,q4]")?;
    let rot_tok = c.peek();
    let (quat, _, rot_span) = num_list::<C, 4>(c, "the orientation quaternion [q1,q2,q3,q4]")?;
    let n2: f64 = quat.iter().map(|q| q * q).sum();
    if n2.is_nan() || n2 <= 1e-12 {
        return Err(perr(rot_tok, "the orientation quaternion [q1,q2,q3,q4] has length 0: expected a unit quaternion"));
    }
    comma(c, "the configuration [cf1,cf4,cf6,cfx]")?;
    let (conf, _, conf_span) = num_list::<C, 4>(c, "the configuration [cf1,cf4,cf6,cfx]")?;
    comma(c, "the external axes [eax_a,..,eax_f]")?;
    let (extax, _, extax_span) = num_list::<C, 6>(c, "the external axes [eax_a,..,eax_f]")?;
    let close =
        expect(c, Kind::RBrack, "']' closing the robtarget (4 parts: position, orientation, configuration, external axes)")?;
    Ok(RobTarget {
        pose: Pose { pos, quat, pos_span, rot_span },
        conf,
        conf_span,
        extax_used: extax.iter().any(|&e| e.abs() < 8.9e9),
        extax_span,
        span: Sp::to(&open, &close),
    })
}

/// A jointtarget aggregate.
pub(crate) fn jointtarget<C: Cursor>(c: &mut C) -> Result<JointTarget, PErr> {
    let open = expect(c, Kind::LBrack, "'[' starting a jointtarget [[j1,..,j6],[eax_a,..,eax_f]]")?;
    let (robax, _, _) = num_list::<C, 6>(c, "the robot axes [j1,..,j6] (degrees)")?;
    comma(c, "the external axes [eax_a,..,eax_f]")?;
    let (extax, _, _) = num_list::<C, 6>(c, "the external axes [eax_a,..,eax_f]")?;
    let close = expect(c, Kind::RBrack, "']' closing the jointtarget")?;
    Ok(JointTarget { robax, extax_used: extax.iter().any(|&e| e.abs() < 8.9e9), span: Sp::to(&open, &close) })
}

/// A speeddata aggregate.
pub(crate) fn speeddata<C: Cursor>(c: &mut C) -> Result<SpeedData, PErr> {
    let first = c.peek();
    let (v, elems, span) = num_list::<C, 4>(c, "the speeddata [v_tcp,v_ori,v_leax,v_reax]")?;
    if v.iter().any(|&x| x < 0.0) {
        return Err(perr(first, "speeddata values must not be negative"));
    }
    Ok(SpeedData { v, elems, span })
}

/// A wobjdata aggregate.
fn wobjdata<C: Cursor>(c: &mut C) -> Result<WobjData, PErr> {
    let open = expect(c, Kind::LBrack, "'[' starting a wobjdata [robhold,ufprog,ufmec,uframe,oframe]")?;
    let robhold = boolean(c, "robhold")?;
    comma(c, "ufprog")?;
    let ufprog = boolean(c, "ufprog")?;
    comma(c, "ufmec")?;
    let ufmec = Sp::of(&expect(c, Kind::Str, "a string for ufmec (e.g. \"\")")?);
    comma(c, "the user frame uframe")?;
    let (uframe, _) = pose(c, "the user frame uframe")?;
    comma(c, "the object frame oframe")?;
    let (oframe, _) = pose(c, "the object frame oframe")?;
    let close = expect(c, Kind::RBrack, "']' closing the wobjdata")?;
    Ok(WobjData { robhold, ufprog, ufmec, uframe, oframe, span: Sp::to(&open, &close) })
}

/// Skip a balanced `[ ... ]`.
fn skip_aggregate<C: Cursor>(c: &mut C, what: &str) -> Result<(), PErr> {
    expect(c, Kind::LBrack, &format!("'[' starting {what}"))?;
    let mut depth = 1usize;
    loop {
        let t = c.peek();
        match t.kind {
            Kind::LBrack => depth += 1,
            Kind::RBrack => depth -= 1,
            Kind::Eof | Kind::Semi => return Err(perr(t, format!("expected ']' closing {what}"))),
            _ => {}
        }
        c.bump();
        if depth == 0 {
            return Ok(());
        }
    }
}

/// A tooldata aggregate.
fn tooldata<C: Cursor>(c: &mut C) -> Result<ToolData, PErr> {
    let open = expect(c, Kind::LBrack, "'[' starting a tooldata [robhold,tframe,tload]")?;
    let robhold = boolean(c, "robhold")?;
    comma(c, "the tool frame tframe")?;
    let (tframe, _) = pose(c, "the tool frame tframe")?;
    comma(c, "the load tload")?;
    skip_aggregate(c, "the load tload [mass,[cog],[aom],ix,iy,iz]")?;
    let close = expect(c, Kind::RBrack, "']' closing the tooldata")?;
    Ok(ToolData { robhold, tframe, span: Sp::to(&open, &close) })
}

/// `[e1, ..., en]` of `n` elements (array value).
fn array<C: Cursor, T>(c: &mut C, n: usize, what: &str, mut elem: impl FnMut(&mut C) -> Result<T, PErr>) -> Result<Vec<T>, PErr> {
    let open = expect(c, Kind::LBrack, &format!("'[' starting the {n} {what} values of the array"))?;
    let mut out = Vec::new();
    loop {
        out.push(elem(c)?);
        let t = c.peek();
        match t.kind {
            Kind::Comma => {
                c.bump();
            }
            Kind::RBrack => {
                c.bump();
                break;
            }
            _ => return Err(perr(t, format!("expected ',' or ']' in the array, found {}", describe(c, &t)))),
        }
    }
    if out.len() != n {
        return Err(perr(open, format!("the array is declared with {n} elements but its value has {}", out.len())));
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// File parser
// ---------------------------------------------------------------------------------------------

/// Block kinds inside routines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Block {
    If,
    For,
    While,
    Test,
}

impl Block {
    fn end_kw(self) -> &'static str {
        match self {
            Block::If => "ENDIF",
            Block::For => "ENDFOR",
            Block::While => "ENDWHILE",
            Block::Test => "ENDTEST",
        }
    }
}

/// Keywords that end a routine or module (statement collection stops before them).
fn structural(lc: &str) -> bool {
    matches!(lc, "module" | "endmodule" | "proc" | "func" | "trap" | "endproc" | "endfunc" | "endtrap" | "record")
}

struct FileParser<'a, 'm> {
    file: usize,
    name: &'a str,
    text: &'a str,
    lex: Lexer<'a>,
    look: [Option<Tok>; 2],
    model: &'m mut Model,
    diags: &'m mut Diags,
    /// Statement tokens (reused).
    buf: Vec<Tok>,
    /// Arguments of a motion statement (reused).
    args: Vec<Arg>,
    /// Inline targets of a motion statement parsed by `collect_motion`: argument position, value.
    pre: Vec<(usize, TargetRef)>,
    lc: String,
    last_end: Tok,
    /// Declarations and routine extents only: statements are skipped (the writer's view).
    skeleton: bool,
}

impl Cursor for FileParser<'_, '_> {
    fn peek(&mut self) -> Tok {
        if let Some(t) = self.look[0] {
            return t;
        }
        let t = self.lex.next_tok();
        self.look[0] = Some(t);
        t
    }
    fn bump(&mut self) -> Tok {
        let t = self.peek();
        self.look[0] = self.look[1].take();
        if t.kind != Kind::Eof {
            self.last_end = t;
        }
        t
    }
    fn src(&self) -> &str {
        self.text
    }
    fn fast_robtarget(&mut self) -> Option<RobTarget> {
        let t = self.peek();
        if t.kind != Kind::LBrack || self.look[1].is_some() {
            return None;
        }
        let (r, end) = fast_robtarget(self.text.as_bytes(), t.s())?;
        self.look[0] = None;
        self.lex.set_pos(end);
        self.last_end = Tok { kind: Kind::RBrack, start: end as u32 - 1, end: end as u32, line: t.line };
        Some(r)
    }
}

impl<'a, 'm> FileParser<'a, 'm> {
    fn peek2(&mut self) -> Tok {
        self.peek();
        if let Some(t) = self.look[1] {
            return t;
        }
        let t = self.lex.next_tok();
        self.look[1] = Some(t);
        t
    }

    fn err(&mut self, at: &Tok, msg: impl Into<String>) {
        self.diags.error(self.name, self.text, at.s(), at.line, msg.into());
    }
    fn warn(&mut self, at: &Tok, msg: impl Into<String>) {
        self.diags.warning(self.name, self.text, at.s(), at.line, msg.into());
    }
    fn perr(&mut self, e: PErr) {
        self.err(&e.at, e.msg);
    }

    /// Lower-case text of an identifier token (empty for other tokens).
    fn kw(&mut self, t: &Tok) -> &str {
        if t.kind != Kind::Ident {
            self.lc.clear();
            return "";
        }
        lower(t_text(self.text, t), &mut self.lc)
    }

    fn is_kw(&self, t: &Tok, k: &str) -> bool {
        t.kind == Kind::Ident && t_text(self.text, t).eq_ignore_ascii_case(k)
    }

    /// Report bad lexer tokens.
    fn bad_token(&mut self, t: &Tok) {
        match t.kind {
            Kind::BadChar => {
                let s = t_text(self.text, t).to_owned();
                self.err(
                    t,
                    format!("unexpected character '{s}': expected RAPID code (non-ASCII text belongs in strings or comments)"),
                );
            }
            Kind::BadString => self.err(t, "string without its closing '\"' on the line"),
            _ => {}
        }
    }

    /// Skip to just after the next `;` at bracket depth 0, or before a structural keyword.
    fn recover(&mut self) {
        // at the byte level when no bracket or stop is pending in the lookahead
        if self.look[1].is_none() {
            let t = self.peek();
            let plain = match t.kind {
                Kind::Ident => !structural(Lc::of(self.text, &t).as_str()),
                Kind::Semi
                | Kind::Eof
                | Kind::LBrack
                | Kind::LParen
                | Kind::LBrace
                | Kind::RBrack
                | Kind::RParen
                | Kind::RBrace => false,
                _ => true,
            };
            if plain {
                self.bump();
                let stop = |w: &str| {
                    let mut b = [0u8; 9];
                    for (d, c) in b.iter_mut().zip(w.bytes()) {
                        *d = c.to_ascii_lowercase();
                    }
                    structural(std::str::from_utf8(&b[..w.len().min(9)]).unwrap_or(""))
                };
                if let Skip::Semi(semi) = self.lex.skip_statement(stop) {
                    self.last_end = semi;
                }
                return;
            }
        }
        let mut depth = 0usize;
        loop {
            let t = self.peek();
            match t.kind {
                Kind::Eof => return,
                Kind::Semi if depth == 0 => {
                    self.bump();
                    return;
                }
                Kind::LBrack | Kind::LParen | Kind::LBrace => depth += 1,
                Kind::RBrack | Kind::RParen | Kind::RBrace => depth = depth.saturating_sub(1),
                Kind::Ident if depth == 0 && structural(Lc::of(self.text, &t).as_str()) => return,
                _ => {}
            }
            self.bump();
        }
    }

    /// Collect a statement's tokens into `buf` until `;` (consumed, not stored) at depth 0, or a
    /// keyword in `until` at depth 0 (consumed, not stored), or `:` when `colon`. Stops before
    /// structural keywords and at the end of file. Returns the terminator (Eof if none) and
    /// whether the statement was cut (too many tokens).
    fn collect(&mut self, until: &[&str], colon: bool) -> (Tok, bool) {
        self.buf.clear();
        let mut depth = 0usize;
        let mut cut = false;
        loop {
            let t = self.peek();
            match t.kind {
                Kind::Eof => return (t, cut),
                Kind::Semi if depth == 0 => {
                    self.bump();
                    return (t, cut);
                }
                Kind::Colon if depth == 0 && colon => {
                    self.bump();
                    return (t, cut);
                }
                Kind::LBrack | Kind::LParen | Kind::LBrace => depth += 1,
                Kind::RBrack | Kind::RParen | Kind::RBrace => depth = depth.saturating_sub(1),
                Kind::Ident if depth == 0 && t.end - t.start <= 9 => {
                    let lc = Lc::of(self.text, &t);
                    if structural(lc.as_str()) {
                        return (Tok { kind: Kind::Eof, ..t }, cut);
                    }
                    if until.iter().any(|k| lc.as_str() == *k) {
                        self.bump();
                        return (t, cut);
                    }
                }
                Kind::BadChar | Kind::BadString => self.bad_token(&t),
                _ => {}
            }
            self.bump();
            if self.buf.len() < MAX_STATEMENT_TOKENS {
                self.buf.push(t);
            } else {
                cut = true;
            }
        }
    }

    fn missing_semi(&mut self) {
        let at = Tok { kind: Kind::Eof, start: self.last_end.end, end: self.last_end.end, line: self.last_end.line };
        self.err(&at, "expected ';' ending the statement");
    }

    fn parse_file(&mut self) {
        loop {
            if self.diags.full() {
                return;
            }
            let t = self.peek();
            match t.kind {
                Kind::Eof => return,
                Kind::Ident if self.is_kw(&t, "module") => self.parse_module(),
                Kind::BadChar | Kind::BadString => {
                    self.bad_token(&t);
                    self.bump();
                }
                _ => {
                    self.err(&t, "expected MODULE name (a RAPID file holds MODULE ... ENDMODULE)");
                    // skip to the next MODULE keyword
                    loop {
                        let t = self.peek();
                        if t.kind == Kind::Eof || self.is_kw(&t, "module") {
                            break;
                        }
                        self.bump();
                    }
                }
            }
        }
    }

    fn parse_module(&mut self) {
        let kw = self.bump();
        let name = self.peek();
        if name.kind != Kind::Ident {
            self.err(&name, "expected the module name after MODULE");
        } else {
            self.bump();
        }
        // optional attributes (SYSMODULE, NOSTEPIN, ...)
        if self.peek().kind == Kind::LParen {
            loop {
                let t = self.bump();
                if matches!(t.kind, Kind::RParen | Kind::Eof) {
                    break;
                }
            }
        }
        let index = self.model.modules.len();
        let name_sp = if name.kind == Kind::Ident { Sp::of(&name) } else { Sp { start: kw.end, end: kw.end } };
        let name_lc = lower(name_sp.text(self.text), &mut self.lc).to_owned();
        let header = self.last_end;
        self.model.modules.push(ModuleInfo {
            file: self.file,
            name: name_sp,
            name_lc,
            header_end: header.end,
            end: header.end,
            end_line: header.line,
            endmodule: header.end,
            decls: Vec::new(),
            routines: Vec::new(),
        });
        loop {
            if self.diags.full() {
                return;
            }
            let t = self.peek();
            let lcb = Lc::of(self.text, &t);
            let lc = lcb.as_str();
            match lc {
                _ if t.kind == Kind::Eof => {
                    self.err(&t, "expected ENDMODULE before the end of the file");
                    self.close_module(index, t, t);
                    return;
                }
                "endmodule" => {
                    self.bump();
                    self.close_module(index, t, t);
                    return;
                }
                "module" => {
                    self.err(&t, "expected ENDMODULE before the next MODULE");
                    self.close_module(index, t, t);
                    return;
                }
                "local" | "task" => {
                    let next = self.peek2();
                    let nlc = self.kw(&next).to_owned();
                    match nlc.as_str() {
                        "const" | "var" | "pers" => self.parse_decl(index, None),
                        "proc" | "func" | "trap" if lc == "local" => self.parse_routine(index),
                        _ => {
                            self.bump();
                            self.err(
                                &next,
                                format!(
                                    "expected CONST, VAR, PERS{} after {}",
                                    if lc == "local" { ", PROC, FUNC or TRAP" } else { "" },
                                    lc.to_uppercase()
                                ),
                            );
                            self.recover();
                        }
                    }
                }
                "const" | "var" | "pers" => self.parse_decl(index, None),
                "proc" | "func" | "trap" => self.parse_routine(index),
                "record" => {
                    // skip to ENDRECORD
                    loop {
                        let t = self.bump();
                        if t.kind == Kind::Eof || self.is_kw(&t, "endrecord") {
                            break;
                        }
                    }
                }
                "alias" => {
                    self.bump();
                    self.recover();
                }
                "endproc" | "endfunc" | "endtrap" => {
                    self.bump();
                    self.err(&t, format!("{} without a routine", lc.to_uppercase()));
                }
                _ => {
                    if matches!(t.kind, Kind::BadChar | Kind::BadString) {
                        self.bad_token(&t);
                        self.bump();
                        continue;
                    }
                    self.err(
                        &t,
                        format!(
                            "expected a data declaration (CONST, VAR, PERS), PROC, FUNC, TRAP or ENDMODULE, found {}",
                            describe(self, &t)
                        ),
                    );
                    self.bump();
                    self.recover();
                }
            }
        }
    }

    fn close_module(&mut self, index: usize, endmodule: Tok, last: Tok) {
        if let Some(m) = self.model.modules.get_mut(index) {
            m.endmodule = endmodule.start;
            m.end = last.end;
            m.end_line = last.line;
        }
    }

    /// `[LOCAL|TASK] CONST|VAR|PERS type name [{dims}] [:= value];`
    fn parse_decl(&mut self, module: usize, routine: Option<usize>) {
        let first = self.peek();
        let mut local = false;
        if self.is_kw(&first, "local") || self.is_kw(&first, "task") {
            local = self.is_kw(&first, "local");
            self.bump();
        }
        let st = self.bump();
        let ty = self.peek();
        if ty.kind != Kind::Ident {
            self.err(&ty, format!("expected a data type after {}", t_text(self.text, &st).to_uppercase()));
            self.recover();
            return;
        }
        self.bump();
        let dtype = DType::from_lc(self.kw(&ty));
        let name = self.peek();
        if name.kind != Kind::Ident {
            self.err(&name, "expected the data name after its type");
            self.recover();
            return;
        }
        self.bump();
        let name_lc = lower(t_text(self.text, &name), &mut self.lc).to_owned();
        // dimensions
        let mut dims: Option<Result<usize, ()>> = None;
        if self.peek().kind == Kind::LBrace {
            self.bump();
            let mut n = Vec::new();
            loop {
                let t = self.bump();
                match t.kind {
                    Kind::Num => n.push(t_text(self.text, &t).parse::<usize>().ok()),
                    Kind::Comma => {}
                    Kind::RBrace => break,
                    _ => {
                        self.err(&t, "expected integer dimensions like {10} after the data name");
                        self.recover();
                        return;
                    }
                }
            }
            dims = Some(match n.as_slice() {
                [Some(k)] if *k > 0 => Ok(*k),
                _ => Err(()),
            });
        }
        let gap_start = self.last_end.end;
        let mut value = Value::Missing;
        let mut gap_end = gap_start;
        if self.peek().kind == Kind::Assign {
            self.bump();
            let v = self.peek();
            gap_end = v.start;
            let interesting = dtype != DType::Other;
            value = match (interesting, dims) {
                (false, _) => {
                    self.recover_value();
                    Value::Unread
                }
                (true, Some(Err(()))) => {
                    self.recover_value();
                    Value::MultiDim
                }
                (true, Some(Ok(n))) => match self.array_value(dtype, n) {
                    Ok(v) => v,
                    Err(e) => {
                        self.perr(e);
                        self.recover_value();
                        Value::Unread
                    }
                },
                (true, None) => match self.scalar_value(dtype) {
                    Ok(v) => v,
                    Err(e) => {
                        self.perr(e);
                        self.recover_value();
                        Value::Unread
                    }
                },
            };
        } else if dims.is_some_and(|d| d.is_err()) {
            value = Value::MultiDim;
        }
        let t = self.peek();
        if t.kind == Kind::Semi {
            self.bump();
        } else if value != Value::Unread {
            self.err(
                &t,
                format!("expected ';' ending the declaration of {}, found {}", t_text(self.text, &name), describe(self, &t)),
            );
            self.recover();
        }
        let last = self.last_end;
        let index = self.model.decls.len();
        self.model.decls.push(Decl {
            file: self.file,
            module,
            routine,
            local,
            storage_tok: Sp::of(&st),
            dtype,
            type_tok: Sp::of(&ty),
            name: Sp::of(&name),
            name_lc: name_lc.clone(),
            assign_gap: Sp { start: gap_start, end: gap_end },
            stmt: Sp::to(&first, &last),
            line: first.line,
            last_line: last.line,
            value,
        });
        match routine {
            Some(r) => {
                if let Some(rt) = self.model.routines.get_mut(r) {
                    rt.decls.push(index);
                }
                self.model.locals.entry((r, name_lc)).or_insert(index);
            }
            None => {
                if let Some(m) = self.model.modules.get_mut(module) {
                    m.decls.push(index);
                }
                let list = self.model.globals.entry(name_lc).or_default();
                if list.len() >= MAX_SAME_NAME {
                    self.err(&name, format!("{} is declared more than {MAX_SAME_NAME} times", t_text(self.text, &name)));
                } else {
                    list.push(index);
                }
            }
        }
    }

    /// Skip the rest of a value up to (not including) the `;`.
    fn recover_value(&mut self) {
        let mut depth = 0usize;
        loop {
            let t = self.peek();
            match t.kind {
                Kind::Eof => return,
                Kind::Semi if depth == 0 => return,
                Kind::LBrack | Kind::LParen | Kind::LBrace => depth += 1,
                Kind::RBrack | Kind::RParen | Kind::RBrace => depth = depth.saturating_sub(1),
                Kind::Ident if depth == 0 && structural(Lc::of(self.text, &t).as_str()) => return,
                _ => {}
            }
            self.bump();
        }
    }

    fn scalar_value(&mut self, dtype: DType) -> Result<Value, PErr> {
        Ok(match dtype {
            DType::Robtarget => Value::Robtarget(Box::new(robtarget(self)?)),
            DType::Jointtarget => Value::Jointtarget(Box::new(jointtarget(self)?)),
            DType::Speeddata => Value::Speed(Box::new(speeddata(self)?)),
            DType::Wobjdata => Value::Wobj(Box::new(wobjdata(self)?)),
            DType::Tooldata => Value::Tool(Box::new(tooldata(self)?)),
            DType::Other => Value::Unread,
        })
    }

    fn array_value(&mut self, dtype: DType, n: usize) -> Result<Value, PErr> {
        Ok(match dtype {
            DType::Robtarget => Value::Robtargets(array(self, n, "robtarget", robtarget)?),
            DType::Jointtarget => Value::Jointtargets(array(self, n, "jointtarget", jointtarget)?),
            _ => {
                self.recover_value();
                Value::Unread
            }
        })
    }

    /// `[LOCAL] PROC name ( params ) body ENDPROC` (FUNC type name (..) .. ENDFUNC, TRAP name .. ENDTRAP).
    fn parse_routine(&mut self, module: usize) {
        let first = self.peek();
        let mut local = false;
        if self.is_kw(&first, "local") {
            local = true;
            self.bump();
        }
        let kw = self.bump();
        let kind = match self.kw(&kw) {
            "proc" => RKind::Proc,
            "func" => RKind::Func,
            _ => RKind::Trap,
        };
        if kind == RKind::Func {
            let ty = self.peek();
            if ty.kind == Kind::Ident {
                self.bump();
            } else {
                self.err(&ty, "expected the return type after FUNC");
            }
        }
        let name = self.peek();
        if name.kind != Kind::Ident {
            self.err(&name, format!("expected the routine name after {}", t_text(self.text, &kw).to_uppercase()));
        } else {
            self.bump();
        }
        let mut has_params = false;
        if kind != RKind::Trap {
            let open = self.peek();
            if open.kind == Kind::LParen {
                self.bump();
                let mut depth = 1usize;
                loop {
                    let t = self.peek();
                    match t.kind {
                        Kind::Eof => break,
                        Kind::LParen => depth += 1,
                        Kind::RParen => depth -= 1,
                        _ => {}
                    }
                    self.bump();
                    if depth == 0 {
                        break;
                    }
                    has_params = true;
                }
            } else {
                self.err(&open, "expected '(' and the parameter list (e.g. PROC main())");
            }
        }
        let header = self.last_end;
        let name_sp = if name.kind == Kind::Ident { Sp::of(&name) } else { Sp { start: kw.end, end: kw.end } };
        let name_lc = lower(name_sp.text(self.text), &mut self.lc).to_owned();
        let index = self.model.routines.len();
        self.model.routines.push(Routine {
            file: self.file,
            module,
            kind,
            local,
            name: name_sp,
            name_lc: name_lc.clone(),
            has_params,
            start: first.start,
            line: first.line,
            header_line: header.line,
            header_end: header.end,
            body_end: header.end,
            body_end_line: header.line,
            end: header.end,
            end_line: header.line,
            decls: Vec::new(),
            items: Vec::new(),
            tops: Vec::new(),
            has_handler: false,
            has_label_or_goto: false,
            has_return: false,
        });
        if let Some(m) = self.model.modules.get_mut(module) {
            m.routines.push(index);
        }
        let list = self.model.routine_names.entry(name_lc).or_default();
        if list.len() >= MAX_SAME_NAME {
            self.err(&name, format!("{} is declared more than {MAX_SAME_NAME} times", t_text(self.text, &name)));
        } else {
            list.push(index);
        }
        self.parse_body(index, kind);
    }

    fn set_body_end(&mut self, r: usize, at: &Tok) {
        if let Some(rt) = self.model.routines.get_mut(r) {
            if !rt.has_handler {
                rt.body_end = at.start;
                rt.body_end_line = at.line;
            }
        }
    }

    fn parse_body(&mut self, r: usize, kind: RKind) {
        let end_kw = match kind {
            RKind::Proc => "endproc",
            RKind::Func => "endfunc",
            RKind::Trap => "endtrap",
        };
        let module = self.model.routines.get(r).map_or(0, |x| x.module);
        let mut stack: Vec<(Block, Tok)> = Vec::new();
        let mut section = Section::Normal;
        let mut top_start: Option<Tok> = None;
        loop {
            if self.diags.full() {
                return;
            }
            let t = self.peek();
            if t.kind == Kind::Eof {
                self.err(&t, format!("expected {} before the end of the file", end_kw.to_uppercase()));
                self.set_body_end(r, &t);
                self.finish_routine(r, &t);
                return;
            }
            let lcb = Lc::of(self.text, &t);
            let lc = lcb.as_str();
            if lc == end_kw || lc == "endproc" || lc == "endfunc" || lc == "endtrap" {
                if lc != end_kw {
                    self.err(&t, format!("expected {}, found {}", end_kw.to_uppercase(), lc.to_uppercase()));
                }
                if let Some((b, at)) = stack.last().copied() {
                    self.err(&at, format!("this block is not closed: expected {} before {}", b.end_kw(), lc.to_uppercase()));
                    self.close_top(r, &mut top_start, section);
                }
                self.set_body_end(r, &t);
                self.bump();
                self.finish_routine(r, &t);
                return;
            }
            if structural(lc) {
                self.err(&t, format!("expected {} before {}", end_kw.to_uppercase(), lc.to_uppercase()));
                self.set_body_end(r, &t);
                self.finish_routine(r, &t);
                return;
            }
            if stack.is_empty() && matches!(lc, "error" | "undo" | "backward") {
                self.bump();
                self.set_body_end(r, &t);
                if let Some(rt) = self.model.routines.get_mut(r) {
                    rt.has_handler = true;
                }
                section = Section::Handler;
                if lc == "error" && self.peek().kind == Kind::LParen {
                    loop {
                        let x = self.bump();
                        if matches!(x.kind, Kind::RParen | Kind::Eof) {
                            break;
                        }
                    }
                }
                continue;
            }
            if stack.is_empty() && top_start.is_none() {
                top_start = Some(t);
            }
            let depth = stack.len() as u16;
            match lc {
                "const" | "var" | "pers" | "local" | "task" => {
                    self.parse_decl(module, Some(r));
                }
                "if" => {
                    self.bump();
                    let (term, _) = self.collect(&["then"], false);
                    if self.is_kw(&term, "then") {
                        self.push_block(&mut stack, Block::If, t);
                    } else {
                        // compact IF: `IF cond statement;`
                        if term.kind != Kind::Semi {
                            self.missing_semi();
                        }
                        let idents: Vec<Sp> = self.buf.iter().filter(|x| x.kind == Kind::Ident).map(Sp::of).collect();
                        for k in 0..self.buf.len() {
                            let id = self.buf[k];
                            if id.kind != Kind::Ident || (k > 0 && self.buf[k - 1].kind == Kind::Backslash) {
                                continue;
                            }
                            let lc = lower(t_text(self.text, &id), &mut self.lc).to_owned();
                            if Instr::from_lc(&lc).is_some() || unsupported_motion(&lc) {
                                self.err(&id, "motion in a compact IF: the reader follows straight-line motion code only (expected the motion outside IF)");
                            }
                            if lc == "goto" {
                                self.set_goto(r);
                            }
                        }
                        let stmt = Sp::to(&t, &self.last_end);
                        self.push_item(r, ItemKind::CompactIf(idents), depth, section, stmt, t.line);
                    }
                }
                "elseif" => {
                    self.bump();
                    let (term, _) = self.collect(&["then"], false);
                    if !self.is_kw(&term, "then") {
                        self.err(&term, "expected THEN after the ELSEIF condition");
                    }
                    if !matches!(stack.last(), Some((Block::If, _))) {
                        self.err(&t, "ELSEIF without IF");
                    }
                }
                "else" => {
                    self.bump();
                    if !matches!(stack.last(), Some((Block::If, _))) {
                        self.err(&t, "ELSE without IF");
                    }
                }
                "for" | "while" => {
                    self.bump();
                    let (term, _) = self.collect(&["do"], false);
                    if !self.is_kw(&term, "do") {
                        self.err(&term, format!("expected DO after the {} header", lc.to_uppercase()));
                    }
                    self.push_block(&mut stack, if lc == "for" { Block::For } else { Block::While }, t);
                }
                "test" => {
                    self.bump();
                    // the tested expression runs to the first CASE or DEFAULT
                    loop {
                        let x = self.peek();
                        if x.kind == Kind::Eof || self.is_kw(&x, "case") || self.is_kw(&x, "default") || self.is_kw(&x, "endtest")
                        {
                            break;
                        }
                        let xl = self.kw(&x).to_owned();
                        if structural(&xl) {
                            break;
                        }
                        self.bump();
                    }
                    self.push_block(&mut stack, Block::Test, t);
                }
                "case" | "default" => {
                    self.bump();
                    let (term, _) = self.collect(&[], true);
                    if term.kind != Kind::Colon {
                        self.err(&term, format!("expected ':' after {}", lc.to_uppercase()));
                    }
                    if !matches!(stack.last(), Some((Block::Test, _))) {
                        self.err(&t, format!("{} without TEST", lc.to_uppercase()));
                    }
                }
                "endif" | "endfor" | "endwhile" | "endtest" => {
                    self.bump();
                    let want = match lc {
                        "endif" => Block::If,
                        "endfor" => Block::For,
                        "endwhile" => Block::While,
                        _ => Block::Test,
                    };
                    match stack.iter().rposition(|(b, _)| *b == want) {
                        Some(p) => {
                            if p + 1 != stack.len() {
                                if let Some((b, at)) = stack.last().copied() {
                                    self.err(
                                        &at,
                                        format!("this block is not closed: expected {} before {}", b.end_kw(), lc.to_uppercase()),
                                    );
                                }
                            }
                            stack.truncate(p);
                        }
                        None => self.err(&t, format!("{} without its opening statement", lc.to_uppercase())),
                    }
                }
                "return" | "exit" | "goto" => {
                    self.bump();
                    let (term, _) = self.collect(&[], false);
                    if term.kind != Kind::Semi {
                        self.missing_semi();
                    }
                    let kind = match lc {
                        "return" => {
                            if let Some(rt) = self.model.routines.get_mut(r) {
                                rt.has_return = true;
                            }
                            ItemKind::Return
                        }
                        "exit" => ItemKind::Exit,
                        _ => {
                            self.set_goto(r);
                            ItemKind::Goto
                        }
                    };
                    let stmt = Sp::to(&t, &self.last_end);
                    self.push_item(r, kind, depth, section, stmt, t.line);
                }
                _ if t.kind == Kind::Percent => {
                    self.bump();
                    let (term, _) = self.collect(&[], false);
                    if term.kind != Kind::Semi {
                        self.missing_semi();
                    }
                    let stmt = Sp::to(&t, &self.last_end);
                    self.push_item(r, ItemKind::LateCall, depth, section, stmt, t.line);
                }
                _ if t.kind == Kind::Ident && self.label_follows(&t) => {
                    // label
                    self.bump();
                    self.bump();
                    self.set_goto(r);
                }
                _ if t.kind == Kind::Ident => self.parse_simple(r, t, depth, section),
                _ => {
                    if matches!(t.kind, Kind::BadChar | Kind::BadString) {
                        self.bad_token(&t);
                        self.bump();
                    } else {
                        self.err(
                            &t,
                            format!(
                                "expected a statement (instruction, call, assignment or block), found {}",
                                describe(self, &t)
                            ),
                        );
                        self.bump();
                        self.recover();
                    }
                }
            }
            if stack.is_empty() {
                self.close_top(r, &mut top_start, section);
            }
        }
    }

    /// Whether identifier `t` is a label (`name:` but not `name :=`), seen in the bytes.
    fn label_follows(&self, t: &Tok) -> bool {
        let b = self.text.as_bytes();
        let mut i = t.e();
        while matches!(b.get(i), Some(b' ' | b'\t' | b'\r' | b'\n')) {
            i += 1;
        }
        b.get(i) == Some(&b':') && b.get(i + 1) != Some(&b'=')
    }

    fn set_goto(&mut self, r: usize) {
        if let Some(rt) = self.model.routines.get_mut(r) {
            rt.has_label_or_goto = true;
        }
    }

    fn push_block(&mut self, stack: &mut Vec<(Block, Tok)>, b: Block, t: Tok) {
        if stack.len() >= MAX_BLOCK_DEPTH {
            self.err(&t, format!("blocks nested deeper than {MAX_BLOCK_DEPTH}"));
            return;
        }
        stack.push((b, t));
    }

    fn close_top(&mut self, r: usize, top_start: &mut Option<Tok>, section: Section) {
        if let Some(s) = top_start.take() {
            let last = self.last_end;
            if section == Section::Normal && last.end > s.start {
                if let Some(rt) = self.model.routines.get_mut(r) {
                    rt.tops.push(Top { start: s.start, end: last.end, line: s.line, last_line: last.line });
                }
            }
        }
    }

    fn finish_routine(&mut self, r: usize, end: &Tok) {
        if let Some(rt) = self.model.routines.get_mut(r) {
            rt.end = end.end.max(rt.header_end);
            rt.end_line = end.line;
        }
    }

    fn push_item(&mut self, r: usize, kind: ItemKind, depth: u16, section: Section, stmt: Sp, line: u32) {
        if let Some(rt) = self.model.routines.get_mut(r) {
            rt.items.push(Item { kind, depth, section, stmt, line });
        }
    }

    /// A statement starting with an identifier: assignment, motion or procedure call.
    fn parse_simple(&mut self, r: usize, first: Tok, depth: u16, section: Section) {
        if self.skeleton {
            self.recover();
            return;
        }
        if let Some(instr) = Instr::from_lc(Lc::of(self.text, &first).as_str()) {
            return self.parse_motion_stmt(r, first, instr, depth, section);
        }
        let (term, _cut) = self.collect(&[], false);
        if term.kind != Kind::Semi {
            self.missing_semi();
        }
        let stmt = Sp::to(&first, &self.last_end);
        // assignment `a`, `a.b`, `a{i}.b` then `:=`
        let mut i = 1;
        let toks = &self.buf;
        loop {
            match toks.get(i).map(|t| t.kind) {
                Some(Kind::Op) if t_text(self.text, &toks[i]) == "." => i += 2,
                Some(Kind::LBrace) => {
                    let mut d = 0usize;
                    while let Some(t) = toks.get(i) {
                        match t.kind {
                            Kind::LBrace => d += 1,
                            Kind::RBrace => d = d.saturating_sub(1),
                            _ => {}
                        }
                        i += 1;
                        if d == 0 {
                            break;
                        }
                    }
                }
                _ => break,
            }
        }
        if toks.get(i).is_some_and(|t| t.kind == Kind::Assign) {
            let name = lower(t_text(self.text, &first), &mut self.lc).to_owned();
            self.model.assigned.entry(name).or_insert((self.file, first.start, first.line));
            return;
        }
        let lcb = Lc::of(self.text, &first);
        let lc = lcb.as_str();
        if section == Section::Normal {
            if unsupported_motion(lc) {
                self.err(&first, format!("motion instruction {} is not supported: expected MoveL, MoveJ, MoveC, MoveAbsJ (also their DO/Sync forms, TriggL, TriggJ, TriggC)", t_text(self.text, &first)));
                return;
            }
            if displacing(lc) {
                self.err(&first, format!("{} displaces the targets (program displacement / external offsets): not supported, the targets would be read at the wrong place", t_text(self.text, &first)));
                return;
            }
            if lc == "velset" {
                self.warn(&first, "VelSet scales and limits the programmed speeds: speeds are read as programmed");
            }
        }
        let args = self.buf.len() > 1;
        self.push_item(r, ItemKind::Call { name: Sp::of(&first), args }, depth, section, stmt, first.line);
    }

    /// A motion statement: inline targets parsed straight from the token stream (they are most
    /// of the bytes), the other arguments collected and then read.
    fn parse_motion_stmt(&mut self, r: usize, first: Tok, instr: Instr, depth: u16, section: Section) {
        let Some((term, cut)) = self.collect_motion(instr) else { return };
        if term.kind != Kind::Semi {
            self.missing_semi();
        }
        let stmt = Sp::to(&first, &self.last_end);
        if cut {
            self.err(&first, "motion statement too long");
            return;
        }
        if depth > 0 && section == Section::Normal {
            self.err(&first, "motion inside IF/FOR/WHILE/TEST: the reader follows straight-line motion code only (expected the motion outside blocks, or in a PROC called outside blocks)");
            return;
        }
        match parse_motion(self.text, &self.buf, &mut self.args, &mut self.pre, instr, term.start, first.line) {
            Ok(m) => self.push_item(r, ItemKind::Motion(Box::new(m)), depth, section, stmt, first.line),
            Err(e) => self.perr(e),
        }
    }

    /// `collect` for motion statements: an argument in a target position that starts with `[`
    /// is parsed at once into `pre` and stands in `buf` as one [`Kind::Agg`] token. `None`: a
    /// target had an error (reported, skipped to the `;`).
    fn collect_motion(&mut self, instr: Instr) -> Option<(Tok, bool)> {
        self.buf.clear();
        self.pre.clear();
        let lay = instr.layout();
        let mut depth = 0usize;
        let mut cut = false;
        let mut at_arg = false;
        let mut req = 0usize;
        let mut first = true;
        loop {
            let t = self.peek();
            match t.kind {
                Kind::Eof => return Some((t, cut)),
                Kind::Semi if depth == 0 => {
                    self.bump();
                    return Some((t, cut));
                }
                Kind::LBrack if depth == 0 && at_arg && (req == lay.target || Some(req) == lay.via) => {
                    let joint = instr == Instr::MoveAbsJ && req == lay.target;
                    let v = if joint {
                        jointtarget(self).map(|j| TargetRef::InlineJoint(Box::new(j)))
                    } else {
                        robtarget(self).map(|r| TargetRef::Inline(Box::new(r)))
                    };
                    match v {
                        Ok(v) => {
                            let span = super::walk::target_span(&v);
                            self.buf.push(Tok { kind: Kind::Agg, start: span.start, end: span.end, line: t.line });
                            self.pre.push((req, v));
                            req += 1;
                            at_arg = false;
                            continue;
                        }
                        Err(e) => {
                            self.perr(e);
                            self.recover();
                            return None;
                        }
                    }
                }
                Kind::LBrack | Kind::LParen | Kind::LBrace => depth += 1,
                Kind::RBrack | Kind::RParen | Kind::RBrace => depth = depth.saturating_sub(1),
                Kind::Ident if depth == 0 && t.end - t.start <= 9 && structural(Lc::of(self.text, &t).as_str()) => {
                    return Some((Tok { kind: Kind::Eof, ..t }, cut));
                }
                Kind::BadChar | Kind::BadString => self.bad_token(&t),
                _ => {}
            }
            self.bump();
            if depth == 0 || (depth == 1 && matches!(t.kind, Kind::LBrack | Kind::LParen | Kind::LBrace)) {
                if first {
                    first = false;
                    at_arg = true;
                } else if t.kind == Kind::Comma {
                    at_arg = true;
                } else if at_arg {
                    if t.kind != Kind::Backslash {
                        req += 1;
                    }
                    at_arg = false;
                }
            }
            if self.buf.len() < MAX_STATEMENT_TOKENS {
                self.buf.push(t);
            } else {
                cut = true;
            }
        }
    }
}

const EMPTY_ARG: Arg = Arg { toks: (0, 0), opt: None, after: None, sp: Sp { start: 0, end: 0 } };

/// One argument of a procedure call: required (expression) or optional (`\Name[:=expr]`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Arg {
    /// Token range of the expression (`\Name`'s value for optional ones).
    toks: (usize, usize),
    /// Optional argument name token index.
    opt: Option<usize>,
    /// Index of the required argument it follows (optional ones).
    after: Option<usize>,
    /// From the first to the last token (`\` included).
    sp: Sp,
}

fn split_args(toks: &[Tok], text: &str, out: &mut Vec<Arg>) -> Result<(), PErr> {
    out.clear();
    let mut required = 0usize;
    let mut i = 1; // after the instruction name
    let mut expect_required = true;
    while i < toks.len() {
        let t = toks[i];
        match t.kind {
            Kind::Comma => {
                if expect_required && out.last().is_none_or(|a: &Arg| a.opt.is_none()) && i > 1 {
                    return Err(perr(t, "expected an argument before ','"));
                }
                expect_required = true;
                i += 1;
            }
            Kind::Backslash => {
                let name = toks
                    .get(i + 1)
                    .copied()
                    .filter(|n| n.kind == Kind::Ident)
                    .ok_or_else(|| perr(t, "expected an optional argument name after '\\'"))?;
                let mut j = i + 2;
                if toks.get(j).is_some_and(|x| x.kind == Kind::Assign) {
                    j += 1;
                    let s = j;
                    j = expr_end(toks, j);
                    if j == s {
                        return Err(perr(
                            toks.get(j).copied().unwrap_or(name),
                            format!("expected a value after \\{}:=", t_text(text, &name)),
                        ));
                    }
                    out.push(Arg {
                        toks: (s, j),
                        opt: Some(i + 1),
                        after: required.checked_sub(1),
                        sp: Sp::to(&t, &toks[j - 1]),
                    });
                    i = j;
                    continue;
                }
                out.push(Arg { toks: (j, j), opt: Some(i + 1), after: required.checked_sub(1), sp: Sp::to(&t, &name) });
                i = j;
            }
            _ => {
                if !expect_required {
                    return Err(perr(
                        t,
                        format!(
                            "expected ',' between arguments, found '{}'",
                            t_text(text, &t).chars().take(40).collect::<String>()
                        ),
                    ));
                }
                let s = i;
                let j = expr_end(toks, i);
                out.push(Arg { toks: (s, j), opt: None, after: None, sp: Sp::to(&toks[s], &toks[j - 1]) });
                required += 1;
                expect_required = false;
                i = j;
            }
        }
    }
    Ok(())
}

/// End (exclusive) of an expression starting at `i`: the next `,` or `\` at bracket depth 0.
fn expr_end(toks: &[Tok], mut i: usize) -> usize {
    let mut depth = 0usize;
    while let Some(t) = toks.get(i) {
        match t.kind {
            Kind::Comma | Kind::Backslash if depth == 0 => break,
            Kind::LBrack | Kind::LParen | Kind::LBrace => depth += 1,
            Kind::RBrack | Kind::RParen | Kind::RBrace => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    i
}

fn target_ref(text: &str, toks: &[Tok], line: u32, joint: bool, what: &str) -> Result<TargetRef, PErr> {
    let Some(first) = toks.first().copied() else {
        return Err(perr(Tok { kind: Kind::Eof, start: 0, end: 0, line }, format!("expected {what}")));
    };
    let last = toks[toks.len() - 1];
    let mut c = SliceCursor::new(toks, text, last.end, last.line);
    let r = match first.kind {
        Kind::LBrack if joint => TargetRef::InlineJoint(Box::new(jointtarget(&mut c)?)),
        Kind::LBrack => TargetRef::Inline(Box::new(robtarget(&mut c)?)),
        Kind::Ident => {
            c.bump();
            match c.peek().kind {
                Kind::Eof => TargetRef::Named { name: Sp::of(&first), index: None, span: Sp::of(&first) },
                Kind::LBrace => {
                    c.bump();
                    let (v, _) = number(&mut c, "the array index")?;
                    let close = expect(&mut c, Kind::RBrace, "'}' closing the array index")?;
                    if v.fract() != 0.0 || !(1.0..=1e9).contains(&v) {
                        return Err(perr(first, "expected an integer array index from 1"));
                    }
                    TargetRef::Named { name: Sp::of(&first), index: Some(v as usize), span: Sp::to(&first, &close) }
                }
                Kind::LParen => {
                    return Err(perr(
                        first,
                        format!(
                            "function calls such as {}(...) are not supported as targets: expected {what}",
                            t_text(text, &first)
                        ),
                    ));
                }
                _ => return Err(perr(c.peek(), format!("expected {what}"))),
            }
        }
        _ => return Err(perr(first, format!("expected {what}"))),
    };
    let rest = c.peek();
    if rest.kind != Kind::Eof {
        return Err(perr(
            rest,
            format!("unexpected {} after the target: expected ',' and the next argument", describe(&c, &rest)),
        ));
    }
    Ok(r)
}

fn literal_number(text: &str, toks: &[Tok], what: &str, at: Tok) -> Result<(f64, Sp), PErr> {
    let Some(last) = toks.last().copied() else {
        return Err(perr(at, format!("expected a number for {what}")));
    };
    let mut c = SliceCursor::new(toks, text, last.end, last.line);
    let v = number(&mut c, what)?;
    if c.peek().kind != Kind::Eof {
        let t = c.peek();
        return Err(perr(t, format!("expected a plain number for {what}: expressions are not supported")));
    }
    Ok(v)
}

fn ident_only(toks: &[Tok], what: &str, at: Tok) -> Result<Sp, PErr> {
    match toks {
        [t] if t.kind == Kind::Ident => Ok(Sp::of(t)),
        [t, ..] => Err(perr(*t, format!("expected {what}"))),
        [] => Err(perr(at, format!("expected {what}"))),
    }
}

/// Parse a collected motion statement (`toks[0]` = instruction; `end_at` = the `;` offset).
pub(crate) fn parse_motion(
    text: &str,
    toks: &[Tok],
    args: &mut Vec<Arg>,
    pre: &mut Vec<(usize, TargetRef)>,
    instr: Instr,
    end_at: u32,
    line: u32,
) -> Result<MotionStmt, PErr> {
    let Some(&name) = toks.first() else {
        return Err(perr(Tok { kind: Kind::Eof, start: end_at, end: end_at, line }, "empty statement"));
    };
    split_args(toks, text, args)?;
    let args: &[Arg] = args;
    let lay = instr.layout();
    let mut req_store: [&Arg; 8] = [&EMPTY_ARG; 8];
    let mut n_req = 0usize;
    for a in args.iter().filter(|a| a.opt.is_none()) {
        if n_req < req_store.len() {
            req_store[n_req] = a;
        }
        n_req += 1;
    }
    let required = &req_store[..n_req.min(req_store.len())];
    if n_req != lay.required {
        return Err(perr(
            name,
            format!("{} expects {} arguments ({}), found {}", t_text(text, &name), lay.required, lay.names, n_req),
        ));
    }
    let range = |a: &Arg| &toks[a.toks.0..a.toks.1];
    let joint = instr == Instr::MoveAbsJ;
    let what_target = if joint {
        "a jointtarget name or [[j1,..,j6],[eax_a,..,eax_f]]"
    } else {
        "a robtarget name or an inline robtarget [[x,y,z],[q1,q2,q3,q4],[cf1,cf4,cf6,cfx],[eax_a,..,eax_f]]"
    };
    let mut take = |pos: usize, r: &[Tok]| match r {
        [t] if t.kind == Kind::Agg => pre.iter().position(|(p, _)| *p == pos).map(|k| pre.swap_remove(k).1),
        _ => None,
    };
    let target = match take(lay.target, range(required[lay.target])) {
        Some(t) => t,
        None => target_ref(text, range(required[lay.target]), line, joint, what_target)?,
    };
    let via = match lay.via {
        Some(v) => Some(match take(v, range(required[v])) {
            Some(t) => t,
            None => {
                target_ref(text, range(required[v]), line, false, "the circle point: a robtarget name or an inline robtarget")?
            }
        }),
        None => None,
    };
    // speed
    let sa = required[lay.speed];
    let stoks = range(sa);
    let kind = match stoks.first().map(|t| t.kind) {
        Some(Kind::LBrack) => {
            let last = stoks[stoks.len() - 1];
            let mut c = SliceCursor::new(stoks, text, last.end, last.line);
            let s = speeddata(&mut c)?;
            if c.peek().kind != Kind::Eof {
                return Err(perr(c.peek(), "unexpected text after the speeddata"));
            }
            SpeedKind::Inline(Box::new(s))
        }
        _ => SpeedKind::Named(ident_only(stoks, "a speeddata name (v100, vMill) or [v_tcp,v_ori,v_leax,v_reax]", name)?),
    };
    let mut speed = SpeedArg { expr: sa.sp, kind, v: None, t: None, full: sa.sp };
    let mut wobj = None;
    let speed_index = args.iter().position(|a| std::ptr::eq(a, sa)).unwrap_or(0);
    let zone_arg = required[lay.zone];
    let zone_index = args.iter().position(|a| std::ptr::eq(a, zone_arg)).unwrap_or(0);
    let mut zone_full = zone_arg.sp;
    for a in args {
        let Some(o) = a.opt else { continue };
        let oname = t_text(text, &toks[o]);
        let after = a.after.and_then(|k| required.get(k)).map(|r| args.iter().position(|x| std::ptr::eq(x, *r)).unwrap_or(0));
        if oname.eq_ignore_ascii_case("v") || oname.eq_ignore_ascii_case("t") {
            if after != Some(speed_index) {
                return Err(perr(toks[o], format!("\\{oname} must follow the speed argument")));
            }
            let (val, sp) = literal_number(text, range(a), &format!("\\{oname}"), toks[o])?;
            if val <= 0.0 {
                return Err(perr(toks[o], format!("\\{oname} must be positive")));
            }
            if oname.eq_ignore_ascii_case("v") {
                speed.v = Some((val, sp));
            } else {
                speed.t = Some((val, sp));
            }
            speed.full.end = speed.full.end.max(a.sp.end);
        } else if oname.eq_ignore_ascii_case("wobj") {
            wobj = Some(ident_only(range(a), "a wobjdata name after \\WObj:=", toks[o])?);
        } else if after == Some(zone_index) {
            zone_full.end = zone_full.end.max(a.sp.end);
        }
    }
    if speed.v.is_some() && speed.t.is_some() {
        return Err(perr(name, "\\V and \\T exclude each other: expected one of them"));
    }
    let tool_arg = required[lay.tool];
    let tool = ident_only(range(tool_arg), "a tooldata name", name)?;
    let mut after_tool_end = tool_arg.sp.end;
    for a in args {
        if a.opt.is_some() && a.after.and_then(|k| required.get(k)).is_some_and(|r| std::ptr::eq(*r, tool_arg)) {
            after_tool_end = after_tool_end.max(a.sp.end);
        }
    }
    Ok(MotionStmt {
        instr,
        target,
        via,
        speed,
        zone: zone_arg.sp,
        zone_full,
        tool,
        after_tool: Sp { start: tool_arg.sp.end, end: after_tool_end },
        wobj,
    })
}

/// Parse all files into a model (errors and warnings into `diags`).
pub(crate) fn parse_files(files: &[super::super::SourceFile], diags: &mut Diags) -> Model {
    parse_files_mode(files, diags, false)
}

/// Parse the motion statement starting at byte `start` (on `line`) of `text`; also the end of
/// the statement (after its `;`).
pub(crate) fn motion_at(text: &str, start: usize, line: u32) -> Result<(MotionStmt, usize), String> {
    let mut model = Model::default();
    let mut diags = Diags::default();
    let mut p = FileParser::at(text, start, line, &mut model, &mut diags);
    let first = p.peek();
    let Some(instr) = Instr::from_lc(Lc::of(text, &first).as_str()) else {
        return Err("not a motion statement".into());
    };
    let res = match p.collect_motion(instr) {
        Some((term, false)) if term.kind == Kind::Semi => {
            parse_motion(text, &p.buf, &mut p.args, &mut p.pre, instr, term.start, first.line)
                .map(|m| (m, term.e()))
                .map_err(|e| e.msg)
        }
        Some(_) => Err("statement without ';'".into()),
        None => Err(String::new()),
    };
    res.map_err(|e| if e.is_empty() { diags.errors.first().map_or_else(String::new, |d| d.message.clone()) } else { e })
}

/// Parse the robtarget aggregate starting at byte `start` (on `line`) of `text`.
pub(crate) fn robtarget_at(text: &str, start: usize, line: u32) -> Result<RobTarget, String> {
    let mut model = Model::default();
    let mut diags = Diags::default();
    let mut p = FileParser::at(text, start, line, &mut model, &mut diags);
    robtarget(&mut p).map_err(|e| e.msg)
}

impl<'a, 'm> FileParser<'a, 'm> {
    fn at(text: &'a str, start: usize, line: u32, model: &'m mut Model, diags: &'m mut Diags) -> Self {
        let start = start.min(text.len());
        FileParser {
            file: 0,
            name: "",
            text,
            lex: Lexer::at(text, start, line),
            look: [None, None],
            model,
            diags,
            buf: Vec::new(),
            args: Vec::new(),
            pre: Vec::new(),
            lc: String::new(),
            last_end: Tok { kind: Kind::Eof, start: start as u32, end: start as u32, line },
            skeleton: false,
        }
    }
}

/// Parse all files; `skeleton` = declarations and routine extents only (no statements).
pub(crate) fn parse_files_mode(files: &[super::super::SourceFile], diags: &mut Diags, skeleton: bool) -> Model {
    let mut model = Model::default();
    for (i, f) in files.iter().enumerate() {
        if f.text.len() > u32::MAX as usize - 1 {
            diags.errors.push(Diagnostic::error(&f.name, 0, 0, "", "file larger than 4 GiB: expected a smaller RAPID module"));
            model.files.push(FileInfo { header_end: 0 });
            continue;
        }
        let header = header_end(&f.text);
        model.files.push(FileInfo { header_end: header });
        let first_line = 1 + f.text.as_bytes()[..header].iter().filter(|&&b| b == b'\n').count() as u32;
        let start_tok = Tok { kind: Kind::Eof, start: header as u32, end: header as u32, line: first_line };
        let mut p = FileParser {
            file: i,
            name: &f.name,
            text: &f.text,
            lex: Lexer::new(&f.text, header),
            look: [None, None],
            model: &mut model,
            diags,
            buf: Vec::new(),
            args: Vec::new(),
            pre: Vec::new(),
            lc: String::new(),
            last_end: start_tok,
            skeleton,
        };
        p.parse_file();
        if diags.full() {
            break;
        }
    }
    model
}
