//! ISO 6983 / DIN 66025 G-code reader: a program becomes a [`PathVertex`] polyline in the part
//! (workpiece) frame, arcs linearized to a chord tolerance.
//!
//! `simulate` and the other commands read G-code through [`crate::nc::gcode_program`] (the NC
//! mode below, via [`crate::nc::registry`]); the polyline API here is kept only until its tests
//! move there (the lexer and the block interpreter are shared).
//!
//! Three stages, each usable alone:
//! 1. [`lex_line`]: one line to address [`Word`]s (letter, number, byte [`Span`]); comments,
//!    `%` lines and block delete handled here, malformed text reported with its span.
//! 2. The block interpreter: modal state (motion mode, plane, G90/G91, G90.1/G91.1, units, feed)
//!    and the modal-group checks of one block.
//! 3. Motion generation: straight moves and [`Arc`]s (centre, radius check, chord count,
//!    helical linear axis).
//!
//! # Supported
//! - `G0 G1 G2 G3`; arcs by `I J K` centre (incremental by default, absolute with
//!   [`GcodeOptions::arc_centre_absolute`] or `G90.1`; `G91.1` back to incremental) or by `R`
//!   (`R < 0`: the arc longer than 180 degrees); full circles (end = start with I/J/K, or `G2 I..`
//!   with no axis words); helical arcs (the axis normal to the plane moves linearly with the angle);
//!   planes `G17 G18 G19` (G2 is clockwise seen from the positive plane normal, Z, Y, X).
//! - `G90 G91`, `G20 G21 G70 G71`, `G94` with a modal `F` in units per minute. `F` is converted to
//!   m/s with the units in force for its block and keeps that value if the units change later.
//! - Accepted without effect: comments `( )` and `;`, `%` lines, block delete `/` (and `/1`..`/9`):
//!   the block is **executed** (block-delete switch off), `N`, `O`, `M` (except below), `S`, `T`,
//!   `D`, `H`, `L`, `P`, `Q`, `G4` dwell (its `X`/`P` is a time), `G40 G43 G49 G61 G64 G80 G96 G97
//!   G98 G99`. Spaces between a letter and its number, lower case, `G01`, `.5`, `5.`, `+3`, CRLF.
//! - Warnings (listed once per code in [`GcodeProgram::warnings`]): unknown G codes, `G41/G42`
//!   (compensation not applied), `G54..G59` (coordinates taken as the part frame), `G10`, `G53`
//!   (block ignored), `G28/G30` (the move to the intermediate point is made, the return to home is
//!   not), `M99` (taken as program end), text after `M2/M30` (ignored); in NC mode a main program
//!   that ends without `M2`/`M30`/`M99` and without a closing `%` line (it may be cut short).
//! - Errors (not supported yet, said so): `G93 G95`, `G43.4 G43.5`, `A B C U V W` axis words,
//!   canned cycles `G73..G89`, `G33`, `G38.x`, `G52 G92`, `M98`, parameters/expressions (`#`, `[`).
//!
//! # NC mode
//! The same reader has a second, crate-internal mode behind the NC program dialect
//! `crate::nc::gcode_program` (`interpret_nc`): it also reads G93/G94/G95 feeds, G54..G59 work
//! offsets and `G10 L2` offset values, G43.4/G43.5 tool vectors (`I J K` on straight moves),
//! `M98 P<n> [L<k>]` subprogram calls over several files, S and T words, and hands every motion
//! with the byte ranges of its words to a sink instead of building a polyline; rotary axis words
//! `A B C` need the machine's kinematics and stay errors there. This polyline API keeps its
//! behaviour: its output has no frames, tool vectors or inverse-time feeds. Siemens-style
//! extended addresses (`A3=`) are errors in both modes.
//!
//! # Output conventions
//! Positions in metres (mm * 1e-3, inch * 25.4e-3), tool axis +z for every vertex, feed in m/s
//! (0 for rapids). The first vertex is [`GcodeOptions::start_position`] with motion index 0,
//! kind `Rapid`, feed 0 and the line of the first motion (0 if the program has no motion). Each
//! programmed motion has the next motion index (1, 2, ...); all vertices of a linearized arc carry
//! its index and 1-based line; the programmed end point is always the motion's last vertex.
//!
//! Errors do not stop the reader: every bad line gives a [`Diagnostic`] (file:line:col, the line,
//! what was expected), the rest of the block and the following lines are still interpreted, and
//! all errors come back together (at most [`MAX_ERRORS`]). No input panics or loops; arcs are
//! limited to [`MAX_CHORDS_PER_ARC`] chords and programs to [`MAX_VERTICES`] vertices.

use std::f64::consts::TAU;
use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use robomach::toolpath::{MotionKind, PathVertex};

use super::lex::{Span, Word, is_blank, lex_line};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};

/// Most chords one arc may be linearized into; more is an error (raise the chord tolerance).
pub const MAX_CHORDS_PER_ARC: usize = 100_000;
/// Most vertices of one program's polyline (about 4 GB); more is an error.
pub const MAX_VERTICES: usize = 50_000_000;
/// The reader stops after this many errors.
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept; the rest are counted in a last warning.
pub const MAX_WARNINGS: usize = 200;

/// mm and inch in metres.
const MM: f64 = 1e-3;
const INCH: f64 = 25.4e-3;

/// How to read a G-code program.
#[derive(Debug, Clone, PartialEq)]
pub struct GcodeOptions {
    /// Largest allowed sagitta of an arc chord \[m\] (default 0.01 mm).
    pub chord_tolerance: f64,
    /// `I J K` are absolute centre coordinates (as after `G90.1`) instead of offsets from the
    /// arc start (default false: incremental, the common default).
    pub arc_centre_absolute: bool,
    /// Tool tip position before the first motion, part frame \[m\] (default origin).
    pub start_position: Vector3<f64>,
    /// Units before any G20/G21: inch if true, mm (G21) if false (default).
    pub default_units_inch: bool,
}

impl Default for GcodeOptions {
    fn default() -> Self {
        GcodeOptions {
            chord_tolerance: 0.01e-3,
            arc_centre_absolute: false,
            start_position: Vector3::zeros(),
            default_units_inch: false,
        }
    }
}

/// A G-code program as a toolpath polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct GcodeProgram {
    /// Start vertex then the end vertices of every (linearized) motion; see the module doc.
    pub vertices: Vec<PathVertex>,
    /// What was ignored or assumed (unknown codes, compensation not applied, ...).
    pub warnings: Vec<Diagnostic>,
    /// Number of programmed motions (the start vertex not counted).
    pub motions: usize,
}

/// Why a G-code file could not be read.
#[derive(Debug)]
pub enum ReadError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file has errors (each diagnostic names the file).
    Parse(Diagnostics),
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReadError::Io { path, source } => write!(f, "cannot read G-code file {}: {source}", path.display()),
            ReadError::Parse(d) => write!(f, "{d}"),
        }
    }
}

impl std::error::Error for ReadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ReadError::Io { source, .. } => Some(source),
            ReadError::Parse(d) => Some(d),
        }
    }
}

/// Read a G-code file (a file that is not UTF-8, e.g. with Latin-1 comments, is read byte for
/// byte as Latin-1: [`crate::nc::text_encoding`]). Diagnostics name the file as `path.display()`.
pub fn read_gcode_file(path: &Path, opts: &GcodeOptions) -> Result<GcodeProgram, ReadError> {
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io { path: path.to_owned(), source })?;
    let text = crate::nc::text_encoding::TextEncoding::of([bytes.as_slice()]).decode(&bytes);
    parse_gcode(&text, &path.display().to_string(), opts).map_err(ReadError::Parse)
}

