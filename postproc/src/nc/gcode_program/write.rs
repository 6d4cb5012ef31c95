//! G-code writer: text edits for feed edits (set, split, corrected) and placement, in the
//! file's number style, then paging (see the module documentation of [`super`]).

use super::interpret::{self, Group, Motion as GMotion, NcFrame, NcMotion, NcSink, NcSummary, Plane, interpret_nc};
use super::lex;
use super::paging::page;
use super::read::{arc_centre, arc_point, is_full_circle, plane_normal, unit_axis};
use super::settings;
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use crate::nc::text_edit::{TextEdit, apply_edits, line_end_of};
use crate::nc::{FeedEdit, FrameDefinition, FrameId, NcOptions, NcProgram, ProgramEdits, SourceFile, SourceSpan};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use std::collections::BTreeSet;

const MM: f64 = 1e-3;
const INCH: f64 = 25.4e-3;

// ---------------------------------------------------------------------------------------------
// Number style
// ---------------------------------------------------------------------------------------------

/// How a file writes numbers, detected from samples, for the numbers a writer adds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NumberStyle {
    /// Most decimals seen.
    pub decimals: usize,
    /// Trailing zeros are dropped (`12.5` next to `12.125`, or whole numbers as `40.`).
    pub trim: bool,
    /// Whole numbers keep a trailing dot (`40.`).
    pub dot: bool,
    /// Numbers below 1 are written without the leading zero (`.5`).
    pub bare_fraction: bool,
}

impl Default for NumberStyle {
    fn default() -> Self {
        NumberStyle { decimals: 3, trim: true, dot: false, bare_fraction: false }
    }
}

impl NumberStyle {
    /// The style of the numbers in `samples` (their text, sign allowed); `None` without samples.
    pub fn detect<'a>(samples: impl IntoIterator<Item = &'a str>) -> Option<NumberStyle> {
        let (mut n, mut max_dec, mut min_dec) = (0usize, 0usize, usize::MAX);
        let (mut dot, mut bare, mut plain, mut zero_bare) = (false, false, false, false);
        for s in samples {
            let s = s.trim().trim_start_matches(['+', '-']).trim();
            if s.is_empty() {
                continue;
            }
            n += 1;
            match s.find('.') {
                Some(i) => {
                    let d = s.len() - i - 1;
                    if d == 0 {
                        dot = true;
                    }
                    if i == 0 {
                        bare = true;
                    } else if s.starts_with("0.") {
                        zero_bare = true;
                    }
                    max_dec = max_dec.max(d);
                    min_dec = min_dec.min(d);
                }
                None => {
                    plain = true;
                    min_dec = 0;
                }
            }
        }
        if n == 0 {
            return None;
        }
        let trim = dot || plain || min_dec < max_dec || max_dec == 0;
        Some(NumberStyle { decimals: max_dec.min(9), trim, dot, bare_fraction: bare && !zero_bare })
    }

    /// `v` with at least `min_decimals` decimals in this style.
    pub fn format(&self, v: f64, min_decimals: usize) -> String {
        let d = self.decimals.max(min_decimals).min(12);
        self.format_exact(v, d)
    }

    fn format_exact(&self, v: f64, d: usize) -> String {
        let mut s = format!("{v:.d$}");
        if self.trim && s.contains('.') {
            let keep = s.trim_end_matches('0').len();
            s.truncate(keep);
            if s.ends_with('.') && !self.dot {
                s.pop();
            }
        } else if d == 0 && self.dot {
            s.push('.');
        }
        if s.trim_start_matches('-').trim_end_matches('.').chars().all(|c| c == '0' || c == '.') {
            // -0.000 -> 0.000
            s = s.trim_start_matches('-').to_owned();
        }
        if self.bare_fraction {
            if let Some(rest) = s.strip_prefix("0.") {
                s = format!(".{rest}");
            } else if let Some(rest) = s.strip_prefix("-0.") {
                s = format!("-.{rest}");
            }
        }
        if s.is_empty() || s == "." || s == "-" {
            s = "0".to_owned();
        }
        s
    }

    /// A feed: this style's decimals, more if needed for a relative precision of 1e-4 (up to
    /// 12 decimals, for tiny per-revolution feeds at high spindle speeds: a fuzzer finding).
    pub fn format_feed(&self, v: f64) -> String {
        let mut d = self.decimals.min(9);
        while d < 12 {
            let scale = 10f64.powi(d as i32);
            if ((v * scale).round() / scale - v).abs() <= 1e-4 * v.abs() {
                break;
            }
            d += 1;
        }
        self.format_exact(v, d)
    }
}

/// Styles of one G-code program: coordinates, feeds, tool vectors (from the first words).
#[derive(Debug, Clone, Copy)]
struct Styles {
    coord: NumberStyle,
    feed: NumberStyle,
    vector: NumberStyle,
    spaces: bool,
}

fn detect_styles(files: &[SourceFile]) -> Styles {
    let (mut words, mut issues) = (Vec::new(), Vec::new());
    let (mut coord, mut feed, mut vector) = (Vec::new(), Vec::new(), Vec::new());
    let (mut spaced, mut packed) = (0usize, 0usize);
    'files: for f in files {
        for line in f.text.split('\n').take(20_000) {
            let line = line.strip_suffix('\r').unwrap_or(line);
            lex::lex_line(line, &mut words, &mut issues);
            for (i, w) in words.iter().enumerate() {
                let text = line.get(w.span.start + 1..w.span.end).unwrap_or("");
                match w.letter {
                    b'X' | b'Y' | b'Z' if coord.len() < 400 => coord.push(text),
                    b'F' if feed.len() < 100 => feed.push(text),
                    b'I' | b'J' | b'K' if vector.len() < 100 => vector.push(text),
                    _ => {}
                }
                if i > 0 {
                    let prev = words[i - 1].span.end;
                    if line.as_bytes().get(prev).is_some_and(|c| *c == b' ' || *c == b'\t') {
                        spaced += 1;
                    } else if prev == w.span.start {
                        packed += 1;
                    }
                }
            }
            if coord.len() >= 400 && feed.len() >= 100 {
                break 'files;
            }
        }
    }
    let coord_style = NumberStyle::detect(coord.iter().copied()).unwrap_or_default();
    let feed_style = NumberStyle::detect(feed.iter().copied()).unwrap_or(NumberStyle { decimals: 0, ..coord_style });
    let vector_style = NumberStyle::detect(vector.iter().copied()).unwrap_or(coord_style);
    Styles { coord: coord_style, feed: feed_style, vector: vector_style, spaces: spaced >= packed }
}

