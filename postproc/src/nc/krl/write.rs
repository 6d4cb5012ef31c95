//! KRL writer: feed edits (modal `$VEL.CP`), split motions, re-placement, then paging.
//! See the module documentation of [`super`] for the rules.

use super::lex::{self, Item};
use super::paging;
use super::read::{self, Analysis, Comps, Event, MoveKind, Sink, Want};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use crate::nc::text_edit::{TextEdit, apply_edits, line_end_of};
use crate::nc::{
    FeedEdit, FeedSegment, FrameDefinition, FrameId, Interpolation, Motion, NcOptions, NcProgram, PlacementEdit, ProgramEdits,
    SourceFile, SourceSpan, Target,
};
use nalgebra::{Isometry3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;

/// Most segments of one split motion.
const MAX_SEGMENTS: usize = 100_000;

/// Rewrite `program` with `edits` (see the module documentation).
pub(crate) fn rewrite(program: &NcProgram, edits: &ProgramEdits, _options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    let files = &program.files;
    if edits.feeds.is_empty() && edits.placement.is_none() && edits.max_lines_per_file.is_none() {
        return Ok(files.clone());
    }
    let edited = if edits.feeds.is_empty() && edits.placement.is_none() {
        files.clone()
    } else {
        let mut sink = Sink::new(files);
        let (a, _) = read::analyze(files, &mut sink, read::Mode::Writer);
        if !sink.errors.is_empty() {
            return Err(Diagnostics(sink.errors));
        }
        let consistent = a.extra.len() == program.motions.len()
            && a.extra.iter().zip(&program.motions).all(|(x, y)| x.statement == y.statement);
        if !consistent {
            let name = files.first().map_or("", |f| f.name.as_str());
            return Err(one_error(name, "the program's motions do not match its files: parse the files again before rewriting"));
        }
        let mut w = Writer {
            files,
            a: &a,
            motions: &program.motions,
            frames: &program.frames,
            edits: Vec::new(),
            errors: Vec::new(),
            moved: edits.placement.map(|p| p.new_frame * p.old_frame.inverse()),
            replaced_aux: Vec::new(),
        };
        w.feeds(&edits.feeds);
        if let Some(p) = &edits.placement {
            w.placement(p);
        }
        if !w.errors.is_empty() {
            return Err(Diagnostics(w.errors));
        }
        match apply_edits(files, &w.edits) {
            Ok(f) => f,
            Err(e) => {
                let name = files.first().map_or("", |f| f.name.as_str());
                return Err(one_error(name, format!("internal error while writing: {e}")));
            }
        }
    };
    match edits.max_lines_per_file {
        Some(n) => paging::paginate(edited, n),
        None => Ok(edited),
    }
}

pub(crate) fn one_error(file: &str, msg: impl Into<String>) -> Diagnostics {
    Diagnostics(vec![Diagnostic::error(file, 0, 0, "", msg)])
}

struct Writer<'a> {
    files: &'a [SourceFile],
    a: &'a Analysis,
    /// The program's motions (same order as `a.extra`) and frames.
    motions: &'a [Motion],
    frames: &'a [FrameDefinition],
    edits: Vec<TextEdit>,
    errors: Vec<Diagnostic>,
    /// With a re-placement: `new * old^-1`, applied to points generated for motions in the robot
    /// base (their targets are transformed too).
    moved: Option<Isometry3<f64>>,
    /// Aux expressions a CIRC split replaced (file, start): not transformed again.
    replaced_aux: Vec<(usize, usize)>,
}

/// A speed in the edited program: a site's original value (written as its original text) or a
/// new value.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Speed {
    Orig(usize),
    New(f64),
}

/// Inserted sub-motion lines and the replaced aux point of a split.
type SplitText = (Vec<String>, Option<(SourceSpan, String)>);

/// What changes for one edited CP motion.
#[derive(Debug, Clone, Default)]
struct Plan {
    /// Speeds of the sub-motions (the last is the motion statement itself).
    speeds: Vec<f64>,
    /// Text of the inserted sub-motions (all but the last).
    lines: Vec<String>,
    /// New aux point of the statement (split CIRC), or the corrected statement's new text up
    /// to its end target.
    aux: Option<(SourceSpan, String)>,
    /// Aggregates inside `aux`'s span (not to be edited again by a placement).
    rewritten: Vec<SourceSpan>,
}

fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-9)
}

impl<'a> Writer<'a> {
    fn text(&self, file: usize) -> &'a str {
        self.files.get(file).map_or("", |f| f.text.as_str())
    }

    fn error_at(&mut self, span: SourceSpan, msg: impl Into<String>) {
        let (name, text) = self.files.get(span.file).map_or(("", ""), |f| (f.name.as_str(), f.text.as_str()));
        self.errors.push(Diagnostic::at_offset(Severity::Error, name, text, span.start, msg));
    }

    fn eol(&self, file: usize) -> &'static str {
        line_end_of(self.text(file))
    }

    fn insert(&mut self, file: usize, at: usize, text: String) {
        self.edits.push(TextEdit { span: SourceSpan { file, start: at, end: at, line: 0 }, text });
    }

    /// Replace `span` by `text`; a number written right after a name (`Y-320.0` is valid KRL)
    /// gets a space so that it does not become part of the name (`Y1521.6`).
    fn replace(&mut self, span: SourceSpan, text: String) {
        let before = self.text(span.file).as_bytes().get(span.start.wrapping_sub(1)).copied();
        let glued = before.is_some_and(|b| b.is_ascii_alphanumeric() || b == b'_')
            && text.starts_with(|c: char| c.is_ascii_alphanumeric() || c == '.');
        let text = if glued { format!(" {text}") } else { text };
        self.edits.push(TextEdit { span, text });
    }

    /// Insert full lines after offset `after` (which is a line start, or the end of the file).
    fn insert_lines_after(&mut self, file: usize, after: usize, body: String) {
        let text = self.text(file);
        let prefix = if after >= text.len() && !text.is_empty() && !text.ends_with('\n') { self.eol(file) } else { "" };
        self.insert(file, after.min(text.len()), format!("{prefix}{body}"));
    }

    // -----------------------------------------------------------------------------------------
    // Feeds
    // -----------------------------------------------------------------------------------------

    fn site_value(&self, s: usize) -> f64 {
        self.a.sites.get(s).map_or(0.0, |x| x.value)
    }

    fn speed_value(&self, v: Speed) -> f64 {
        match v {
            Speed::Orig(s) => self.site_value(s),
            Speed::New(x) => x,
        }
    }

    /// Text of a speed: a site's original text, or `v` with the decimals of `template`.
    fn speed_text(&self, v: Speed, template: Option<usize>) -> String {
        match v {
            Speed::Orig(s) => {
                self.a.sites.get(s).map_or(String::new(), |x| self.text(x.span.file)[x.span.start..x.span.end].to_owned())
            }
            Speed::New(x) => {
                let d = template.and_then(|s| self.a.sites.get(s)).map_or(3, |site| {
                    let t = &self.text(site.span.file)[site.span.start..site.span.end];
                    if t.bytes().next().is_some_and(|c| c.is_ascii_digit() || c == b'-' || c == b'+' || c == b'.') {
                        lex::decimals_of(t)
                    } else {
                        3
                    }
                });
                lex::format_number(x, d, 6)
            }
        }
    }

    /// `$VEL.CP=<v>` in the style of the site's line (spaces around `=` or not).
    fn vel_line(&self, indent: &str, v: Speed, template: Option<usize>, eol: &str) -> String {
        let spaced = template.and_then(|s| self.a.sites.get(s)).is_some_and(|site| {
            let before = &self.text(site.span.file)[..site.span.start];
            before.ends_with("= ")
        });
        format!("{indent}$VEL.CP{}{}{eol}", if spaced { " = " } else { "=" }, self.speed_text(v, template))
    }

    fn feeds(&mut self, feeds: &std::collections::BTreeMap<usize, FeedEdit>) {
        let n = self.motions.len();
        let mut plans: HashMap<usize, Plan, read::FnvBuild> = HashMap::default();
        for (&i, e) in feeds {
            let Some(m) = self.motions.get(i) else {
                let name = self.files.first().map_or("", |f| f.name.as_str());
                self.errors.push(Diagnostic::error(
                    name,
                    0,
                    0,
                    "",
                    format!("feed edit for motion {i}: the program has {n} motions"),
                ));
                continue;
            };
            let Some(x) = self.a.extra.get(i) else { continue };
            if x.kind == MoveKind::Ptp {
                self.error_at(
                    m.statement,
                    format!("feed edit for motion {i}: a PTP motion has no TCP speed (feed edits apply to LIN and CIRC)"),
                );
                continue;
            }
            if x.multi {
                self.error_at(m.statement, format!("feed edit for motion {i}: the motion is in a subprogram called more than once; its calls cannot get different speeds"));
                continue;
            }
            match self.plan(i, e) {
                Ok(p) => {
                    plans.insert(i, p);
                }
                Err(msg) => self.error_at(m.statement, format!("feed edit for motion {i}: {msg}")),
            }
        }
        if !self.errors.is_empty() || plans.is_empty() {
            return;
        }
        let events = &self.a.events;
        let desired_first = |j: usize| -> Speed {
            match plans.get(&j) {
                Some(p) => Speed::New(p.speeds.first().copied().unwrap_or(0.0)),
                None => Speed::Orig(self.a.extra.get(j).and_then(|x| x.site()).unwrap_or(usize::MAX)),
            }
        };
        let desired_last = |j: usize| -> Speed {
            match plans.get(&j) {
                Some(p) => Speed::New(p.speeds.last().copied().unwrap_or(0.0)),
                None => Speed::Orig(self.a.extra.get(j).and_then(|x| x.site()).unwrap_or(usize::MAX)),
            }
        };
        let mut cur: Option<f64> = None;
        for (k, ev) in events.iter().enumerate() {
            match *ev {
                Event::Site(s) => {
                    let a = self.a;
                    let Some(site) = a.sites.get(s) else { continue };
                    let next_cp = events[k + 1..].iter().take_while(|e| matches!(e, Event::Cp(_))).find_map(|e| match e {
                        Event::Cp(j) => Some(*j),
                        Event::Site(_) => None,
                    });
                    let mut value = site.value;
                    if let (1, Some(j)) = (site.executed, next_cp) {
                        let want = if site.ilf_motion == Some(j) { desired_last(j) } else { desired_first(j) };
                        if let Speed::New(v) = want {
                            if !same(v, site.value) {
                                let t = self.speed_text(Speed::New(v), Some(s));
                                self.replace(site.span, t.clone());
                                if let Some((vel, p)) = site.ilf {
                                    for sp in [vel, p].into_iter().flatten() {
                                        self.replace(sp, t.clone());
                                    }
                                }
                                value = v;
                            }
                        }
                    }
                    cur = Some(value);
                }
                Event::Cp(j) => {
                    let a = self.a;
                    let Some(x) = a.extra.get(j) else { continue };
                    let site = x.site();
                    let eol = self.eol(x.file());
                    let indent = &self.text(x.file())[x.indent().0..x.indent().1];
                    let Some(plan) = plans.get(&j) else {
                        let want = self.site_value(site.unwrap_or(usize::MAX));
                        if cur.is_some_and(|c| !same(c, want)) {
                            // only after an unrestored change (cannot happen with the rules below)
                            let l = self.vel_line(indent, Speed::Orig(site.unwrap_or(usize::MAX)), site, eol);
                            self.insert(x.file(), x.line_start(), l);
                            cur = Some(want);
                        }
                        continue;
                    };
                    let mut body = String::new();
                    for (q, &v) in plan.speeds.iter().enumerate() {
                        if !cur.is_some_and(|c| same(c, v)) {
                            body.push_str(&self.vel_line(indent, Speed::New(v), site, eol));
                            cur = Some(v);
                        }
                        if let Some(l) = plan.lines.get(q) {
                            body.push_str(indent);
                            body.push_str(l);
                            body.push_str(eol);
                        }
                    }
                    if !body.is_empty() {
                        self.insert(x.file(), x.line_start(), body);
                    }
                    if let Some((span, t)) = &plan.aux {
                        self.replace(*span, t.clone());
                        self.replaced_aux.push((span.file, span.start));
                        self.replaced_aux.extend(plan.rewritten.iter().map(|s| (s.file, s.start)));
                    }
                    // restore after the edited motion
                    let orig = Speed::Orig(site.unwrap_or(usize::MAX));
                    let want = match events.get(k + 1) {
                        Some(Event::Site(_)) => None,
                        Some(Event::Cp(j2)) => Some(desired_first(*j2)),
                        None => Some(orig),
                    };
                    if let Some(w) = want {
                        let wv = self.speed_value(w);
                        if !cur.is_some_and(|c| same(c, wv)) {
                            let l = self.vel_line(indent, w, site, eol);
                            self.insert_lines_after(x.file(), x.after(), l);
                            cur = Some(wv);
                        }
                    }
                }
            }
        }
    }

    /// Speeds and inserted motions of one edit.
    fn plan(&self, i: usize, e: &FeedEdit) -> Result<Plan, String> {
        let segs: Vec<FeedSegment> = match e {
            FeedEdit::Set(v) => vec![FeedSegment { end_fraction: 1.0, feed: *v }],
            FeedEdit::Split(s) => s.clone(),
            FeedEdit::Corrected(s) => return self.plan_corrected(i, s),
        };
        if segs.is_empty() {
            return Err("a split needs at least one segment".into());
        }
        if segs.len() > MAX_SEGMENTS {
            return Err(format!("more than {MAX_SEGMENTS} segments"));
        }
        let mut last = 0.0;
        for s in &segs {
            if !(s.feed.is_finite() && s.feed > 0.0) {
                return Err(format!("expected a positive TCP feed in m/s, got {}", s.feed));
            }
            if !(s.end_fraction.is_finite() && s.end_fraction > last && s.end_fraction <= 1.0 + 1e-12) {
                return Err("segment end fractions must increase within (0, 1]".into());
            }
            last = s.end_fraction;
        }
        if (last - 1.0).abs() > 1e-9 {
            return Err("the last segment must end at fraction 1".into());
        }
        let speeds: Vec<f64> = segs.iter().map(|s| s.feed).collect();
        if segs.len() == 1 {
            return Ok(Plan { speeds, lines: Vec::new(), aux: None, rewritten: Vec::new() });
        }
        let fractions: Vec<f64> = segs[..segs.len() - 1].iter().map(|s| s.end_fraction).collect();
        let (lines, aux) = self.split_geometry(i, &fractions)?;
        Ok(Plan { speeds, lines, aux, rewritten: Vec::new() })
    }

    /// `FeedEdit::Corrected`: `LIN` lines to the corrected segment ends, and the statement
    /// itself rewritten up to its end target as `LIN <corrected end>` (a CIRC becomes a LIN).
    fn plan_corrected(&self, i: usize, segs: &[crate::nc::CorrectedSegment]) -> Result<Plan, String> {
        crate::nc::check_corrected_segments(segs)?;
        if segs.len() > MAX_SEGMENTS {
            return Err(format!("more than {MAX_SEGMENTS} segments"));
        }
        let m = &self.motions[i];
        let x = &self.a.extra[i];
        let Target::Pose { pose: end, .. } = &m.target else {
            return Err(
                "the target is an axis position: expected a Cartesian target to correct (axis targets need inverse kinematics)"
                    .into(),
            );
        };
        let (start, prev_i) = self.start_pose(i)?;
        let end_c = comps_at(self.files, x.target_agg).ok_or("the target aggregate cannot be read")?;
        let start_c = self.a.extra.get(prev_i).and_then(|px| comps_at(self.files, px.target_agg));
        let style = Style::of(self.files, x.target_agg, &end_c);
        let text = self.text(x.file());
        let st = m.statement;
        let kw = &text[st.start..st.start + kw_len(&text[st.start..st.end])];
        let lower = kw.bytes().any(|c| c.is_ascii_lowercase());
        let (lin, approx) = if lower { ("lin", "c_dis") } else { ("LIN", "C_DIS") };
        let ext = |f: f64| -> [Option<f64>; 6] {
            std::array::from_fn(|k| {
                let bit = 1u32 << (8 + k);
                if end_c.have & bit == 0 {
                    return None;
                }
                let e1 = end_c.v[8 + k];
                Some(match start_c {
                    Some(sc) if sc.have & bit != 0 => sc.v[8 + k] + (e1 - sc.v[8 + k]) * f,
                    _ => e1,
                })
            })
        };
        let (q0, q1) = (start.rotation, end.rotation);
        let d = if m.frame == FrameId::Base { self.moved.unwrap_or_else(Isometry3::identity) } else { Isometry3::identity() };
        // The end target expression in the statement.
        let expr_start = match x.kind {
            MoveKind::Lin => skip_blanks(text, st.start + kw.len(), st.end),
            MoveKind::Circ => {
                let via = x.via_expr().ok_or("the auxiliary point of the statement is not known")?;
                let comma = skip_blanks(text, via.end, st.end);
                if text.as_bytes().get(comma) != Some(&b',') {
                    return Err("expected `,` after the auxiliary point".into());
                }
                skip_blanks(text, comma + 1, st.end)
            }
            MoveKind::Ptp => return Err("a PTP motion cannot be corrected (no TCP path)".into()),
        };
        let expr_end = expr_end(text, expr_start, st.end);
        if text[expr_end..st.end].trim_start().starts_with(',') {
            return Err("a CIRC with a circular angle (CA) cannot be corrected: expected CIRC aux, end".into());
        }
        let pose_at: Box<dyn Fn(f64) -> Isometry3<f64> + '_> = match x.kind {
            MoveKind::Circ => {
                let Interpolation::Circular { via } = &m.interpolation else { return Err("not a circular motion".into()) };
                let Target::Pose { pose: via, .. } = via.as_ref() else {
                    return Err("the auxiliary point is not Cartesian".into());
                };
                let arc = Arc::through(&start.translation.vector, &via.translation.vector, &end.translation.vector)
                    .ok_or("start, auxiliary and end point are collinear: the circle is not defined")?;
                Box::new(move |f| Isometry3::from_parts(Translation3::from(arc.at(f)), slerp(&q0, &q1, f)))
            }
            _ => {
                let (p0, p1) = (start.translation.vector, end.translation.vector);
                Box::new(move |f| Isometry3::from_parts(Translation3::from(p0 + (p1 - p0) * f), slerp(&q0, &q1, f)))
            }
        };
        let corrected = |s: &crate::nc::CorrectedSegment| {
            let f = s.end_fraction.min(1.0);
            style.aggregate(&(d * s.correction.apply(&pose_at(f))), &ext(f))
        };
        let n = segs.len();
        let lines = segs[..n - 1].iter().map(|s| format!("{lin} {} {approx}", corrected(s))).collect();
        let span = SourceSpan { file: st.file, start: st.start, end: expr_end, line: st.line };
        let inside = |a: &SourceSpan| a.file == span.file && a.start >= span.start && a.end <= span.end;
        let rewritten = std::iter::once(x.target_agg).chain(x.via_agg()).filter(inside).collect();
        Ok(Plan {
            speeds: segs.iter().map(|s| s.feed).collect(),
            lines,
            aux: Some((span, format!("{lin} {}", corrected(&segs[n - 1])))),
            rewritten,
        })
    }

    /// Start pose of motion `i` in its own frame (the previous motion's target).
    fn start_pose(&self, i: usize) -> Result<(Isometry3<f64>, usize), String> {
        let m = &self.motions[i];
        let Some(prev_i) = i.checked_sub(1) else {
            return Err("the first motion of the program has no start point to split from".into());
        };
        let prev = &self.motions[prev_i];
        let Target::Pose { pose, .. } = &prev.target else {
            return Err("the motion starts at an axis position (the start pose would need the robot's forward kinematics)".into());
        };
        if prev.tool != m.tool {
            return Err("the tool changes before this motion, so its start point is not known in the new tool".into());
        }
        if prev.frame == m.frame {
            return Ok((*pose, prev_i));
        }
        let frame = |id: &FrameId| -> Option<Isometry3<f64>> {
            match id {
                FrameId::Base => Some(Isometry3::identity()),
                other => self.frames.iter().find(|f| &f.id == other).map(|f| f.pose),
            }
        };
        match (frame(&prev.frame), frame(&m.frame)) {
            (Some(fp), Some(fm)) => Ok((fm.inverse() * fp * pose, prev_i)),
            _ => Err("the base frame changes before this motion to a frame whose values the program does not define".into()),
        }
    }

    fn split_geometry(&self, i: usize, fractions: &[f64]) -> Result<SplitText, String> {
        let m = &self.motions[i];
        let x = &self.a.extra[i];
        let Target::Pose { pose: end, .. } = &m.target else { return Err("the target is not Cartesian".into()) };
        let (start, prev_i) = self.start_pose(i)?;
        let end_c = comps_at(self.files, x.target_agg).ok_or("the target aggregate cannot be read")?;
        let start_c = self.a.extra.get(prev_i).and_then(|px| comps_at(self.files, px.target_agg));
        let style = Style::of(self.files, x.target_agg, &end_c);
        let text = self.text(x.file());
        let kw = &text[m.statement.start..m.statement.start + kw_len(&text[m.statement.start..m.statement.end])];
        let approx = if kw.bytes().all(|c| !c.is_ascii_lowercase()) { "C_DIS" } else { "c_dis" };
        let ext = |f: f64| -> [Option<f64>; 6] {
            std::array::from_fn(|k| {
                let bit = 1u32 << (8 + k);
                if end_c.have & bit == 0 {
                    return None;
                }
                let e1 = end_c.v[8 + k];
                Some(match start_c {
                    Some(sc) if sc.have & bit != 0 => sc.v[8 + k] + (e1 - sc.v[8 + k]) * f,
                    _ => e1,
                })
            })
        };
        let q0 = start.rotation;
        let q1 = end.rotation;
        // generated points of a motion in the robot base follow a re-placement like its target
        let d = if m.frame == FrameId::Base { self.moved.unwrap_or_else(Isometry3::identity) } else { Isometry3::identity() };
        match x.kind {
            MoveKind::Lin => {
                let p0 = start.translation.vector;
                let p1 = end.translation.vector;
                let lines = fractions
                    .iter()
                    .map(|&f| {
                        let p = p0 + (p1 - p0) * f;
                        let q = slerp(&q0, &q1, f);
                        format!(
                            "{kw} {} {approx}",
                            style.aggregate(&(d * Isometry3::from_parts(Translation3::from(p), q)), &ext(f))
                        )
                    })
                    .collect();
                Ok((lines, None))
            }
            MoveKind::Circ => {
                let Interpolation::Circular { via } = &m.interpolation else { return Err("not a circular motion".into()) };
                let Target::Pose { pose: via, .. } = via.as_ref() else {
                    return Err("the auxiliary point is not Cartesian".into());
                };
                let arc = Arc::through(&start.translation.vector, &via.translation.vector, &end.translation.vector)
                    .ok_or("start, auxiliary and end point are collinear: the circle is not defined")?;
                let pose_at = |f: f64| d * Isometry3::from_parts(Translation3::from(arc.at(f)), slerp(&q0, &q1, f));
                let mut lines = Vec::new();
                let mut f_prev = 0.0;
                for &f in fractions {
                    let mid = 0.5 * (f_prev + f);
                    lines.push(format!(
                        "{kw} {},{} {approx}",
                        style.aggregate(&pose_at(mid), &ext(mid)),
                        style.aggregate(&pose_at(f), &ext(f))
                    ));
                    f_prev = f;
                }
                let mid = 0.5 * (f_prev + 1.0);
                let aux_span = x.via_expr().ok_or("the auxiliary point of the statement is not known")?;
                Ok((lines, Some((aux_span, style.aggregate(&pose_at(mid), &ext(mid))))))
            }
            MoveKind::Ptp => Err("a PTP motion cannot be split (no TCP path)".into()),
        }
    }

    // -----------------------------------------------------------------------------------------
    // Placement
    // -----------------------------------------------------------------------------------------

    fn placement(&mut self, p: &PlacementEdit) {
        let d = p.new_frame * p.old_frame.inverse();
        // axis targets between Cartesian motions cannot follow
        let cart: Vec<usize> =
            self.motions.iter().enumerate().filter(|(_, m)| matches!(m.target, Target::Pose { .. })).map(|(i, _)| i).collect();
        if let (Some(&first), Some(&last)) = (cart.first(), cart.last()) {
            for (i, m) in self.motions.iter().enumerate() {
                if matches!(m.target, Target::Joints(_)) && i > first && i < last {
                    let s = m.statement;
                    self.error_at(s, format!("motion {i} has an axis target between Cartesian motions: it cannot follow the re-placement without inverse kinematics (write it as a Cartesian point)"));
                }
            }
        }
        // frames the program defines
        for span in self.a.base_literals.clone() {
            self.transform_aggregate(span, &d);
        }
        // controller frames: insert $BASE after the selecting statements
        let mut selects: Vec<usize> = self.a.extra.iter().filter_map(|x| x.base_select()).collect();
        selects.sort_unstable();
        selects.dedup();
        for s in selects {
            let Some(bs) = self.a.base_selects.get(s).copied() else { continue };
            let indent = self.text(bs.file)[bs.indent.0..bs.indent.1].to_owned();
            let eol = self.eol(bs.file);
            let line = format!("{indent}$BASE={}{eol}", frame_aggregate(&p.new_frame));
            self.insert_lines_after(bs.file, bs.after, line);
        }
        // targets in the robot base
        let mut by_span: HashMap<(usize, usize), (bool, usize)> = HashMap::new();
        let mut order = Vec::new();
        for (i, (m, x)) in self.motions.iter().zip(&self.a.extra).enumerate() {
            if !matches!(m.target, Target::Pose { .. }) {
                continue;
            }
            let moved = m.frame == FrameId::Base;
            // an inline aux point a split rewrote is already in the new placement
            let rewritten = |s: &SourceSpan| self.replaced_aux.contains(&(s.file, s.start));
            let via = x.via_agg().filter(|v| !rewritten(v));
            let target = Some(x.target_agg).filter(|v| !rewritten(v));
            for span in target.into_iter().chain(via) {
                let key = (span.file, span.start);
                match by_span.get(&key) {
                    Some(&(was, first)) if was != moved => {
                        let s = m.statement;
                        let other = self.motions.get(first).map_or(0, |o| o.statement.line);
                        self.error_at(s, format!("the point of motion {i} is also used by a motion in another base frame (line {other}): it cannot be both moved and kept"));
                    }
                    Some(_) => {}
                    None => {
                        by_span.insert(key, (moved, i));
                        if moved {
                            order.push(span);
                        }
                    }
                }
            }
        }
        for span in order {
            self.transform_aggregate(span, &d);
        }
    }

    /// Replace X..C of the aggregate at `span` by those of `d * pose`.
    fn transform_aggregate(&mut self, span: SourceSpan, d: &Isometry3<f64>) {
        let Some(c) = comps_at(self.files, span) else {
            return self.error_at(span, "internal error: the aggregate cannot be read again");
        };
        let pose = d * read::pose_of(&c.v[..6]);
        let v = krl_values(&pose);
        let text = self.text(span.file);
        for k in 0..6 {
            let (s, e) = c.span[k];
            let d = lex::decimals_of(&text[s..e]).max(if k < 3 { 3 } else { 4 });
            let t = lex::format_number(v[k], d, d);
            self.replace(SourceSpan { file: span.file, start: s, end: e, line: span.line }, t);
        }
    }
}