/// Read a G-code program from `text`; `file` is the name used in diagnostics.
/// Returns all errors (with no warnings) if there is any error.
pub fn parse_gcode(text: &str, file: &str, opts: &GcodeOptions) -> Result<GcodeProgram, Diagnostics> {
    if let Some(msg) = check_options(opts) {
        return Err(Diagnostics(vec![Diagnostic::error(file, 0, 0, "", msg)]));
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = Reader::new(file, opts);
    let mut words = Vec::new();
    let mut issues = Vec::new();
    for (index, raw) in text.split('\n').enumerate() {
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        reader.line_no = index + 1;
        reader.line = line;
        if let Some(end_line) = reader.ended {
            if !line.trim().is_empty() && !line.trim_start().starts_with('%') {
                reader.warn_at(Span::default(), format!("text after the program end on line {end_line} is ignored"));
                break;
            }
            continue;
        }
        lex_line(line, &mut words, &mut issues);
        for issue in &issues {
            reader.report(issue.severity, issue.span, issue.message.clone());
        }
        reader.block(&words);
        if reader.stop {
            break;
        }
    }
    reader.finish()
}

fn check_options(opts: &GcodeOptions) -> Option<String> {
    if !(opts.chord_tolerance.is_finite() && opts.chord_tolerance > 0.0) {
        return Some(format!(
            "invalid option chord_tolerance = {}: expected a positive finite length in metres",
            opts.chord_tolerance
        ));
    }
    if !opts.start_position.iter().all(|v| v.is_finite()) {
        return Some(format!(
            "invalid option start_position = ({}, {}, {}): expected finite coordinates in metres",
            opts.start_position.x, opts.start_position.y, opts.start_position.z
        ));
    }
    None
}

// ---------------------------------------------------------------------------------------------
// Modal state and block interpreter
// ---------------------------------------------------------------------------------------------

/// Arc plane; G2 is clockwise seen from the positive normal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plane {
    /// G17: X, Y; normal Z.
    Xy,
    /// G18: Z, X; normal Y.
    Zx,
    /// G19: Y, Z; normal X.
    Yz,
}

impl Plane {
    /// Indices (first, second, normal) into xyz, a right-handed triple.
    pub fn axes(self) -> (usize, usize, usize) {
        match self {
            Plane::Xy => (0, 1, 2),
            Plane::Zx => (2, 0, 1),
            Plane::Yz => (1, 2, 0),
        }
    }

    fn centre_letters(self) -> &'static str {
        match self {
            Plane::Xy => "I and J",
            Plane::Zx => "I and K",
            Plane::Yz => "J and K",
        }
    }
}

/// Motion mode (G0, G1, G2/G3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Motion {
    /// G0.
    Rapid,
    /// G1.
    Linear,
    /// G2 (clockwise) or G3.
    Arc {
        /// G2.
        clockwise: bool,
    },
}

#[derive(Debug, Clone, Copy)]
struct Modal {
    motion: Option<Motion>,
    plane: Plane,
    absolute: bool,
    arc_absolute: bool,
    inch: bool,
    /// m/s
    feed: Option<f64>,
}

/// Modal groups (RS274/NGC-like), for "at most one per block".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Group {
    Motion,
    Plane,
    Distance,
    ArcDistance,
    FeedMode,
    Units,
    CutterComp,
    ToolLength,
    WorkOffset,
    PathMode,
    NonModal,
    CannedReturn,
    Spindle,
}

const N_GROUPS: usize = 13;

/// G code times ten (G43.4 -> 434) to its group; None for codes this reader does not know.
fn group_of(code: u32) -> Option<Group> {
    use Group::*;
    Some(match code {
        0 | 10 | 20 | 30 | 330 | 382..=385 | 730 | 740 | 760 | 800 | 810 | 820 | 830 | 840 | 850 | 860 | 870 | 880 | 890 => {
            Motion
        }
        170 | 180 | 190 => Plane,
        900 | 910 => Distance,
        901 | 911 => ArcDistance,
        930 | 940 | 950 => FeedMode,
        200 | 210 | 700 | 710 => Units,
        400 | 410 | 420 => CutterComp,
        430 | 434 | 435 | 490 => ToolLength,
        540 | 550 | 560 | 570 | 580 | 590 => WorkOffset,
        610 | 611 | 640 => PathMode,
        40 | 100 | 280 | 300 | 520 | 530 | 920 => NonModal,
        980 | 990 => CannedReturn,
        960 | 970 => Spindle,
        _ => return None,
    })
}

/// `G<value>` as code times ten, if it is a non-negative number with at most one decimal.
fn g_code(value: f64) -> Option<u32> {
    let tenths = value * 10.0;
    let rounded = tenths.round();
    ((0.0..100_000.0).contains(&rounded) && (tenths - rounded).abs() < 1e-6).then_some(rounded as u32)
}

fn code_name(code: u32) -> String {
    if code % 10 == 0 { format!("G{}", code / 10) } else { format!("G{}.{}", code / 10, code % 10) }
}

/// The words of one block, sorted by meaning.
#[derive(Debug, Default)]
struct Block {
    axes: [Option<(f64, Span)>; 3],
    centre: [Option<(f64, Span)>; 3],
    radius: Option<(f64, Span)>,
    feed: Option<(f64, Span)>,
    first: Option<Span>,
    /// NC mode only: N, S, T, P, L words and the end of the last word.
    n: Option<(f64, Span)>,
    s: Option<(f64, Span)>,
    t: Option<(f64, Span)>,
    p: Option<(f64, Span)>,
    l: Option<(f64, Span)>,
    last_end: usize,
}

impl Block {
    fn has_axes(&self) -> bool {
        self.axes.iter().any(Option::is_some)
    }

    fn first_axis_span(&self) -> Option<Span> {
        self.axes.iter().flatten().map(|a| a.1).min_by_key(|s| s.start)
    }
}

struct Reader<'a> {
    file: &'a str,
    opts: &'a GcodeOptions,
    modal: Modal,
    position: Vector3<f64>,
    vertices: Vec<PathVertex>,
    motions: usize,
    errors: Vec<Diagnostic>,
    warnings: Vec<Diagnostic>,
    dropped_warnings: usize,
    warned: Vec<u32>,
    /// The G codes of the block being read (kept to reuse its capacity).
    g_codes: Vec<(u32, Span)>,
    line_no: usize,
    line: &'a str,
    /// Line of M2/M30/M99 once seen.
    ended: Option<usize>,
    /// Give up (too many errors or vertices).
    stop: bool,
    /// NC mode (see [`interpret_nc`]); `None` for the polyline API.
    nc: Option<NcState<'a>>,
}

/// Keys for once-only warnings that are not G codes.
const WARN_M99: u32 = 1_000_000;

impl<'a> Reader<'a> {
    fn new(file: &'a str, opts: &'a GcodeOptions) -> Self {
        let start = PathVertex {
            position: opts.start_position,
            tool_axis: Vector3::z_axis(),
            tool_x: None,
            feed: 0.0,
            kind: MotionKind::Rapid,
            motion: 0,
            line: 0,
        };
        Reader {
            file,
            opts,
            modal: Modal {
                motion: None,
                plane: Plane::Xy,
                absolute: true,
                arc_absolute: opts.arc_centre_absolute,
                inch: opts.default_units_inch,
                feed: None,
            },
            position: opts.start_position,
            vertices: vec![start],
            motions: 0,
            errors: Vec::new(),
            warnings: Vec::new(),
            dropped_warnings: 0,
            warned: Vec::new(),
            g_codes: Vec::new(),
            line_no: 0,
            line: "",
            ended: None,
            stop: false,
            nc: None,
        }
    }

    fn finish(mut self) -> Result<GcodeProgram, Diagnostics> {
        if !self.errors.is_empty() {
            return Err(Diagnostics(self.errors));
        }
        if self.dropped_warnings > 0 {
            let msg = format!("{} further warnings not shown", self.dropped_warnings);
            self.warnings.push(Diagnostic::warning(self.file, 0, 0, "", msg));
        }
        Ok(GcodeProgram { vertices: self.vertices, warnings: self.warnings, motions: self.motions })
    }

    fn report(&mut self, severity: Severity, span: Span, message: String) {
        if self.stop && severity == Severity::Error {
            return;
        }
        let line = self.line;
        let mut start = span.start.min(line.len());
        while !line.is_char_boundary(start) {
            start -= 1;
        }
        let column = line[..start].chars().count() + 1;
        let d = Diagnostic::new(severity, self.file, self.line_no, column, line, message);
        match severity {
            Severity::Error => {
                self.errors.push(d);
                if self.errors.len() >= MAX_ERRORS {
                    let msg = format!("too many errors ({MAX_ERRORS}): the rest of the file is not checked");
                    self.errors.push(Diagnostic::error(self.file, self.line_no, 0, line, msg));
                    self.stop = true;
                }
            }
            Severity::Warning => {
                if self.warnings.len() < MAX_WARNINGS {
                    self.warnings.push(d);
                } else {
                    self.dropped_warnings += 1;
                }
            }
        }
    }

    fn error_at(&mut self, span: Span, message: String) {
        self.report(Severity::Error, span, message);
    }

    fn warn_at(&mut self, span: Span, message: String) {
        self.report(Severity::Warning, span, message);
    }

    /// Warn about `key` only the first time.
    fn warn_once(&mut self, key: u32, span: Span, message: String) {
        if !self.warned.contains(&key) {
            self.warned.push(key);
            self.warn_at(span, format!("{message} (reported once)"));
        }
    }