// ---------------------------------------------------------------------------------------------
// Shared writer helpers (also used by the APT writer)
// ---------------------------------------------------------------------------------------------

/// An error of a rewrite at a byte offset of a file.
pub(crate) fn error_at(files: &[SourceFile], file: usize, offset: usize, message: impl Into<String>) -> Diagnostic {
    match files.get(file) {
        Some(f) => Diagnostic::at_offset(Severity::Error, &f.name, &f.text, offset, message),
        None => Diagnostic::error("(unknown file)", 0, 0, "", message),
    }
}

/// Check a split's segments: fractions increasing in (0, 1], the last 1, feeds positive.
pub(crate) fn check_segments(segments: &[crate::nc::FeedSegment]) -> Result<(), String> {
    if segments.is_empty() {
        return Err("split without segments: expected at least one segment ending at fraction 1".into());
    }
    let mut last = 0.0;
    for s in segments {
        if !(s.end_fraction > last && s.end_fraction <= 1.0 + 1e-12) {
            return Err(format!("split fractions must increase within (0, 1]: got {} after {last}", s.end_fraction));
        }
        if !(s.feed.is_finite() && s.feed > 0.0) {
            return Err(format!("split feed {} m/s: expected a positive finite feed", s.feed));
        }
        last = s.end_fraction;
    }
    if (last - 1.0).abs() > 1e-9 {
        return Err(format!("the last split segment ends at fraction {last}: expected 1"));
    }
    Ok(())
}