/// The first non-blank offset of `text[from..to]` (or `to`).
fn skip_blanks(text: &str, from: usize, to: usize) -> usize {
    text.get(from..to).and_then(|t| t.find(|c: char| c != ' ' && c != '\t')).map_or(to, |k| from + k)
}

/// End of the target expression starting at `from`: an aggregate `{..}` or a point name
/// (letters, digits, `_`, `.`, `[..]`).
fn expr_end(text: &str, from: usize, to: usize) -> usize {
    let b = text.as_bytes();
    if b.get(from) == Some(&b'{') {
        let mut depth = 0usize;
        for (k, &c) in b.iter().enumerate().take(to).skip(from) {
            match c {
                b'{' => depth += 1,
                b'}' => {
                    depth = depth.saturating_sub(1);
                    if depth == 0 {
                        return k + 1;
                    }
                }
                _ => {}
            }
        }
        return to;
    }
    let mut k = from;
    let mut bracket = 0usize;
    while k < to {
        let c = b[k];
        match c {
            b'[' => bracket += 1,
            b']' => bracket = bracket.saturating_sub(1),
            _ if bracket > 0 => {}
            _ if c.is_ascii_alphanumeric() || c == b'_' || c == b'.' || c == b'$' => {}
            _ => break,
        }
        k += 1;
    }
    k
}