    fn unit(&self) -> f64 {
        if self.modal.inch { INCH } else { MM }
    }

    /// Sort the words of a block, then execute it in the order: feed mode, units, plane, distance
    /// modes, tool length and compensation, work offset, F, motion mode, non-modal codes, motion,
    /// program end.
    fn block(&mut self, words: &[Word]) {
        let mut blk = Block::default();
        let mut g_codes = std::mem::take(&mut self.g_codes);
        g_codes.clear();
        let nc_mode = self.nc.is_some();
        let mut end_program = false;
        let mut m98: Option<Span> = None;
        for w in words {
            blk.first.get_or_insert(w.span);
            blk.last_end = w.span.end;
            let letter = w.letter as char;
            let slot = match w.letter {
                b'G' => {
                    match g_code(w.value) {
                        Some(code) => g_codes.push((code, w.span)),
                        None => self.warn_at(w.span, format!("unknown G code G{} is ignored", w.value)),
                    }
                    continue;
                }
                b'M' => {
                    // Same tenths coding as G: M2 -> 20.
                    match g_code(w.value) {
                        Some(20 | 300) => end_program = true,
                        Some(990) if self.nc.as_ref().is_some_and(|nc| nc.depth > 0) => {
                            if let Some(nc) = self.nc.as_mut() {
                                nc.ret = true;
                            }
                        }
                        Some(990) => {
                            end_program = true;
                            self.warn_once(WARN_M99, w.span, "M99 is taken as the end of the program".to_owned());
                        }
                        Some(980) if nc_mode => m98 = Some(w.span),
                        Some(980) => self.error_at(
                            w.span,
                            "M98 subprogram call is not supported by this reader yet: expected the subprogram written out in the program".to_owned(),
                        ),
                        _ => {}
                    }
                    continue;
                }
                b'X' => &mut blk.axes[0],
                b'Y' => &mut blk.axes[1],
                b'Z' => &mut blk.axes[2],
                b'I' => &mut blk.centre[0],
                b'J' => &mut blk.centre[1],
                b'K' => &mut blk.centre[2],
                b'R' => &mut blk.radius,
                b'F' => &mut blk.feed,
                b'N' if nc_mode => &mut blk.n,
                b'S' if nc_mode => &mut blk.s,
                b'T' if nc_mode => &mut blk.t,
                b'P' if nc_mode => &mut blk.p,
                b'L' if nc_mode => &mut blk.l,
                b'N' | b'O' | b'S' | b'T' | b'D' | b'H' | b'L' | b'P' | b'Q' => continue,
                b'A' | b'B' | b'C' if nc_mode => {
                    self.error_at(
                        w.span,
                        format!(
                            "rotary axis word '{letter}' needs the machine's kinematics, which this reader does not model: expected tool vectors (G43.5 with I J K) for 5-axis motion"
                        ),
                    );
                    continue;
                }
                b'A' | b'B' | b'C' => {
                    self.error_at(
                        w.span,
                        format!(
                            "rotary axis word '{letter}' (5-axis) is not supported by this reader yet: expected X, Y and Z only"
                        ),
                    );
                    continue;
                }
                b'U' | b'V' | b'W' => {
                    self.error_at(
                        w.span,
                        format!("axis word '{letter}' is not supported by this reader yet: expected X, Y and Z only"),
                    );
                    continue;
                }
                _ => {
                    self.error_at(
                        w.span,
                        format!("unknown address letter '{letter}': expected one of G M N O X Y Z I J K R F S T D H L P Q"),
                    );
                    continue;
                }
            };
            if slot.is_some() {
                self.error_at(
                    w.span,
                    format!("'{letter}' given twice in one block: expected at most one '{letter}' word per line"),
                );
            } else {
                *slot = Some((w.value, w.span));
            }
        }

        // Modal groups: at most one code of each.
        let mut groups: [Option<(u32, Span)>; N_GROUPS] = [None; N_GROUPS];
        for &(code, span) in &g_codes {
            match group_of(code) {
                Some(group) => match groups[group as usize] {
                    Some((other, _)) => self.error_at(
                        span,
                        format!(
                            "{} and {} are in the same modal group: expected at most one of them per line",
                            code_name(other),
                            code_name(code)
                        ),
                    ),
                    None => groups[group as usize] = Some((code, span)),
                },
                None if nc_mode && nc_unsupported(code).is_some() => {
                    let what = nc_unsupported(code).unwrap_or_default();
                    self.error_at(
                        span,
                        format!("{} {what} is not supported: the coordinates would not be the programmed ones", code_name(code)),
                    );
                }
                None => self.warn_once(code, span, format!("unknown G code {} is ignored", code_name(code))),
            }
        }
        let group = |g: Group| groups[g as usize];
        if let Some(nc) = self.nc.as_mut() {
            let o = nc.line_start;
            nc.line_groups = groups.iter().enumerate().filter(|(_, g)| g.is_some()).fold(0u16, |m, (i, _)| m | (1 << i));
            nc.block_f = None;
            nc.home = false;
            nc.last_end = blk.last_end;
            nc.n_word = blk.n.map(|(v, sp)| (v, o + sp.start, o + sp.end));
        }

        if let Some((code, span)) = group(Group::FeedMode) {
            match (code, self.nc.as_mut()) {
                (_, Some(nc)) => {
                    nc.feed_mode = match code {
                        930 => FeedMode::InverseTime,
                        950 => FeedMode::PerRevolution,
                        _ => FeedMode::PerMinute,
                    }
                }
                (930, None) => {
                    self.error_at(span, "G93 inverse-time feed is not supported by this reader yet: expected G94".to_owned())
                }
                (950, None) => {
                    self.error_at(span, "G95 feed per revolution is not supported by this reader yet: expected G94".to_owned())
                }
                _ => {}
            }
        }
        if let Some((code, _)) = group(Group::Units) {
            self.modal.inch = code == 200 || code == 700;
        }
        if let Some((code, _)) = group(Group::Plane) {
            self.modal.plane = match code {
                170 => Plane::Xy,
                180 => Plane::Zx,
                _ => Plane::Yz,
            };
        }
        if let Some((code, _)) = group(Group::Distance) {
            self.modal.absolute = code == 900;
        }
        if let Some((code, _)) = group(Group::ArcDistance) {
            self.modal.arc_absolute = code == 901;
        }
        if let Some((code, span)) = group(Group::ToolLength) {
            if let Some(nc) = self.nc.as_mut() {
                nc.tcp = code == 434 || code == 435;
                if !nc.tcp {
                    nc.axis = Vector3::z();
                }
            } else if code == 434 || code == 435 {
                self.error_at(
                    span,
                    format!(
                        "{} tool centre point control (5-axis) is not supported by this reader yet: expected G43 or G49",
                        code_name(code)
                    ),
                );
            }
        }
        if let Some((code, span)) = group(Group::CutterComp)
            && code != 400
        {
            let msg =
                format!("{} cutter radius compensation is not applied: the toolpath is the programmed contour", code_name(code));
            self.warn_once(code, span, msg);
        }
        if let Some((code, span)) = group(Group::WorkOffset) {
            if let Some(nc) = self.nc.as_mut() {
                nc.frame = (code - 540) / 10 + 1;
            } else {
                let msg = format!("work offset {} is ignored: coordinates are taken in the part frame", code_name(code));
                self.warn_once(code, span, msg);
            }
        }
        if let Some((code, _)) = group(Group::Spindle)
            && let Some(nc) = self.nc.as_mut()
        {
            nc.css = code == 960;
        }
        if nc_mode {
            self.nc_words(&blk);
        }
        if let Some((f, span)) = blk.feed {
            if f < 0.0 {
                self.error_at(span, format!("negative feed rate F{f}: expected a positive feed rate"));
            } else if nc_mode {
                self.nc_feed_word(f, span);
            } else {
                // G94: units per minute.
                self.modal.feed = Some(f * self.unit() / 60.0);
            }
        }
        let mut motion_span = None;
        let mut skip_motion = false;
        if let Some((code, span)) = group(Group::Motion) {
            motion_span = Some(span);
            match code {
                0 => self.modal.motion = Some(Motion::Rapid),
                10 => self.modal.motion = Some(Motion::Linear),
                20 => self.modal.motion = Some(Motion::Arc { clockwise: true }),
                30 => self.modal.motion = Some(Motion::Arc { clockwise: false }),
                800 => self.modal.motion = None,
                330 => {
                    self.error_at(
                        span,
                        "G33 thread cutting is not supported by this reader yet: expected G0, G1, G2 or G3".to_owned(),
                    );
                    skip_motion = true;
                }
                382..=385 => {
                    let msg =
                        format!("{} probing is not supported by this reader yet: expected G0, G1, G2 or G3", code_name(code));
                    self.error_at(span, msg);
                    skip_motion = true;
                }
                _ => {
                    let msg = format!(
                        "canned cycle {} is not supported by this reader yet: expected G0, G1, G2 or G3 moves (expand cycles in the post-processor)",
                        code_name(code)
                    );
                    self.error_at(span, msg);
                    self.modal.motion = None;
                    skip_motion = true;
                }
            }
        }
        if let Some((code, span)) = group(Group::NonModal) {
            match code {
                // Dwell: X/P is a time, nothing moves.
                40 => skip_motion = true,
                100 if nc_mode => {
                    self.nc_g10(&blk, span);
                    skip_motion = true;
                }
                100 | 530 => {
                    let what = if code == 100 { "G10 data setting" } else { "G53 machine-coordinate move" };
                    self.warn_once(code, span, format!("{what} is ignored: machine data is unknown in the part frame"));
                    skip_motion = true;
                }
                280 | 300 => {
                    let msg =
                        format!("{} return to home is not simulated: the tool stays at the intermediate point", code_name(code));
                    self.warn_once(code, span, msg);
                    if blk.has_axes() && !self.stop {
                        if let Some(nc) = self.nc.as_mut() {
                            nc.home = true;
                        }
                        let target = self.target(&blk);
                        self.move_to(target, Motion::Rapid, &blk, span);
                    }
                    skip_motion = true;
                }
                _ => {
                    let msg = format!(
                        "{} coordinate offset is not supported by this reader yet: expected coordinates in the part frame",
                        code_name(code)
                    );
                    self.error_at(span, msg);
                    skip_motion = true;
                }
            }
        }

        if !skip_motion && !self.stop {
            let circle = matches!(self.modal.motion, Some(Motion::Arc { .. }))
                && motion_span.is_some()
                && (blk.centre.iter().any(Option::is_some) || blk.radius.is_some());
            // A tool vector alone (G43.5 I J K) also moves.
            let vector = self.nc.as_ref().is_some_and(|nc| nc.tcp)
                && matches!(self.modal.motion, Some(Motion::Rapid | Motion::Linear))
                && blk.centre.iter().any(Option::is_some);
            if blk.has_axes() || circle || vector {
                let anchor = motion_span.or(blk.first_axis_span()).or(blk.first).unwrap_or_default();
                match self.modal.motion {
                    None => self.error_at(
                        blk.first_axis_span().unwrap_or(anchor),
                        "axis words without a motion mode: expected G0, G1, G2 or G3 on this or an earlier line".to_owned(),
                    ),
                    Some(motion) => {
                        let target = self.target(&blk);
                        self.move_to(target, motion, &blk, anchor);
                    }
                }
            }
        }
        if let Some(span) = m98 {
            self.nc_call(&blk, span);
        }
        if let Some(nc) = self.nc.as_mut()
            && let Some((v, _)) = blk.n
        {
            nc.uses_n = true;
            if let Some(slot) = nc.last_n.get_mut(nc.file) {
                *slot = Some(v);
            }
        }
        if end_program {
            self.ended = Some(self.line_no);
        }
        self.g_codes = g_codes;
    }