/// The number of a block's `G2`/`G3` word (byte range in `line`, comments skipped), if it has
/// one.
fn arc_code_word(line: &str) -> Option<(usize, usize)> {
    let b = line.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'(' => {
                while i < b.len() && b[i] != b')' {
                    i += 1;
                }
            }
            b';' => return None,
            b'G' | b'g' => {
                let mut j = i + 1;
                while j < b.len() && b[j] == b' ' {
                    j += 1;
                }
                let start = j;
                while j < b.len() && b[j].is_ascii_digit() {
                    j += 1;
                }
                let digits = line.get(start..j).unwrap_or("");
                let plain = j >= b.len() || b[j] != b'.';
                if plain && matches!(digits.trim_start_matches('0'), "2" | "3") {
                    return Some((start, j));
                }
                i = j.max(i + 1);
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    None
}

/// Unit vector between `a` and `b` at `t` (slerp; `a` if they are opposite).
pub(crate) fn slerp_axis(a: &Vector3<f64>, b: &Vector3<f64>, t: f64) -> Vector3<f64> {
    let (ua, ub) = (unit_axis(a), unit_axis(b));
    match UnitQuaternion::rotation_between(&ua, &ub) {
        Some(q) => {
            let q = UnitQuaternion::identity().slerp(&q, t);
            (q * ua).into_inner()
        }
        None => ua.into_inner(),
    }
}

/// Whether a rotation is the identity (within 1e-9 rad).
pub(crate) fn no_rotation(r: &UnitQuaternion<f64>) -> bool {
    r.angle() < 1e-9
}

/// N numbers for `count` new blocks before a block numbered `next` after one numbered `prev`:
/// evenly spaced in the gap, if there is room; `None` otherwise.
pub(super) fn gap_numbers(prev: Option<f64>, next: Option<f64>, count: usize) -> Option<Vec<u64>> {
    let next = next?;
    let prev = prev.unwrap_or(0.0);
    if count == 0 || prev.fract() != 0.0 || next.fract() != 0.0 || prev < 0.0 || next > 1e12 {
        return None;
    }
    let (p, n) = (prev as u64, next as u64);
    if n <= p || n - p - 1 < count as u64 {
        return None;
    }
    let step = (n - p) / (count as u64 + 1);
    Some((1..=count as u64).map(|j| p + step * j).collect())
}

/// Whether a program jumps to block numbers (`GOTO n`, `M99 P n`, `M97 P n`), which a
/// renumbering would break.
pub(super) fn refers_to_block_numbers(text: &str) -> bool {
    let upper = text.to_ascii_uppercase();
    upper.contains("GOTO")
        || upper.contains("M97")
        || upper.match_indices("M99").any(|(i, _)| upper[i + 3..].trim_start().starts_with('P'))
}

/// The byte range of a block's N-word digits in `line` (after indentation and a block delete
/// `/` or `/n`), if the block starts with one.
fn leading_n_digits(line: &str) -> Option<(usize, usize)> {
    let b = line.as_bytes();
    let mut i = b.iter().take_while(|c| c.is_ascii_whitespace()).count();
    if b.get(i) == Some(&b'/') {
        i += 1;
        i += usize::from(b.get(i).is_some_and(u8::is_ascii_digit));
        i += b[i..].iter().take_while(|c| **c == b' ' || **c == b'\t').count();
    }
    if !b.get(i).is_some_and(|c| c.eq_ignore_ascii_case(&b'N')) {
        return None;
    }
    let digits = b[i + 1..].iter().take_while(|c| c.is_ascii_digit()).count();
    (digits > 0).then_some((i + 1, i + 1 + digits))
}

/// `text` with its block numbers renumbered in order: the first keeps its number, each next
/// numbered block takes the previous one plus the step the file `original` numbers its blocks
/// with (its most frequent positive step, the larger on a tie, else 1); zero padding is kept. Unnumbered blocks
/// stay unnumbered.
pub(super) fn renumber_blocks(original: &str, text: &str) -> String {
    let numbers = |t: &str| -> Vec<u64> {
        t.split_inclusive('\n').filter_map(|l| leading_n_digits(l).and_then(|(a, b)| l[a..b].parse().ok())).collect()
    };
    let old = numbers(original);
    let mut steps: std::collections::BTreeMap<u64, usize> = std::collections::BTreeMap::new();
    for w in old.windows(2) {
        if w[1] > w[0] {
            *steps.entry(w[1] - w[0]).or_default() += 1;
        }
    }
    let step = steps.iter().max_by_key(|(s, n)| (**n, **s)).map_or(1, |(s, _)| *s);
    let mut next: Option<u64> = None;
    let mut out = String::with_capacity(text.len() + text.len() / 50);
    for l in text.split_inclusive('\n') {
        match leading_n_digits(l) {
            Some((a, b)) => {
                let own: u64 = l[a..b].parse().unwrap_or(0);
                let n = next.unwrap_or(own);
                next = Some(n + step);
                let width = if b - a > 1 && l.as_bytes()[a] == b'0' { b - a } else { 0 };
                out.push_str(&l[..a]);
                out.push_str(&format!("{n:0width$}"));
                out.push_str(&l[b..]);
            }
            None => out.push_str(l),
        }
    }
    out
}

/// The text of an N word like the block's own (zero padding kept).
pub(super) fn n_text(number: u64, own: Option<&str>) -> String {
    match own {
        Some(t) if t.len() > 1 && t.starts_with('0') => format!("N{number:0w$}", w = t.len()),
        _ => format!("N{number}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

fn unit_of(inch: bool) -> f64 {
    if inch { INCH } else { MM }
}

fn coord_precision(inch: bool) -> usize {
    if inch { 4 } else { 3 }
}

const XYZ: [u8; 3] = [b'X', b'Y', b'Z'];
const IJK: [u8; 3] = [b'I', b'J', b'K'];

fn bit(g: Group) -> u16 {
    1 << (g as u16)
}

/// A feed number in the output: an original one (file, byte range) or a new text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum FText {
    /// Original text.
    Orig(usize, usize, usize),
    /// Written by the rewrite.
    New(String),
}

/// The text of an [`FText`].
pub(crate) fn ftext<'a>(files: &'a [SourceFile], t: &'a FText) -> &'a str {
    match t {
        FText::Orig(f, a, b) => files.get(*f).and_then(|x| x.text.get(*a..*b)).unwrap_or(""),
        FText::New(s) => s,
    }
}

/// The F the output has in force: its number as written and the units of its block (the value
/// a reader takes), `None` before the first.
type FOut = Option<(FText, bool)>;

/// How the placement edit is written.
#[derive(Debug, Clone, Copy)]
enum Place {
    None,
    /// Work offsets: the program's G10 L2 values move by `delta`, offsets the program does not
    /// define become `new` [m].
    Offsets {
        delta: Vector3<f64>,
        new: Vector3<f64>,
    },
    /// Targets transformed: `d = new * old^-1` in the base; frames the program does not define
    /// are `old`.
    Targets {
        d: Isometry3<f64>,
        old: Isometry3<f64>,
    },
}

/// A word's letter, its new number and the range of its present number (`None`: appended).
type WordSet = (u8, String, Option<(usize, usize)>);

/// New word values of one block: replaced in place, or appended after its last word.
#[derive(Debug, Default)]
struct LineWords {
    sets: Vec<WordSet>,
}

impl LineWords {
    fn set(&mut self, letter: u8, text: String, existing: Option<(usize, usize)>) {
        match self.sets.iter_mut().find(|x| x.0 == letter) {
            Some(x) => {
                x.1 = text;
                x.2 = existing.or(x.2);
            }
            None => self.sets.push((letter, text, existing)),
        }
    }
}

fn letter_rank(l: u8) -> usize {
    b"XYZIJKRF".iter().position(|&c| c == l).unwrap_or(8)
}

/// The motion's geometry as it will be written (after a placement transform).
#[derive(Debug, Clone)]
struct OutGeom {
    start: Vector3<f64>,
    end: Vector3<f64>,
    axis_start: Vector3<f64>,
    axis_end: Vector3<f64>,
    arc: Option<interpret::Arc>,
}

struct Writer<'p> {
    files: &'p [SourceFile],
    edits: &'p ProgramEdits,
    frames: &'p [FrameDefinition],
    options: &'p NcOptions,
    styles: Styles,
    eol: Vec<&'static str>,
    out: Vec<TextEdit>,
    errors: Vec<Diagnostic>,
    cur: FOut,
    pending: Option<interpret::FeedWord>,
    place: Place,
    used_frames: BTreeSet<u32>,
    out_vec: Vector3<f64>,
    /// After a corrected move: the written end (output frame) when it differs from the
    /// original end, which later G90 blocks must not take from the modal state.
    moved: Option<Vector3<f64>>,
    /// Files whose N words are renumbered after writing: new blocks found no room in the gap
    /// between two block numbers ([`renumber_blocks`]).
    renumber: BTreeSet<usize>,
}

impl NcSink for Writer<'_> {
    fn feed_word(&mut self, f: &interpret::FeedWord) {
        self.pending = Some(*f);
        self.cur = Some((FText::Orig(f.file, f.start, f.end), f.inch));
    }

    fn motion(&mut self, m: &NcMotion) {
        self.used_frames.insert(m.frame);
        let mut words = LineWords::default();
        let mut before = String::new();
        let edit = self.edits.feeds.get(&m.index);
        let result = self
            .output_geometry(m, &mut words)
            .and_then(|g| match edit {
                Some(FeedEdit::Corrected(_)) => Ok(g),
                _ => self.after_moved(m, &g, edit.is_some(), &mut words).map(|()| g),
            })
            .and_then(|g| match edit {
                None => {
                    self.settle_feed(m, None, false, &mut words);
                    Ok(())
                }
                Some(FeedEdit::Set(v)) => self.set_feed(m, *v, &mut words),
                Some(FeedEdit::Split(segments)) => self.split(m, &g, segments, &mut words, &mut before),
                Some(FeedEdit::Corrected(segments)) => self.corrected(m, &g, segments, &mut words, &mut before),
            });
        match result {
            Ok(()) => self.flush(m.file, m.line_start, m.words_end, words, before),
            Err(msg) if self.errors.len() < interpret::MAX_ERRORS => {
                self.errors.push(error_at(self.files, m.file, m.line_start, format!("motion {}: {msg}", m.index)))
            }
            Err(_) => {}
        }
    }

    fn frame(&mut self, f: &NcFrame) {
        if let Place::Offsets { delta, .. } = self.place {
            let mut words = LineWords::default();
            let unit = unit_of(f.inch);
            let v = f.offset + delta;
            for k in 0..3 {
                words.set(XYZ[k], self.styles.coord.format(v[k] / unit, coord_precision(f.inch)), f.axis_words[k]);
            }
            self.flush(f.file, f.line_start, f.words_end, words, String::new());
        }
    }
}

impl<'p> Writer<'p> {
    fn new(program: &'p NcProgram, edits: &'p ProgramEdits, options: &'p NcOptions) -> Self {
        let place = match &edits.placement {
            None => Place::None,
            Some(p) => {
                let plain =
                    no_rotation(&p.new_frame.rotation) && (program.frames.is_empty() || no_rotation(&p.old_frame.rotation));
                if plain {
                    Place::Offsets {
                        delta: p.new_frame.translation.vector - p.old_frame.translation.vector,
                        new: p.new_frame.translation.vector,
                    }
                } else {
                    Place::Targets { d: p.new_frame * p.old_frame.inverse(), old: p.old_frame }
                }
            }
        };
        Writer {
            files: &program.files,
            edits,
            frames: &program.frames,
            options,
            styles: detect_styles(&program.files),
            eol: program.files.iter().map(|f| line_end_of(&f.text)).collect(),
            out: Vec::new(),
            errors: Vec::new(),
            cur: None,
            pending: None,
            place,
            used_frames: BTreeSet::new(),
            out_vec: Vector3::z(),
            moved: None,
            renumber: BTreeSet::new(),
        }
    }

    /// N numbers for the `count` blocks a split of `m` inserts before `m`'s own block: in the
    /// gap before it ([`gap_numbers`]); where there is no room and the file's blocks are not
    /// jump targets ([`refers_to_block_numbers`]), `m`'s own number for each, and the file is
    /// renumbered after writing ([`renumber_blocks`]); else none (the new blocks unnumbered).
    fn split_numbers(&mut self, m: &NcMotion, count: usize) -> Option<Vec<u64>> {
        let own = m.n_word.map(|w| w.0)?;
        gap_numbers(m.prev_n, Some(own), count).or_else(|| {
            let file = self.files.get(m.file)?;
            if own.fract() != 0.0 || own < 0.0 || refers_to_block_numbers(&file.text) {
                return None;
            }
            self.renumber.insert(m.file);
            Some(vec![own as u64; count])
        })
    }

    /// Whether the output's F in force is `want` (same number text and units).
    fn cur_is(&self, want: &(FText, bool)) -> bool {
        self.cur.as_ref().is_some_and(|c| c.1 == want.1 && ftext(self.files, &c.0) == ftext(self.files, &want.0))
    }

    fn sep(&self) -> &'static str {
        if self.styles.spaces { " " } else { "" }
    }

    fn text(&self, file: usize, start: usize, end: usize) -> &'p str {
        self.files.get(file).and_then(|f| f.text.get(start..end)).unwrap_or("")
    }

    fn coord(&self, v: f64, inch: bool) -> String {
        self.styles.coord.format(v / unit_of(inch), coord_precision(inch))
    }

    /// The transform of targets in work offset `frame` (in that frame), if targets move.
    fn transform(&self, frame: u32) -> Option<Isometry3<f64>> {
        match &self.place {
            Place::Targets { d, old } => {
                let p = self.frames.iter().find(|f| f.id == FrameId::Number(frame)).map_or(*old, |f| f.pose);
                Some(p.inverse() * d * p)
            }
            _ => None,
        }
    }

    /// The geometry to write; under a target transform also the words that change.
    fn output_geometry(&mut self, m: &NcMotion, words: &mut LineWords) -> Result<OutGeom, String> {
        let same = OutGeom { start: m.start, end: m.end, axis_start: m.axis_start, axis_end: m.axis_end, arc: m.arc };
        let Some(t) = self.transform(m.frame) else { return Ok(same) };
        let r = t.rotation;
        let p = |v: &Vector3<f64>| t.transform_point(&Point3::from(*v)).coords;
        if !m.tcp && (r * Vector3::z() - Vector3::z()).norm() > 1e-9 {
            return Err("the new placement tilts the tool axis, which a 3-axis block cannot follow: expected a rotation about Z only, or tool vectors (G43.5 I J K)".into());
        }
        let (s, e) = (p(&m.start), p(&m.end));
        let arc = match &m.arc {
            None => None,
            Some(a) => {
                let n = plane_normal(a.plane);
                if (r * n - n).norm() > 1e-9 {
                    return Err("an arc in its plane (G17/G18/G19) cannot follow a rotation that tilts the plane: expected a rotation about the plane normal".into());
                }
                let (pa, pb, _) = a.plane.axes();
                let c = p(&arc_centre(a));
                let moved = interpret::Arc {
                    start: s,
                    end: e,
                    centre: (c[pa], c[pb]),
                    angle_start: (s[pb] - c[pb]).atan2(s[pa] - c[pa]),
                    ..*a
                };
                if m.r_word.is_none() && (m.ijk_words[pa].is_some() || m.ijk_words[pb].is_some()) {
                    let (u, v) = if m.arc_absolute { (c[pa], c[pb]) } else { (c[pa] - s[pa], c[pb] - s[pb]) };
                    words.set(IJK[pa], self.coord(u, m.inch), m.ijk_words[pa]);
                    words.set(IJK[pb], self.coord(v, m.inch), m.ijk_words[pb]);
                }
                Some(moved)
            }
        };
        if m.absolute {
            for k in 0..3 {
                let v = self.coord(e[k], m.inch);
                if m.axis_words[k].is_some() || v != self.coord(s[k], m.inch) {
                    words.set(XYZ[k], v, m.axis_words[k]);
                }
            }
        } else {
            let d = r * (m.end - m.start);
            for k in 0..3 {
                let v = self.coord(d[k], m.inch);
                if m.axis_words[k].is_some() || v != self.coord(0.0, m.inch) {
                    words.set(XYZ[k], v, m.axis_words[k]);
                }
            }
        }
        let (axis_start, axis_end) = (r * m.axis_start, r * m.axis_end);
        if m.tcp && m.arc.is_none() {
            let f = |x: f64| self.styles.vector.format(x, 6);
            let has = m.ijk_words.iter().any(Option::is_some);
            let changed = (0..3).any(|k| f(self.out_vec[k]) != f(axis_end[k]));
            if has || changed {
                for k in 0..3 {
                    words.set(IJK[k], f(axis_end[k]), m.ijk_words[k]);
                }
            }
            self.out_vec = axis_end;
        } else if !m.tcp {
            self.out_vec = Vector3::z();
        }
        Ok(OutGeom { start: s, end: e, axis_start, axis_end, arc })
    }

    /// The F number for a TCP feed `v` [m/s] over `length` [m] in the block's feed mode.
    fn feed_text(&self, m: &NcMotion, v: f64, length: f64) -> Result<String, String> {
        let value = match m.feed_mode {
            interpret::FeedMode::PerMinute => v * 60.0 / unit_of(m.inch),
            interpret::FeedMode::PerRevolution => v * 60.0 / (m.spindle.unwrap_or(0.0) * unit_of(m.inch)),
            interpret::FeedMode::InverseTime => {
                if length <= 1e-15 {
                    return Err("an inverse-time (G93) feed needs a move of non-zero length".into());
                }
                let per_second = v / length;
                if self.options.g93 == crate::nc::InverseTimeUnit::PerSecond { per_second } else { per_second * 60.0 }
            }
        };
        if !(value.is_finite() && value > 0.0) {
            return Err(format!("feed {v} m/s gives F = {value}: expected a positive finite feed"));
        }
        // In the style of the F in force, the number the edit replaces (`F800` stays without a
        // dot next to `F1200.`), else the file's.
        let style = m.f_in_force.and_then(|f| NumberStyle::detect([self.text(f.file, f.start, f.end)]));
        Ok(style.unwrap_or(self.styles.feed).format_feed(value))
    }

    /// The original F word `f` written again on a block of motion `m`.
    fn restore_text(&self, m: &NcMotion, f: &interpret::FeedWord) -> String {
        if f.inch == m.inch {
            self.text(f.file, f.start, f.end).to_owned()
        } else {
            self.styles.feed.format_feed(f.value * unit_of(f.inch) / unit_of(m.inch))
        }
    }

    /// The pending F word is used first by `m`: replace it with `text` if allowed (and written in
    /// the motion's units and feed mode).
    fn consume_pending(&mut self, m: &NcMotion, text: Option<&str>, replace: bool, words: &mut LineWords) -> bool {
        let Some(fin) = m.f_in_force else { return false };
        let Some(p) = self.pending.take() else { return false };
        let ok = replace && p.index == fin.index && p.inch == m.inch && p.mode == m.feed_mode;
        let Some(text) = text.filter(|_| ok) else { return false };
        if p.file == m.file && p.line_start == m.line_start {
            words.set(b'F', text.to_owned(), Some((p.start, p.end)));
        } else {
            self.out.push(TextEdit {
                span: SourceSpan { file: p.file, start: p.start, end: p.end, line: p.line_no },
                text: text.to_owned(),
            });
        }
        self.cur = Some((FText::New(text.to_owned()), m.inch));
        true
    }

    /// Make the F in force before `m`'s block what it should be: `desired` (a new number) or the
    /// original F in force.
    fn settle_feed(&mut self, m: &NcMotion, desired: Option<String>, replace: bool, words: &mut LineWords) {
        if m.kind == GMotion::Rapid {
            return;
        }
        let Some(fin) = m.f_in_force else { return };
        self.consume_pending(m, desired.as_deref(), replace, words);
        if m.feed_mode == interpret::FeedMode::InverseTime {
            return;
        }
        let want = match &desired {
            Some(t) => (FText::New(t.clone()), m.inch),
            None => (FText::Orig(fin.file, fin.start, fin.end), fin.inch),
        };
        if !self.cur_is(&want) {
            let text = match desired {
                Some(t) => t,
                None => self.restore_text(m, &fin),
            };
            words.set(b'F', text, None);
            self.cur = Some(want);
        }
    }

    fn set_feed(&mut self, m: &NcMotion, v: f64, words: &mut LineWords) -> Result<(), String> {
        if m.kind == GMotion::Rapid {
            return Err("a rapid (G0) move has no feed to set: expected a G1, G2 or G3 move".into());
        }
        let text = self.feed_text(m, v, m.length)?;
        self.settle_feed(m, Some(text), true, words);
        Ok(())
    }

    /// An uncorrected block after a corrected move: under G90 write the axes the block takes
    /// from the modal state, whose written value the correction moved.
    fn after_moved(&mut self, m: &NcMotion, g: &OutGeom, edited: bool, words: &mut LineWords) -> Result<(), String> {
        let Some(w) = self.moved.take() else { return Ok(()) };
        if m.home {
            return Ok(());
        }
        if !m.absolute {
            return Err("an incremental (G91) block after a corrected move would carry the correction: expected G90".into());
        }
        if g.arc.is_some() || edited {
            return Err("this arc or split move starts where the previous corrected move ends, not at its programmed start: expected it corrected too".into());
        }
        if (g.end - g.start).norm() <= 1e-12 {
            // A move of zero length (a reorientation) stays at the corrected point.
            for k in 0..3 {
                let v = self.coord(w[k], m.inch);
                if m.axis_words[k].is_some() {
                    words.set(XYZ[k], v, m.axis_words[k]);
                }
            }
            self.moved = Some(w);
            return Ok(());
        }
        for k in 0..3 {
            let v = self.coord(g.end[k], m.inch);
            if m.axis_words[k].is_none() && v != self.coord(w[k], m.inch) {
                words.set(XYZ[k], v, None);
            }
        }
        Ok(())
    }

    /// `FeedEdit::Corrected`: straight blocks to the corrected points (module doc).
    fn corrected(
        &mut self,
        m: &NcMotion,
        g: &OutGeom,
        segments: &[crate::nc::CorrectedSegment],
        words: &mut LineWords,
        before: &mut String,
    ) -> Result<(), String> {
        crate::nc::check_corrected_segments(segments)?;
        if m.kind == GMotion::Rapid || m.home {
            return Err("a rapid (G0, G28, G30) move cannot be corrected: expected a G1, G2 or G3 move".into());
        }
        if !m.absolute {
            return Err(
                "an incremental (G91) move cannot be corrected (the later increments would carry the correction): expected G90"
                    .into(),
            );
        }
        if m.line_groups & (bit(Group::CutterComp) | bit(Group::ToolLength) | bit(Group::NonModal)) != 0 {
            return Err(
                "the block starts or ends compensation (G40-G42, G43-G49) or is non-modal: expected a plain G1, G2 or G3 block"
                    .into(),
            );
        }
        let rot = self.transform(m.frame).map_or_else(UnitQuaternion::identity, |t| t.rotation);
        let point = |f: f64| match &g.arc {
            Some(a) => arc_point(a, f),
            None => g.start + (g.end - g.start) * f,
        };
        let axis_at = |f: f64| if g.arc.is_some() { g.axis_end } else { slerp_axis(&g.axis_start, &g.axis_end, f) };
        let n = segments.len();
        let line = self.text(m.file, m.line_start, m.line_end);
        let sep = self.sep();
        let eol = self.eol.get(m.file).copied().unwrap_or("\n");
        let numbers = self.split_numbers(m, n - 1);
        let own_n = m.n_word.map(|w| self.text(m.file, w.1, w.2));
        let trimmed = line.trim_start();
        let prefix = match trimmed.strip_prefix('/') {
            Some(rest) => {
                let digit = rest.as_bytes().first().is_some_and(u8::is_ascii_digit);
                let len = line.len() - trimmed.len() + 1 + usize::from(digit);
                format!("{}{}", line.get(..len).unwrap_or("/"), sep)
            }
            None => String::new(),
        };
        let mut modal = Vec::new();
        let groups = m.line_groups;
        if groups & bit(Group::Units) != 0 {
            modal.push(if m.inch { "G20" } else { "G21" });
        }
        if groups & bit(Group::Distance) != 0 {
            modal.push("G90");
        }
        if groups & bit(Group::FeedMode) != 0 {
            modal.push(m.feed_mode.code());
        }
        if groups & bit(Group::WorkOffset) != 0 {
            modal.push(
                ["G54", "G55", "G56", "G57", "G58", "G59"].get(m.frame.saturating_sub(1) as usize).copied().unwrap_or("G54"),
            );
        }
        let vector = self.styles.vector;
        let fv = |x: f64| vector.format(x, 6);
        let mut prev_point = self.moved.take().unwrap_or(g.start);
        let mut last_text = String::new();
        let mut end = g.end;
        let mut end_axis = g.axis_end;
        for (j, seg) in segments.iter().enumerate() {
            let f = seg.end_fraction.min(1.0);
            let p = point(f) + rot * seg.correction.translation;
            let axis = rot * seg.correction.rotation * rot.inverse() * axis_at(f);
            let text = self.feed_text(m, seg.feed, (p - prev_point).norm())?;
            if j == n - 1 {
                last_text = text;
                end = p;
                end_axis = axis;
                break;
            }
            let mut parts: Vec<String> = Vec::new();
            if let Some(nums) = &numbers
                && let Some(num) = nums.get(j)
            {
                parts.push(n_text(*num, own_n));
            }
            if j == 0 {
                parts.extend(modal.iter().map(|c| (*c).to_owned()));
            }
            parts.push("G1".to_owned());
            for k in 0..3 {
                let v = self.coord(p[k], m.inch);
                if v != self.coord(prev_point[k], m.inch) {
                    parts.push(format!("{}{v}", XYZ[k] as char));
                }
            }
            if m.tcp && (0..3).any(|k| fv(axis[k]) != fv(self.out_vec[k])) {
                for k in 0..3 {
                    parts.push(format!("{}{}", IJK[k] as char, fv(axis[k])));
                }
                self.out_vec = axis;
            }
            parts.push(format!("F{text}"));
            before.push_str(&prefix);
            before.push_str(&parts.join(sep));
            before.push_str(eol);
            self.cur = Some((FText::New(text), m.inch));
            prev_point = p;
        }
        // The original block is the last piece, to the corrected end.
        if let Some(a) = &g.arc {
            let _ = a;
            let Some((ra, rb)) = m.target_range else {
                return Err("internal: an arc block without axis words".into());
            };
            if let Some(fw) = m.f_in_force
                && fw.file == m.file
                && fw.start >= ra
                && fw.end <= rb
            {
                return Err("the F word stands between the arc's axis words: expected F after them to correct the arc".into());
            }
            words.sets.retain(|w| !b"XYZIJKR".contains(&w.0));
            let mut axes = Vec::new();
            for k in 0..3 {
                let v = self.coord(end[k], m.inch);
                if m.axis_words[k].is_some() || v != self.coord(prev_point[k], m.inch) {
                    axes.push(format!("{}{v}", XYZ[k] as char));
                }
            }
            if axes.is_empty() {
                axes.push(format!("X{}", self.coord(end[0], m.inch)));
            }
            self.out.push(TextEdit { span: SourceSpan { file: m.file, start: ra, end: rb, line: 0 }, text: axes.join(sep) });
            match arc_code_word(line) {
                Some((a, b)) => self.out.push(TextEdit {
                    span: SourceSpan { file: m.file, start: m.line_start + a, end: m.line_start + b, line: 0 },
                    text: "1".into(),
                }),
                None => self
                    .out
                    .push(TextEdit { span: SourceSpan { file: m.file, start: ra, end: ra, line: 0 }, text: format!("G1{sep}") }),
            }
        } else {
            for k in 0..3 {
                let v = self.coord(end[k], m.inch);
                if m.axis_words[k].is_some() || v != self.coord(prev_point[k], m.inch) {
                    words.set(XYZ[k], v, m.axis_words[k]);
                }
            }
            if m.tcp {
                let has = m.ijk_words.iter().any(Option::is_some);
                if has || (0..3).any(|k| fv(end_axis[k]) != fv(self.out_vec[k])) {
                    for k in 0..3 {
                        words.set(IJK[k], fv(end_axis[k]), m.ijk_words[k]);
                    }
                }
            }
        }
        if m.tcp {
            self.out_vec = end_axis;
        }
        if (0..3).any(|k| self.coord(end[k], m.inch) != self.coord(g.end[k], m.inch)) {
            self.moved = Some(end);
        }
        self.last_segment_feed(m, last_text, words)
    }

    /// The original block ends the last segment of a split or corrected move: its F word becomes
    /// the last segment's feed `last_text` (or a pending feed edit on its line takes it).
    fn last_segment_feed(&mut self, m: &NcMotion, last_text: String, words: &mut LineWords) -> Result<(), String> {
        let on_line = self.pending.is_some_and(|p| p.file == m.file && p.line_start == m.line_start);
        let replaced = self.consume_pending(m, Some(&last_text), on_line, words);
        if m.feed_mode == interpret::FeedMode::InverseTime && !replaced {
            // G93 blocks carry their own F.
            return Err("internal: the G93 block has no F word of its own".into());
        }
        let want = (FText::New(last_text.clone()), m.inch);
        if !replaced && !self.cur_is(&want) {
            words.set(b'F', last_text, None);
            self.cur = Some(want);
        }
        Ok(())
    }

    fn split(
        &mut self,
        m: &NcMotion,
        g: &OutGeom,
        segments: &[crate::nc::FeedSegment],
        words: &mut LineWords,
        before: &mut String,
    ) -> Result<(), String> {
        check_segments(segments)?;
        if m.kind == GMotion::Rapid || m.home {
            return Err("a rapid (G0, G28, G30) move has no feed to split: expected a G1, G2 or G3 move".into());
        }
        if m.line_groups & (bit(Group::CutterComp) | bit(Group::ToolLength) | bit(Group::NonModal)) != 0 {
            return Err("the block starts or ends compensation (G40-G42, G43-G49) or is non-modal: splitting it would change the compensated path".into());
        }
        if g.arc.as_ref().is_some_and(is_full_circle) {
            return Err("a full circle cannot be split: expected an arc below 360 degrees".into());
        }
        if m.length <= 1e-12 {
            return Err("a move of zero length cannot be split".into());
        }
        let n = segments.len();
        let numbers = self.split_numbers(m, n - 1);
        let line = self.text(m.file, m.line_start, m.line_end);
        let sep = self.sep();
        let eol = self.eol.get(m.file).copied().unwrap_or("\n");
        let prec = coord_precision(m.inch);
        let unit = unit_of(m.inch);
        let d = self.styles.coord.decimals.max(prec);
        let tick = unit * 10f64.powi(-(d as i32));
        let ticks = |v: f64| (v / tick).round() as i64;
        let tick_text = |t: i64| self.styles.coord.format(t as f64 * 10f64.powi(-(d as i32)), d);
        let point = |f: f64| match &g.arc {
            Some(a) => arc_point(a, f),
            None => g.start + (g.end - g.start) * f,
        };
        let own_n = m.n_word.map(|w| self.text(m.file, w.1, w.2));
        let trimmed = line.trim_start();
        let prefix = match trimmed.strip_prefix('/') {
            Some(rest) => {
                let digit = rest.as_bytes().first().is_some_and(u8::is_ascii_digit);
                let len = line.len() - trimmed.len() + 1 + usize::from(digit);
                format!("{}{}", line.get(..len).unwrap_or("/"), sep)
            }
            None => String::new(),
        };
        let code = match m.kind {
            GMotion::Arc { clockwise: true } => "G2",
            GMotion::Arc { clockwise: false } => "G3",
            _ => "G1",
        };
        let mut modal = Vec::new();
        let groups = m.line_groups;
        if groups & bit(Group::Units) != 0 {
            modal.push(if m.inch { "G20" } else { "G21" });
        }
        if groups & bit(Group::Distance) != 0 {
            modal.push(if m.absolute { "G90" } else { "G91" });
        }
        if groups & bit(Group::ArcDistance) != 0 {
            modal.push(if m.arc_absolute { "G90.1" } else { "G91.1" });
        }
        if groups & bit(Group::FeedMode) != 0 {
            modal.push(m.feed_mode.code());
        }
        if groups & bit(Group::WorkOffset) != 0 {
            modal.push(
                ["G54", "G55", "G56", "G57", "G58", "G59"].get(m.frame.saturating_sub(1) as usize).copied().unwrap_or("G54"),
            );
        }
        if groups & bit(Group::Plane) != 0
            && let Some(a) = &g.arc
        {
            modal.push(match a.plane {
                Plane::Xy => "G17",
                Plane::Zx => "G18",
                Plane::Yz => "G19",
            });
        }
        let mut prev_f = 0.0;
        let mut prev_point = g.start;
        let mut prev_rel = [0i64; 3];
        let mut last_text = String::new();
        for (j, seg) in segments.iter().enumerate() {
            let f = seg.end_fraction.min(1.0);
            let text = self.feed_text(m, seg.feed, m.length * (f - prev_f))?;
            if j == n - 1 {
                last_text = text;
                break;
            }
            let p = point(f);
            let mut parts: Vec<String> = Vec::new();
            if let Some(nums) = &numbers
                && let Some(num) = nums.get(j)
            {
                parts.push(n_text(*num, own_n));
            }
            if j == 0 {
                parts.extend(modal.iter().map(|c| (*c).to_owned()));
            }
            parts.push(code.to_owned());
            for k in 0..3 {
                if m.absolute {
                    let v = self.coord(p[k], m.inch);
                    if v != self.coord(prev_point[k], m.inch) {
                        parts.push(format!("{}{v}", XYZ[k] as char));
                    }
                } else {
                    let rel = ticks(p[k] - g.start[k]);
                    if rel != prev_rel[k] {
                        parts.push(format!("{}{}", XYZ[k] as char, tick_text(rel - prev_rel[k])));
                    }
                    prev_rel[k] = rel;
                }
            }
            if let Some(a) = &g.arc {
                let (pa, pb, _) = a.plane.axes();
                match m.r_word {
                    Some((r, _, _)) => {
                        let sub = (a.sweep * (f - prev_f)).abs();
                        let r = if sub <= std::f64::consts::PI { r.abs() } else { -r.abs() };
                        parts.push(format!("R{}", self.styles.coord.format(r, prec)));
                    }
                    None => {
                        let c = (a.centre.0, a.centre.1);
                        let (u, v) = if m.arc_absolute { c } else { (c.0 - prev_point[pa], c.1 - prev_point[pb]) };
                        parts.push(format!("{}{}", IJK[pa] as char, self.coord(u, m.inch)));
                        parts.push(format!("{}{}", IJK[pb] as char, self.coord(v, m.inch)));
                    }
                }
            } else if m.tcp {
                let fv = |x: f64| self.styles.vector.format(x, 6);
                let v = slerp_axis(&g.axis_start, &g.axis_end, f);
                if (0..3).any(|k| fv(v[k]) != fv(g.axis_start[k])) {
                    for k in 0..3 {
                        parts.push(format!("{}{}", IJK[k] as char, fv(v[k])));
                    }
                }
            }
            parts.push(format!("F{text}"));
            before.push_str(&prefix);
            before.push_str(&parts.join(sep));
            before.push_str(eol);
            self.cur = Some((FText::New(text), m.inch));
            prev_point = p;
            prev_f = f;
        }
        // The original block is the last piece. Under G90 an axis it omits keeps the modal
        // value, which the new blocks may have moved (arcs): write it.
        if m.absolute {
            for k in 0..3 {
                let v = self.coord(g.end[k], m.inch);
                if m.axis_words[k].is_none() && v != self.coord(prev_point[k], m.inch) {
                    words.set(XYZ[k], v, None);
                }
            }
        } else {
            for k in 0..3 {
                let rest = ticks(g.end[k] - g.start[k]) - prev_rel[k];
                if prev_rel[k] != 0 || (m.axis_words[k].is_none() && rest != 0) {
                    words.set(XYZ[k], tick_text(rest), m.axis_words[k]);
                }
            }
        }
        if let Some(a) = &g.arc {
            let (pa, pb, _) = a.plane.axes();
            match m.r_word {
                Some((r, s, e)) if r < 0.0 && (a.sweep * (1.0 - prev_f)).abs() <= std::f64::consts::PI => {
                    let t = self.text(m.file, s, e).trim_start_matches(['-', ' ']).to_owned();
                    words.set(b'R', t, Some((s, e)));
                }
                Some(_) => {}
                None if !m.arc_absolute => {
                    let (u, v) = (a.centre.0 - prev_point[pa], a.centre.1 - prev_point[pb]);
                    words.set(IJK[pa], self.coord(u, m.inch), m.ijk_words[pa]);
                    words.set(IJK[pb], self.coord(v, m.inch), m.ijk_words[pb]);
                }
                None => {}
            }
        }
        self.last_segment_feed(m, last_text, words)
    }

    fn flush(&mut self, file: usize, line_start: usize, words_end: usize, mut words: LineWords, before: String) {
        if !before.is_empty() {
            self.out.push(TextEdit { span: SourceSpan { file, start: line_start, end: line_start, line: 0 }, text: before });
        }
        words.sets.sort_by_key(|w| letter_rank(w.0));
        let mut insert = String::new();
        for (letter, text, existing) in words.sets {
            match existing {
                Some((start, end)) => self.out.push(TextEdit { span: SourceSpan { file, start, end, line: 0 }, text }),
                None => {
                    insert.push_str(self.sep());
                    insert.push(letter as char);
                    insert.push_str(&text);
                }
            }
        }
        if !insert.is_empty() {
            self.out.push(TextEdit { span: SourceSpan { file, start: words_end, end: words_end, line: 0 }, text: insert });
        }
    }

    fn finish(&mut self, summary: &NcSummary, motions: usize) {
        if summary.motions != motions {
            let msg = format!(
                "the program's {motions} motions do not match its files ({} motions): expected a program parsed from these files",
                summary.motions
            );
            self.errors.push(error_at(self.files, 0, 0, msg));
        }
        if let Some((&k, _)) = self.edits.feeds.range(summary.motions..).next() {
            let msg = format!("feed edit for motion {k}: the program has {} motions", summary.motions);
            self.errors.push(error_at(self.files, 0, 0, msg));
        }
        if let Place::Offsets { new, .. } = self.place
            && let Some(anchor) = summary.first_action
        {
            let defined: BTreeSet<u32> =
                self.frames.iter().filter_map(|f| if let FrameId::Number(n) = f.id { Some(n) } else { None }).collect();
            let missing: Vec<u32> = self.used_frames.difference(&defined).copied().collect();
            if !missing.is_empty() {
                let sep = self.sep();
                let eol = self.eol.first().copied().unwrap_or("\n");
                let count = missing.len() + usize::from(!anchor.absolute);
                let numbers = if summary.uses_n { gap_numbers(anchor.prev_n, anchor.n, count) } else { None };
                let mut text = String::new();
                for (j, n) in missing.iter().enumerate() {
                    if let Some(nums) = &numbers
                        && let Some(num) = nums.get(j)
                    {
                        text.push_str(&n_text(*num, None));
                        text.push_str(sep);
                    }
                    let mut parts = Vec::new();
                    if !anchor.absolute {
                        parts.push("G90".to_owned());
                    }
                    parts.extend(["G10".to_owned(), "L2".to_owned(), format!("P{n}")]);
                    for k in 0..3 {
                        parts.push(format!("{}{}", XYZ[k] as char, self.coord(new[k], anchor.inch)));
                    }
                    text.push_str(&parts.join(sep));
                    text.push_str(eol);
                }
                if !anchor.absolute {
                    if let Some(nums) = &numbers
                        && let Some(num) = nums.last()
                    {
                        text.push_str(&n_text(*num, None));
                        text.push_str(sep);
                    }
                    text.push_str("G91");
                    text.push_str(eol);
                }
                self.out.push(TextEdit {
                    span: SourceSpan { file: 0, start: anchor.line_start, end: anchor.line_start, line: 0 },
                    text,
                });
            }
        }
        let mut reported = BTreeSet::new();
        for e in &self.out {
            let calls = summary.calls.get(e.span.file).copied().unwrap_or(0);
            if calls > 1 && reported.insert(e.span.file) {
                let name = self.files.get(e.span.file).map_or("?", |f| f.name.as_str());
                let msg = format!(
                    "subprogram {name} is called {calls} times: an edit inside it would change every call (expected edits outside it, or the subprogram written out)"
                );
                self.errors.push(error_at(self.files, e.span.file, e.span.start, msg));
            }
        }
    }
}

