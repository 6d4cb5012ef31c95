//! APT CLDATA writer: feed edits (FEDRAT), splits and corrected motions (GOTOs), placement
//! (see the module documentation of [`super`]).

use super::read::{AptMotion, AptSink, Fedrat, Word, circle_point, read};
use super::{INCH, MAX_ERRORS, MM};
use crate::diagnostics::{Diagnostic, Diagnostics};
use crate::nc::gcode_program::{FText, NumberStyle, check_segments, error_at, ftext, slerp_axis};
use crate::nc::text_edit::{TextEdit, apply_edits, line_end_of};
use crate::nc::{Feed, FeedEdit, NcOptions, NcProgram, ProgramEdits, SourceFile, SourceSpan};
use nalgebra::{Isometry3, Point3, Vector3};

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
        segments: &[crate::nc::CorrectedSegment],
        repl: &mut Replacements,
    ) -> Result<(), String> {
        crate::nc::check_corrected_segments(segments)?;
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
    s: &crate::nc::CorrectedSegment,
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
pub(super) fn text_edits(program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<TextEdit>, Diagnostics> {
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

pub(super) fn rewrite(program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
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
