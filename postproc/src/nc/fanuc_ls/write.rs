//! Fanuc LS writer: feed edits, splits, corrected paths and re-placement as text edits, then paging.
//! See the module documentation of [`super`] for the rules.

use super::lex::{decimals_of, starts_ic};
use super::paging::page;
use super::read::{
    Analysis, Diags, Field, MotionStmt, MoveKind, Numbering, PosData, PosEntry, PosRefKind, Speed, SpeedUnit, Stmt, TpLine,
    UframeSet, analyse, p_refs, pose_from_xyzwpr, xyzwpr_from_pose,
};
use super::{MAX_SEGMENTS, MM};
use crate::diagnostics::{Diagnostic, Diagnostics};
use crate::nc::text_edit::{TextEdit, apply_edits};
use crate::nc::{
    CorrectedSegment, FeedEdit, FeedSegment, FrameId, Interpolation, NcOptions, NcProgram, PlacementEdit, ProgramEdits,
    SourceFile, SourceSpan, Target,
};
use nalgebra::{Isometry3, Translation3, Vector3};
use std::collections::{BTreeMap, HashMap, HashSet};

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

pub(crate) fn rewrite_program(
    program: &NcProgram,
    edits: &ProgramEdits,
    options: &NcOptions,
) -> Result<Vec<SourceFile>, Diagnostics> {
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
pub(crate) fn number_field(field: &str, k: usize) -> String {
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
        if let Err(msg) = crate::nc::check_corrected_segments(segs) {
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