    /// End point of the block's axis words (G90/G91, units); None (reported) if not finite.
    fn target(&mut self, blk: &Block) -> Option<Vector3<f64>> {
        let unit = self.unit();
        let mut t = self.position;
        for k in 0..3 {
            if let Some((v, _)) = blk.axes[k] {
                t[k] = if self.modal.absolute { v * unit } else { t[k] + v * unit };
            }
        }
        if t.iter().all(|v| v.is_finite()) {
            Some(t)
        } else {
            let span = blk.first_axis_span().unwrap_or_default();
            self.error_at(span, "position out of range: expected finite coordinates".to_owned());
            None
        }
    }

    /// Execute one motion to `target` (None: already reported, nothing moves).
    fn move_to(&mut self, target: Option<Vector3<f64>>, motion: Motion, blk: &Block, anchor: Span) {
        let Some(target) = target else { return };
        if self.nc.is_some() {
            self.move_to_nc(target, motion, blk, anchor);
            return;
        }
        self.motions += 1;
        let index = self.motions;
        if index == 1 {
            self.vertices[0].line = self.line_no;
        }
        let start = self.position;
        self.position = target;
        let (kind, feed) = match motion {
            Motion::Rapid => (MotionKind::Rapid, 0.0),
            _ => match self.modal.feed {
                Some(f) if f > 0.0 => (MotionKind::Feed, f),
                Some(_) => {
                    self.error_at(anchor, "feed rate is zero: expected a positive F word on this or an earlier line".to_owned());
                    return;
                }
                None => {
                    self.error_at(
                        anchor,
                        "feed move without a feed rate: expected an F word on this or an earlier line".to_owned(),
                    );
                    return;
                }
            },
        };
        let line = self.line_no;
        let vertex =
            move |position| PathVertex { position, tool_axis: Vector3::z_axis(), tool_x: None, feed, kind, motion: index, line };
        let Motion::Arc { clockwise } = motion else {
            if self.room_for(1, anchor) {
                self.vertices.push(vertex(target));
            }
            return;
        };
        let arc = match self.arc(start, target, clockwise, blk, anchor) {
            Ok(arc) => arc,
            Err((span, msg)) => {
                self.error_at(span, msg);
                return;
            }
        };
        if self.room_for(arc.chords, anchor) {
            self.vertices.extend((1..=arc.chords).map(|k| vertex(arc.point(k))));
        }
    }

    fn room_for(&mut self, n: usize, anchor: Span) -> bool {
        if self.vertices.len() + n <= MAX_VERTICES {
            return true;
        }
        let msg = format!("the toolpath exceeds {MAX_VERTICES} vertices: expected a shorter program or a larger chord tolerance");
        self.error_at(anchor, msg);
        self.stop = true;
        false
    }

    /// The arc of a G2/G3 block from its centre words (I/J/K or R).
    fn arc(
        &mut self,
        start: Vector3<f64>,
        end: Vector3<f64>,
        clockwise: bool,
        blk: &Block,
        anchor: Span,
    ) -> Result<Arc, (Span, String)> {
        let plane = self.modal.plane;
        let (a, b, n) = plane.axes();
        let unit = self.unit();
        let tol = self.opts.chord_tolerance;
        let in_plane = blk.centre[a].is_some() || blk.centre[b].is_some();
        let centre = if let Some((r, span)) = blk.radius {
            if in_plane {
                self.warn_at(span, "arc has both R and centre words: R is used".to_owned());
            }
            centre_from_radius((start[a], start[b]), (end[a], end[b]), r * unit, clockwise, tol).map_err(|m| (span, m))?
        } else if in_plane {
            if let Some((v, span)) = blk.centre[n]
                && v != 0.0
            {
                let letter = [b'I', b'J', b'K'][n] as char;
                self.warn_at(span, format!("'{letter}' is not a centre word in this plane and is ignored"));
            }
            if self.modal.arc_absolute {
                match (blk.centre[a], blk.centre[b]) {
                    (Some((ca, _)), Some((cb, _))) => (ca * unit, cb * unit),
                    _ => {
                        let msg = format!("absolute arc centre needs both {}", plane.centre_letters());
                        return Err((anchor, msg));
                    }
                }
            } else {
                let off = |w: Option<(f64, Span)>| w.map_or(0.0, |(v, _)| v * unit);
                (start[a] + off(blk.centre[a]), start[b] + off(blk.centre[b]))
            }
        } else {
            let msg = format!("arc without centre: expected {} centre words or an R radius", plane.centre_letters());
            return Err((anchor, msg));
        };
        Arc::new(start, end, plane, centre, clockwise, tol).map_err(|m| (anchor, m))
    }
}

// ---------------------------------------------------------------------------------------------
// NC mode: the full reader behind `crate::nc::gcode_program` (G93/G94/G95, G54-G59 and G10 L2,
// G43.4/G43.5 tool vectors, M98/M99 subprograms). The polyline API above does not use it.
// ---------------------------------------------------------------------------------------------

/// Most programmed motions of one NC-mode read (subprogram repeats included).
pub(crate) const MAX_NC_MOTIONS: usize = 20_000_000;
/// Most lines executed by one NC-mode read (subprogram repeats included).
pub(crate) const MAX_NC_LINES: usize = 50_000_000;
/// Deepest M98 nesting.
pub(crate) const MAX_CALL_DEPTH: usize = 8;