/// Length of the leading keyword of a statement.
fn kw_len(s: &str) -> usize {
    s.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(s.len())
}

/// Components of the aggregate at `span`.
pub(crate) fn comps_at(files: &[SourceFile], span: SourceSpan) -> Option<Comps> {
    let text = files.get(span.file)?.text.as_str();
    let mut toks = Vec::new();
    lex::lex_line(text, span.start, span.end.min(text.len()), &mut toks).ok()?;
    let mut items: Vec<Item> = Vec::new();
    let (agg, _) = lex::parse_aggregate(text, &toks, 0, &mut items).ok()?;
    read::comps_of(text, &items, &agg, Want::Any).ok().map(|(c, _)| c)
}

/// KRL X, Y, Z [mm], A, B, C [deg] of a pose (R = Rz(A) Ry(B) Rx(C)).
pub(crate) fn krl_values(p: &Isometry3<f64>) -> [f64; 6] {
    let (roll, pitch, yaw) = p.rotation.euler_angles();
    let t = p.translation.vector * 1e3;
    [t.x, t.y, t.z, yaw.to_degrees(), pitch.to_degrees(), roll.to_degrees()]
}

/// `{FRAME: X ..,Y ..,Z ..,A ..,B ..,C ..}` with 3 decimals for lengths, 4 for angles.
fn frame_aggregate(p: &Isometry3<f64>) -> String {
    let v = krl_values(p);
    let (l, a) = (|x: f64| lex::format_number(x, 3, 3), |x: f64| lex::format_number(x, 4, 4));
    format!("{{FRAME: X {},Y {},Z {},A {},B {},C {}}}", l(v[0]), l(v[1]), l(v[2]), a(v[3]), a(v[4]), a(v[5]))
}