/// The text edits for `edits` (feeds and placement; not paging).
/// The text edits for `edits` (feeds and placement; not paging), and the files whose block
/// numbers are renumbered after them ([`renumber_blocks`]).
pub(super) fn text_edits(
    program: &NcProgram,
    edits: &ProgramEdits,
    options: &NcOptions,
) -> Result<(Vec<TextEdit>, BTreeSet<usize>), Diagnostics> {
    let mut w = Writer::new(program, edits, options);
    let (_, summary) = interpret_nc(&program.files, &settings(options), &mut w)?;
    w.finish(&summary, program.motions.len());
    if w.errors.is_empty() { Ok((w.out, w.renumber)) } else { Err(Diagnostics(w.errors)) }
}

pub(super) fn rewrite(program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    let files = &program.files;
    if edits.feeds.is_empty() && edits.placement.is_none() && edits.max_lines_per_file.is_none() {
        return Ok(files.clone());
    }
    let out = if edits.feeds.is_empty() && edits.placement.is_none() {
        files.clone()
    } else {
        let (e, renumber) = text_edits(program, edits, options)?;
        let mut out = apply_edits(files, &e)
            .map_err(|e| Diagnostics(vec![error_at(files, 0, 0, format!("internal error writing the program: {e}"))]))?;
        for k in renumber {
            if let (Some(o), Some(f)) = (files.get(k), out.get_mut(k)) {
                f.text = renumber_blocks(&o.text, &f.text);
            }
        }
        out
    };
    match edits.max_lines_per_file {
        Some(n) => page(out, n, options),
        None => Ok(out),
    }
}