/// G93 / G94 / G95.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FeedMode {
    /// G93: F is the inverse of the block's time.
    InverseTime,
    /// G94: length units per minute.
    PerMinute,
    /// G95: length units per spindle revolution.
    PerRevolution,
}

impl FeedMode {
    pub(crate) fn code(self) -> &'static str {
        match self {
            FeedMode::InverseTime => "G93",
            FeedMode::PerMinute => "G94",
            FeedMode::PerRevolution => "G95",
        }
    }
}

/// Settings of an NC-mode read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NcSettings {
    /// Chord tolerance for the arc checks \[m\].
    pub chord_tolerance: f64,
    /// Units before G20/G21: inch.
    pub default_inch: bool,
    /// G93 F is 1 / seconds (else 1 / minutes).
    pub inverse_per_second: bool,
}

/// One F word as read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FeedWord {
    /// Running number of F words read (execution order).
    pub index: usize,
    /// The number as written.
    pub value: f64,
    /// Units of its block.
    pub inch: bool,
    /// Feed mode of its block.
    pub mode: FeedMode,
    /// File index.
    pub file: usize,
    /// Byte range of the number (sign included, letter excluded) in the file.
    pub start: usize,
    /// End of the number.
    pub end: usize,
    /// 1-based line.
    pub line_no: usize,
    /// Byte offset of its line.
    pub line_start: usize,
}

/// One programmed motion as read, with what a writer needs (offsets are bytes of the file).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NcMotion {
    /// Running number (execution order, from 0).
    pub index: usize,
    /// File index.
    pub file: usize,
    /// 1-based line.
    pub line_no: usize,
    /// Byte offset of the line.
    pub line_start: usize,
    /// End of the line (before `\r\n`).
    pub line_end: usize,
    /// G0 / G1 / G2 / G3.
    pub kind: Motion,
    /// A G28/G30 move to the intermediate point.
    pub home: bool,
    /// Start and end of the tool tip in the work offset's frame \[m\].
    pub start: Vector3<f64>,
    /// End point.
    pub end: Vector3<f64>,
    /// Tool axis (unit, tip toward spindle) at the start and end.
    pub axis_start: Vector3<f64>,
    /// Tool axis at the end.
    pub axis_end: Vector3<f64>,
    /// The arc of G2/G3.
    pub arc: Option<Arc>,
    /// R word value and number range.
    pub r_word: Option<(f64, usize, usize)>,
    /// I J K number ranges (arc centre on G2/G3, tool vector on G0/G1).
    pub ijk_words: [Option<(usize, usize)>; 3],
    /// X Y Z number ranges.
    pub axis_words: [Option<(usize, usize)>; 3],
    /// From the first to the last of the block's X Y Z I J K R words (letters included).
    pub target_range: Option<(usize, usize)>,
    /// End of the block's last word.
    pub words_end: usize,
    /// Programmed speed (SI).
    pub feed: crate::nc::Feed,
    /// Feed mode of the block.
    pub feed_mode: FeedMode,
    /// The F word in force (G93: the block's own).
    pub f_in_force: Option<FeedWord>,
    /// Spindle speed in force [rpm].
    pub spindle: Option<f64>,
    /// G90.
    pub absolute: bool,
    /// G20.
    pub inch: bool,
    /// G90.1.
    pub arc_absolute: bool,
    /// G43.4 / G43.5 tool centre point (tool vector) mode.
    pub tcp: bool,
    /// Work offset 1..6 (G54..G59).
    pub frame: u32,
    /// Last T word.
    pub tool: Option<u32>,
    /// The block's N word: value and byte range.
    pub n_word: Option<(f64, usize, usize)>,
    /// The last N value before this line in the same file.
    pub prev_n: Option<f64>,
    /// Bit `Group as u16` set for each modal group with a code in this block.
    pub line_groups: u16,
    /// Path length \[m\].
    pub length: f64,
}

/// A `G10 L2 P<n>` work offset definition.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NcFrame {
    /// 1..6 = G54..G59.
    pub number: u32,
    /// Offset in machine coordinates \[m\].
    pub offset: Vector3<f64>,
    /// File index.
    pub file: usize,
    /// 1-based line.
    pub line_no: usize,
    /// Byte offset of the line.
    pub line_start: usize,
    /// End of the line.
    pub line_end: usize,
    /// X Y Z number ranges.
    pub axis_words: [Option<(usize, usize)>; 3],
    /// End of the block's last word.
    pub words_end: usize,
    /// Units of the block.
    pub inch: bool,
}

/// Where a whole-program insertion goes: the first line of the main file that moves or calls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Anchor {
    /// Byte offset of the line.
    pub line_start: usize,
    /// End of the line.
    pub line_end: usize,
    /// 1-based line.
    pub line_no: usize,
    /// G90 before the line.
    pub absolute: bool,
    /// G20 before the line.
    pub inch: bool,
    /// The line's N value.
    pub n: Option<f64>,
    /// The last N value before the line.
    pub prev_n: Option<f64>,
}

/// What an NC-mode read saw as a whole.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct NcSummary {
    /// First line of the main file with a motion or a call.
    pub first_action: Option<Anchor>,
    /// Last such line.
    pub last_action: Option<Anchor>,
    /// Whether any block has an N word.
    pub uses_n: bool,
    /// Calls of each file (index 0: the main program, 0).
    pub calls: Vec<usize>,
    /// Program number (first O word) of each file.
    pub numbers: Vec<Option<u32>>,
    /// Motions read.
    pub motions: usize,
}

/// Receives what an NC-mode read finds, in execution order.
pub(crate) trait NcSink {
    /// An F word (before the motion of its block).
    fn feed_word(&mut self, _f: &FeedWord) {}
    /// A motion.
    fn motion(&mut self, m: &NcMotion);
    /// A G10 L2 work offset.
    fn frame(&mut self, _f: &NcFrame) {}
}

struct NcState<'a> {
    sink: &'a mut dyn NcSink,
    settings: NcSettings,
    file: usize,
    line_start: usize,
    line_end: usize,
    depth: usize,
    feed_mode: FeedMode,
    modal_f: Option<FeedWord>,
    block_f: Option<FeedWord>,
    f_count: usize,
    spindle: Option<f64>,
    css: bool,
    frame: u32,
    tcp: bool,
    axis: Vector3<f64>,
    tool: Option<u32>,
    last_n: Vec<Option<f64>>,
    uses_n: bool,
    n_word: Option<(f64, usize, usize)>,
    line_groups: u16,
    last_end: usize,
    home: bool,
    motions: usize,
    /// M98 of this block: program number, repeats, span.
    call: Option<(u32, usize, Span)>,
    /// M99 in a subprogram.
    ret: bool,
    /// This block moved or called.
    acted: bool,
}

/// G codes the NC mode refuses because ignoring them would move the tool elsewhere.
fn nc_unsupported(code: u32) -> Option<&'static str> {
    Some(match code {
        541 => "extended work offset (expected G54..G59)",
        680..=684 => "coordinate system rotation",
        510 | 511 => "scaling / mirror image",
        _ => return None,
    })
}

fn number_range(line: &str, span: Span) -> (usize, usize) {
    let b = line.as_bytes();
    let mut s = span.start + 1;
    while s < span.end && b.get(s).is_some_and(|&c| is_blank(c)) {
        s += 1;
    }
    (s.min(span.end), span.end)
}