/// Rotation interpolation along the shortest arc (no panic at 180 degrees).
pub(crate) fn slerp(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, t: f64) -> UnitQuaternion<f64> {
    let delta = a.inverse() * b;
    a * UnitQuaternion::from_scaled_axis(delta.scaled_axis() * t)
}

/// Number style of generated aggregates, taken from a template aggregate.
#[derive(Debug, Clone, Copy)]
struct Style {
    len_decimals: usize,
    ang_decimals: usize,
    sep: &'static str,
}

impl Style {
    fn of(files: &[SourceFile], span: SourceSpan, c: &Comps) -> Style {
        let text = files.get(span.file).map_or("", |f| f.text.as_str());
        let dec = |k: usize| {
            let (s, e) = c.span[k];
            text.get(s..e).map_or(0, lex::decimals_of)
        };
        let agg = text.get(span.start..span.end).unwrap_or("");
        Style {
            len_decimals: (0..3).map(dec).max().unwrap_or(0).max(3),
            ang_decimals: (3..6).map(dec).max().unwrap_or(0).max(4),
            sep: if agg.contains(", ") { ", " } else { "," },
        }
    }

    fn aggregate(&self, p: &Isometry3<f64>, ext: &[Option<f64>; 6]) -> String {
        let v = krl_values(p);
        let (l, a) = (self.len_decimals, self.ang_decimals);
        let f = |x: f64, d: usize| lex::format_number(x, d, d);
        let mut s = format!(
            "{{X {}{sep}Y {}{sep}Z {}{sep}A {}{sep}B {}{sep}C {}",
            f(v[0], l),
            f(v[1], l),
            f(v[2], l),
            f(v[3], a),
            f(v[4], a),
            f(v[5], a),
            sep = self.sep
        );
        for (k, e) in ext.iter().enumerate() {
            if let Some(e) = e {
                s.push_str(&format!("{}E{} {}", self.sep, k + 1, f(*e, l)));
            }
        }
        s.push('}');
        s
    }
}