impl Reader<'_> {
    fn line_start_offset(&self) -> usize {
        self.nc.as_ref().map_or(0, |nc| nc.line_start)
    }

    /// File byte range of the number of a word.
    fn file_range(&self, span: Span) -> (usize, usize) {
        let (s, e) = number_range(self.line, span);
        let o = self.line_start_offset();
        (o + s, o + e)
    }

    /// S and T words.
    fn nc_words(&mut self, blk: &Block) {
        if let Some((v, span)) = blk.s {
            if v < 0.0 {
                self.error_at(span, format!("negative spindle speed S{v}: expected revolutions per minute >= 0"));
            } else if let Some(nc) = self.nc.as_mut() {
                nc.spindle = Some(v);
            }
        }
        if let Some((v, span)) = blk.t {
            if (0.0..1e9).contains(&v) && v.fract() == 0.0 {
                if let Some(nc) = self.nc.as_mut() {
                    nc.tool = Some(v as u32);
                }
            } else {
                self.error_at(span, format!("tool number T{v}: expected a whole number"));
            }
        }
    }

    fn nc_feed_word(&mut self, value: f64, span: Span) {
        let (start, end) = self.file_range(span);
        let (inch, line_no) = (self.modal.inch, self.line_no);
        let Some(nc) = self.nc.as_mut() else { return };
        let f = FeedWord {
            index: nc.f_count,
            value,
            inch,
            mode: nc.feed_mode,
            file: nc.file,
            start,
            end,
            line_no,
            line_start: nc.line_start,
        };
        nc.f_count += 1;
        nc.modal_f = Some(f);
        nc.block_f = Some(f);
        nc.sink.feed_word(&f);
    }

    /// `G10 L2 P<n> X Y Z`: a work offset in machine coordinates.
    fn nc_g10(&mut self, blk: &Block, span: Span) {
        match blk.l {
            Some((2.0, _)) => {}
            Some((20.0, lspan)) => {
                self.error_at(lspan, "G10 L20 (extended work offsets G54.1) is not supported: expected G10 L2 P1..P6".to_owned());
                return;
            }
            Some((l, _)) => {
                self.warn_once(100, span, format!("G10 L{l} data setting is ignored: only G10 L2 work offsets are read"));
                return;
            }
            None => {
                self.warn_once(100, span, "G10 without L is ignored: only G10 L2 work offsets are read".to_owned());
                return;
            }
        }
        let number = match blk.p {
            Some((p, _)) if (1.0..=6.0).contains(&p) && p.fract() == 0.0 => p as u32,
            Some((_, pspan)) => {
                self.error_at(pspan, "G10 L2 work offset number: expected P1..P6 (G54..G59)".to_owned());
                return;
            }
            None => {
                self.error_at(span, "G10 L2 without P: expected P1..P6 (G54..G59)".to_owned());
                return;
            }
        };
        if !self.modal.absolute {
            self.error_at(span, "G10 L2 in G91 (offset added to the current one) is not supported: expected G90".to_owned());
            return;
        }
        if let Some((_, rspan)) = blk.radius {
            self.error_at(rspan, "G10 L2 with R (a rotated work offset) is not supported: expected X Y Z only".to_owned());
            return;
        }
        let unit = self.unit();
        let mut offset = Vector3::zeros();
        let mut axis_words = [None; 3];
        let mut missing = String::new();
        for k in 0..3 {
            match blk.axes[k] {
                Some((v, sp)) => {
                    offset[k] = v * unit;
                    axis_words[k] = Some(self.file_range(sp));
                }
                None => missing.push([b'X', b'Y', b'Z'][k] as char),
            }
        }
        if !missing.is_empty() {
            self.warn_at(span, format!("G10 L2 P{number} sets no {missing}: taken as 0 (the controller keeps its value)"));
        }
        let (line_no, inch) = (self.line_no, self.modal.inch);
        let Some(nc) = self.nc.as_mut() else { return };
        let f = NcFrame {
            number,
            offset,
            file: nc.file,
            line_no,
            line_start: nc.line_start,
            line_end: nc.line_end,
            axis_words,
            words_end: nc.line_start + blk.last_end,
            inch,
        };
        nc.sink.frame(&f);
    }

    /// `M98 P<n> [L<count>]`.
    fn nc_call(&mut self, blk: &Block, span: Span) {
        let number = match blk.p {
            Some((p, _)) if (0.0..1e8).contains(&p) && p.fract() == 0.0 => p as u32,
            Some((_, pspan)) => {
                self.error_at(pspan, "M98 program number: expected P followed by a whole number".to_owned());
                return;
            }
            None => {
                self.error_at(span, "M98 without P: expected the subprogram number as P<n>".to_owned());
                return;
            }
        };
        let repeats = match blk.l {
            None => 1,
            Some((l, _)) if (1.0..=9999.0).contains(&l) && l.fract() == 0.0 => l as usize,
            Some((_, lspan)) => {
                self.error_at(lspan, "M98 repeat count: expected L1..L9999".to_owned());
                return;
            }
        };
        if let Some(nc) = self.nc.as_mut() {
            nc.call = Some((number, repeats, span));
            nc.acted = true;
        }
    }

    /// A motion in NC mode: tool vector, feed, arc, then the record to the sink.
    fn move_to_nc(&mut self, target: Vector3<f64>, motion: Motion, blk: &Block, anchor: Span) {
        let Some(nc) = self.nc.as_ref() else { return };
        let (tcp, axis_start, feed_mode, modal_f, block_f, spindle, css) =
            (nc.tcp, nc.axis, nc.feed_mode, nc.modal_f, nc.block_f, nc.spindle, nc.css);
        let inverse_per_second = nc.settings.inverse_per_second;
        let start = self.position;
        self.position = target;
        let mut axis_end = axis_start;
        let ijk_span = blk.centre.iter().flatten().map(|c| c.1).min_by_key(|s| s.start);
        if !matches!(motion, Motion::Arc { .. })
            && let Some(ijk_span) = ijk_span
        {
            if !tcp {
                self.error_at(
                    ijk_span,
                    "tool vector I J K on a straight move outside tool centre point control: expected G43.4 or G43.5 before 5-axis moves".to_owned(),
                );
                return;
            }
            // Fanuc G43.5: omitted components are 0; all omitted keeps the previous vector.
            let v = Vector3::new(
                blk.centre[0].map_or(0.0, |c| c.0),
                blk.centre[1].map_or(0.0, |c| c.0),
                blk.centre[2].map_or(0.0, |c| c.0),
            );
            let n = v.norm();
            if !(n.is_finite() && n > 1e-9) {
                self.error_at(ijk_span, "tool vector I J K of zero length: expected a direction".to_owned());
                return;
            }
            axis_end = v / n;
        }
        if let Some(nc) = self.nc.as_mut() {
            nc.axis = axis_end;
        }
        let unit_of = |inch: bool| if inch { INCH } else { MM };
        let (feed, f_in_force) = match motion {
            Motion::Rapid => (crate::nc::Feed::Maximum, modal_f),
            _ => {
                let f = if feed_mode == FeedMode::InverseTime { block_f } else { modal_f };
                let Some(f) = f else {
                    let msg = if feed_mode == FeedMode::InverseTime {
                        "G93 inverse-time move without F: expected an F word on every feed block in G93 mode"
                    } else {
                        "feed move without a feed rate: expected an F word on this or an earlier line"
                    };
                    self.error_at(anchor, msg.to_owned());
                    return;
                };
                if f.mode != feed_mode {
                    self.error_at(
                        anchor,
                        format!(
                            "the F in force was given in {} mode: expected a new F word after switching to {}",
                            f.mode.code(),
                            feed_mode.code()
                        ),
                    );
                    return;
                }
                if f.value <= 0.0 {
                    self.error_at(anchor, "feed rate is zero: expected a positive F word on this or an earlier line".to_owned());
                    return;
                }
                let feed = match feed_mode {
                    FeedMode::PerMinute => crate::nc::Feed::Tcp(f.value * unit_of(f.inch) / 60.0),
                    FeedMode::InverseTime => {
                        crate::nc::Feed::InverseTime(if inverse_per_second { f.value } else { f.value / 60.0 })
                    }
                    FeedMode::PerRevolution => {
                        if css {
                            self.error_at(
                                anchor,
                                "G95 feed per revolution with G96 constant surface speed: the spindle speed is not known, expected G97 S<rpm>".to_owned(),
                            );
                            return;
                        }
                        match spindle {
                            Some(s) if s > 0.0 => crate::nc::Feed::Tcp(f.value * unit_of(f.inch) * s / 60.0),
                            _ => {
                                self.error_at(
                                    anchor,
                                    "G95 feed per revolution needs the spindle speed: expected an S word (rpm > 0) on this or an earlier line".to_owned(),
                                );
                                return;
                            }
                        }
                    }
                };
                (feed, Some(f))
            }
        };
        let mut arc = None;
        if let Motion::Arc { clockwise } = motion {
            match self.arc(start, target, clockwise, blk, anchor) {
                Ok(a) => arc = Some(a),
                Err((span, msg)) => {
                    self.error_at(span, msg);
                    return;
                }
            }
        }
        let length = match &arc {
            Some(a) => {
                let (_, _, n) = a.plane.axes();
                (0.5 * (a.radius_start + a.radius_end) * a.sweep).hypot(a.end[n] - a.start[n])
            }
            None => (target - start).norm(),
        };
        let mut ijk_words = [None; 3];
        let mut axis_words = [None; 3];
        for k in 0..3 {
            ijk_words[k] = blk.centre[k].map(|c| self.file_range(c.1));
            axis_words[k] = blk.axes[k].map(|c| self.file_range(c.1));
        }
        let r_word = blk.radius.map(|(v, sp)| {
            let (s, e) = self.file_range(sp);
            (v, s, e)
        });
        let o = self.line_start_offset();
        let spans = blk.axes.iter().chain(blk.centre.iter()).chain(std::iter::once(&blk.radius)).flatten().map(|w| w.1);
        let target_range = spans.fold(None, |acc: Option<(usize, usize)>, sp| {
            Some(acc.map_or((sp.start, sp.end), |(a, b)| (a.min(sp.start), b.max(sp.end))))
        });
        let target_range = target_range.map(|(a, b)| (o + a, o + b));
        let (line_no, absolute, inch, arc_absolute) =
            (self.line_no, self.modal.absolute, self.modal.inch, self.modal.arc_absolute);
        let Some(nc) = self.nc.as_mut() else { return };
        if nc.motions >= MAX_NC_MOTIONS {
            let msg = format!("the program has more than {MAX_NC_MOTIONS} motions: expected a shorter program");
            self.error_at(anchor, msg);
            self.stop = true;
            return;
        }
        let rec = NcMotion {
            index: nc.motions,
            file: nc.file,
            line_no,
            line_start: nc.line_start,
            line_end: nc.line_end,
            kind: motion,
            home: nc.home,
            start,
            end: target,
            axis_start,
            axis_end,
            arc,
            r_word,
            ijk_words,
            axis_words,
            target_range,
            words_end: nc.line_start + blk.last_end,
            feed,
            feed_mode,
            f_in_force,
            spindle,
            absolute,
            inch,
            arc_absolute,
            tcp,
            frame: nc.frame,
            tool: nc.tool,
            n_word: nc.n_word,
            prev_n: nc.last_n.get(nc.file).copied().flatten(),
            line_groups: nc.line_groups,
            length,
        };
        nc.motions += 1;
        nc.acted = true;
        nc.sink.motion(&rec);
    }
}

/// The program number of a file: its first word if that is `O<n>`.
fn program_number(text: &str) -> Option<u32> {
    let (mut words, mut issues) = (Vec::new(), Vec::new());
    for line in text.split('\n').take(50) {
        lex_line(line, &mut words, &mut issues);
        if let Some(w) = words.first() {
            return (w.letter == b'O' && (0.0..1e8).contains(&w.value) && w.value.fract() == 0.0).then_some(w.value as u32);
        }
    }
    None
}

struct CallFrame {
    file: usize,
    pos: usize,
    line_no: usize,
    start_pos: usize,
    repeats_left: usize,
}

fn body_start(text: &str) -> usize {
    if text.starts_with('\u{feff}') { '\u{feff}'.len_utf8() } else { 0 }
}

/// Read a G-code program in NC mode: `files[0]` is the main program, the other files are
/// subprograms called by `M98 P<n>` (each starting with its `O<n>`). Calls are executed
/// (inlined) in order. Returns the warnings and a summary, or all errors.
pub(crate) fn interpret_nc(
    files: &[crate::nc::SourceFile],
    settings: &NcSettings,
    sink: &mut dyn NcSink,
) -> Result<(Vec<Diagnostic>, NcSummary), Diagnostics> {
    let opts = GcodeOptions {
        chord_tolerance: settings.chord_tolerance,
        arc_centre_absolute: false,
        start_position: Vector3::zeros(),
        default_units_inch: settings.default_inch,
    };
    let Some(main) = files.first() else {
        return Err(Diagnostics(vec![Diagnostic::error(
            "(no file)",
            0,
            0,
            "",
            "no program file given: expected the main program",
        )]));
    };
    if let Some(msg) = check_options(&opts) {
        return Err(Diagnostics(vec![Diagnostic::error(&main.name, 0, 0, "", msg)]));
    }
    let mut summary = NcSummary {
        calls: vec![0; files.len()],
        numbers: files.iter().map(|f| program_number(&f.text)).collect(),
        ..NcSummary::default()
    };
    let mut reader = Reader::new(&main.name, &opts);
    reader.vertices.clear();
    for (i, f) in files.iter().enumerate().skip(1) {
        let text = &f.text[body_start(&f.text)..];
        match summary.numbers[i] {
            None => reader.errors.push(Diagnostic::error(
                &f.name,
                1,
                1,
                text.split('\n').next().unwrap_or(""),
                "a subprogram file must start with its program number: expected O<number> as its first word",
            )),
            Some(n) if summary.numbers[1..i].contains(&Some(n)) => reader.errors.push(Diagnostic::error(
                &f.name,
                1,
                1,
                text.split('\n').next().unwrap_or(""),
                format!("program number O{n} is used by two files: expected one file per subprogram"),
            )),
            Some(_) => {}
        }
    }
    reader.nc = Some(NcState {
        sink,
        settings: *settings,
        file: 0,
        line_start: 0,
        line_end: 0,
        depth: 0,
        feed_mode: FeedMode::PerMinute,
        modal_f: None,
        block_f: None,
        f_count: 0,
        spindle: None,
        css: false,
        frame: 1,
        tcp: false,
        axis: Vector3::z(),
        tool: None,
        last_n: vec![None; files.len()],
        uses_n: false,
        n_word: None,
        line_groups: 0,
        last_end: 0,
        home: false,
        motions: 0,
        call: None,
        ret: false,
        acted: false,
    });
    let mut stack =
        vec![CallFrame { file: 0, pos: body_start(&main.text), line_no: 0, start_pos: body_start(&main.text), repeats_left: 1 }];
    let (mut words, mut issues) = (Vec::new(), Vec::new());
    let mut executed = 0usize;
    while let Some(top) = stack.last_mut() {
        let file = &files[top.file];
        let text = file.text.as_str();
        if top.pos > text.len() {
            if top.file == 0 {
                break;
            }
            if top.repeats_left > 1 {
                top.repeats_left -= 1;
                top.pos = top.start_pos;
                top.line_no = 0;
                continue;
            }
            if reader.warnings.len() < MAX_WARNINGS {
                let msg = format!("subprogram {} ends without M99: taken as the return", file.name);
                reader.warnings.push(Diagnostic::warning(&file.name, top.line_no, 0, "", msg));
            } else {
                reader.dropped_warnings += 1;
            }
            stack.pop();
            if let Some(nc) = reader.nc.as_mut() {
                nc.depth = nc.depth.saturating_sub(1);
            }
            continue;
        }
        let rest = &text[top.pos..];
        let (raw, next) = match rest.find('\n') {
            Some(i) => (&rest[..i], top.pos + i + 1),
            None => (rest, text.len() + 1),
        };
        let line_start = top.pos;
        top.pos = next;
        top.line_no += 1;
        let (file_index, in_main) = (top.file, top.file == 0);
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        reader.file = &file.name;
        reader.line_no = top.line_no;
        reader.line = line;
        executed += 1;
        if executed > MAX_NC_LINES {
            reader.error_at(
                Span::default(),
                format!("more than {MAX_NC_LINES} lines executed (subprogram repeats): expected a shorter program"),
            );
            break;
        }
        if let Some(end_line) = reader.ended {
            if !in_main {
                break;
            }
            if !line.trim().is_empty() && !line.trim_start().starts_with('%') {
                reader.warn_at(Span::default(), format!("text after the program end on line {end_line} is ignored"));
                break;
            }
            continue;
        }
        let (absolute, inch) = (reader.modal.absolute, reader.modal.inch);
        let prev_n = if let Some(nc) = reader.nc.as_mut() {
            nc.file = file_index;
            nc.line_start = line_start;
            nc.line_end = line_start + line.len();
            nc.acted = false;
            nc.last_n.get(file_index).copied().flatten()
        } else {
            None
        };
        lex_line(line, &mut words, &mut issues);
        for issue in &issues {
            reader.report(issue.severity, issue.span, issue.message.clone());
        }
        reader.block(&words);
        if reader.stop {
            break;
        }
        let Some(nc) = reader.nc.as_mut() else { break };
        if nc.acted && in_main {
            let anchor = Anchor {
                line_start,
                line_end: line_start + line.len(),
                line_no: reader.line_no,
                absolute,
                inch,
                n: nc.n_word.map(|n| n.0),
                prev_n,
            };
            summary.first_action.get_or_insert(anchor);
            summary.last_action = Some(anchor);
        }
        if std::mem::take(&mut nc.ret) {
            if let Some(top) = stack.last_mut()
                && top.repeats_left > 1
            {
                top.repeats_left -= 1;
                top.pos = top.start_pos;
                top.line_no = 0;
            } else {
                stack.pop();
                nc.depth = nc.depth.saturating_sub(1);
            }
            continue;
        }
        if let Some((number, repeats, span)) = nc.call.take() {
            let target = summary.numbers.iter().enumerate().skip(1).find(|(_, n)| **n == Some(number)).map(|(i, _)| i);
            match target {
                None => reader.error_at(
                    span,
                    format!("subprogram O{number} is not among the program's files: expected a file starting with O{number}"),
                ),
                Some(_) if stack.len() > MAX_CALL_DEPTH => reader.error_at(
                    span,
                    format!(
                        "subprogram calls nested deeper than {MAX_CALL_DEPTH} levels (or a recursive call): expected fewer levels"
                    ),
                ),
                Some(i) => {
                    nc.depth += 1;
                    summary.calls[i] += repeats;
                    let start = body_start(&files[i].text);
                    stack.push(CallFrame { file: i, pos: start, line_no: 0, start_pos: start, repeats_left: repeats });
                }
            }
        }
    }
    let (uses_n, motions) = reader.nc.as_ref().map_or((false, 0), |nc| (nc.uses_n, nc.motions));
    summary.uses_n = uses_n;
    summary.motions = motions;
    if !reader.errors.is_empty() {
        return Err(Diagnostics(reader.errors));
    }
    let mut warnings = reader.warnings;
    if reader.dropped_warnings > 0 {
        let msg = format!("{} further warnings not shown", reader.dropped_warnings);
        warnings.push(Diagnostic::warning(&main.name, 0, 0, "", msg));
    }
    if reader.ended.is_none()
        && let Some(w) = missing_program_end(&main.name, &main.text)
    {
        warnings.push(w);
    }
    Ok((warnings, summary))
}