/// A circular arc from `a` through `b` to `c`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Arc {
    centre: Vector3<f64>,
    start: Vector3<f64>,
    normal: Unit<Vector3<f64>>,
    sweep: f64,
}

impl Arc {
    pub(crate) fn through(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Arc> {
        let (u, v) = (b - a, c - a);
        let n = u.cross(&v);
        let nn = n.norm_squared();
        let scale = u.norm_squared().max(v.norm_squared());
        if nn <= 1e-18 * scale * scale || scale == 0.0 {
            return None;
        }
        let centre = a + (v.cross(&n) * u.norm_squared() + n.cross(&u) * v.norm_squared()) / (2.0 * nn);
        let normal = Unit::new_normalize(n);
        let r0 = a - centre;
        let angle = |p: &Vector3<f64>| {
            let d = p - centre;
            normal.cross(&r0).dot(&d).atan2(r0.dot(&d)).rem_euclid(std::f64::consts::TAU)
        };
        let sweep = angle(c);
        let sweep = if sweep < 1e-12 { std::f64::consts::TAU } else { sweep };
        Some(Arc { centre, start: r0, normal, sweep })
    }

    /// Point at path fraction `f` (0 = start, 1 = end).
    pub(crate) fn at(&self, f: f64) -> Vector3<f64> {
        let rot = Rotation3::from_axis_angle(&self.normal, self.sweep * f);
        self.centre + rot * self.start
    }

    #[cfg(test)]
    pub(crate) fn centre(&self) -> Vector3<f64> {
        self.centre
    }
}