/// A warning when the main program `text` (read to its end without `M2`/`M30`/`M99`) does not
/// close with a `%` line either (a `%` that is not also the first line): the file may have been
/// cut short in a transfer, so the last block may be incomplete. Names the last non-blank line.
fn missing_program_end(file: &str, text: &str) -> Option<Diagnostic> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
    let first = lines.next()?;
    let (line_no, last) = lines.last().unwrap_or(first);
    if last.starts_with('%') && line_no != first.0 {
        return None;
    }
    Some(Diagnostic::warning(
        file,
        line_no,
        0,
        last,
        "the program ends without M30, M2 or a closing %: the file may be cut short (its last block incomplete); expected M30 or M2 at the end",
    ))
}

// ---------------------------------------------------------------------------------------------
// Arcs
// ---------------------------------------------------------------------------------------------

/// Centre (in plane coordinates) of the arc from `s` to `e` with signed radius `r` \[m\]:
/// the shorter arc (<= 180 deg) for `r > 0`, the longer for `r < 0`. G3 with `r > 0` has its
/// centre left of the chord s -> e, G2 right; a negative radius swaps the side. A radius short of
/// half the chord by at most `tol` is taken as a half circle.
pub fn centre_from_radius(s: (f64, f64), e: (f64, f64), r: f64, clockwise: bool, tol: f64) -> Result<(f64, f64), String> {
    let (dx, dy) = (e.0 - s.0, e.1 - s.1);
    let d = dx.hypot(dy);
    if !(d.is_finite() && r.is_finite()) {
        return Err("arc geometry out of range: expected finite coordinates".to_owned());
    }
    if d <= 1e-12 {
        return Err("R-form arc ends where it starts: expected I/J/K centre words for a full circle".to_owned());
    }
    if r == 0.0 {
        return Err("arc radius R0: expected a non-zero radius".to_owned());
    }
    let half = d / 2.0;
    let mut h2 = r * r - half * half;
    if h2 < 0.0 {
        if half - r.abs() > tol + 1e-9 * half {
            return Err(format!(
                "arc radius {:.4} mm is smaller than half the distance to the end point: expected |R| >= {:.4} mm",
                r.abs() / MM,
                half / MM
            ));
        }
        h2 = 0.0;
    }
    let h = h2.sqrt();
    let side = if clockwise { -1.0 } else { 1.0 } * if r < 0.0 { -1.0 } else { 1.0 };
    let (ux, uy) = (dx / d, dy / d);
    Ok((s.0 + dx / 2.0 - side * h * uy, s.1 + dy / 2.0 + side * h * ux))
}

/// A circular (or helical) arc ready to be linearized.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    /// Start point \[m\].
    pub start: Vector3<f64>,
    /// End point \[m\] (the last vertex, exactly).
    pub end: Vector3<f64>,
    /// Plane of the arc.
    pub plane: Plane,
    /// Centre in the plane coordinates (first, second axis of [`Plane::axes`]) \[m\].
    pub centre: (f64, f64),
    /// Radius at the start \[m\] (equal to the end radius within the tolerance; interpolated).
    pub radius_start: f64,
    /// Radius at the end \[m\].
    pub radius_end: f64,
    /// Angle of the start point about the centre \[rad\].
    pub angle_start: f64,
    /// Signed sweep \[rad\]: negative clockwise; magnitude in (0, 2 pi].
    pub sweep: f64,
    /// Number of chords.
    pub chords: usize,
}

impl Arc {
    /// The arc from `start` to `end` about `centre` (plane coordinates). End = start (in the
    /// plane) is a full circle. Chords: `n = max(1, ceil(|sweep| / phi))` with the largest chord
    /// angle `phi = 2 acos(1 - tol / r)` (sagitta `r (1 - cos(phi / 2)) = tol`, computed as
    /// `4 asin(sqrt(tol / 2r))`), `r` the larger radius. Errors: zero radius, radii differing by
    /// more than `1e-6 r + tol`, more than [`MAX_CHORDS_PER_ARC`] chords.
    pub fn new(
        start: Vector3<f64>,
        end: Vector3<f64>,
        plane: Plane,
        centre: (f64, f64),
        clockwise: bool,
        tol: f64,
    ) -> Result<Arc, String> {
        let (a, b, _) = plane.axes();
        let (ca, cb) = centre;
        let rs = (start[a] - ca).hypot(start[b] - cb);
        let re = (end[a] - ca).hypot(end[b] - cb);
        if !(rs.is_finite() && re.is_finite()) {
            return Err("arc geometry out of range: expected finite coordinates".to_owned());
        }
        if rs <= 1e-12 || re <= 1e-12 {
            return Err("arc radius is zero (the centre is at the start or end point): check the centre words".to_owned());
        }
        let r = rs.max(re);
        if (rs - re).abs() > 1e-6 * r + tol {
            return Err(format!(
                "arc radius at the start ({:.4} mm) differs from the radius at the end ({:.4} mm): expected the end point on the circle (check the centre words and the end point)",
                rs / MM,
                re / MM
            ));
        }
        let angle_start = (start[b] - cb).atan2(start[a] - ca);
        let chord = (end[a] - start[a]).hypot(end[b] - start[b]);
        let sweep = if chord <= 1e-9 * r {
            if clockwise { -TAU } else { TAU }
        } else {
            let mut d = (end[b] - cb).atan2(end[a] - ca) - angle_start;
            if clockwise && d >= 0.0 {
                d -= TAU;
            } else if !clockwise && d <= 0.0 {
                d += TAU;
            }
            d
        };
        let phi = 4.0 * (tol / (2.0 * r)).sqrt().min(1.0).asin();
        let chords = (sweep.abs() / phi).ceil().max(1.0);
        if chords.is_nan() || chords > MAX_CHORDS_PER_ARC as f64 {
            return Err(format!(
                "arc of radius {:.4} mm needs more than {MAX_CHORDS_PER_ARC} chords for the chord tolerance {} mm: expected a larger chord tolerance",
                r / MM,
                tol / MM
            ));
        }
        Ok(Arc { start, end, plane, centre, radius_start: rs, radius_end: re, angle_start, sweep, chords: chords as usize })
    }

    /// Vertex `k` of `1..=chords` (`chords` gives `end` exactly). The radius and the normal axis
    /// vary linearly with the angle.
    pub fn point(&self, k: usize) -> Vector3<f64> {
        if k >= self.chords {
            return self.end;
        }
        let (a, b, n) = self.plane.axes();
        let t = k as f64 / self.chords as f64;
        let angle = self.angle_start + self.sweep * t;
        let r = self.radius_start + (self.radius_end - self.radius_start) * t;
        let mut p = Vector3::zeros();
        p[a] = self.centre.0 + r * angle.cos();
        p[b] = self.centre.1 + r * angle.sin();
        p[n] = self.start[n] + (self.end[n] - self.start[n]) * t;
        p
    }
}

#[cfg(test)]
mod tests;
