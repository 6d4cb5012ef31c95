//! INFORM writer: feed edits, splits, corrected paths and re-placement as text edits, then paging.
//! See the module documentation of [`super`] for the rules.

use super::arc::{arc_pose, arc_segment};
use super::lex::{Bytes, decimals, parse_decimal, slice, tokens};
use super::paging::page_files;
use super::read::{Job, Model, Move, Op, PKind, Point, Stmt, analyse, pose_of, tcp_in_unit, unit_name, values_of};
use super::{CIRCLE_TOL, MAX_C_NUMBER, MAX_ERRORS};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use crate::nc::text_edit::{TextEdit, apply_edits, line_end_of};
use crate::nc::{
    CorrectedSegment, FeedEdit, FeedSegment, NcOptions, NcProgram, PlacementEdit, ProgramEdits, SourceFile, SourceSpan, Target,
};
use nalgebra::{Isometry3, Translation3};
use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::fmt::Write as _;

pub(crate) fn rewrite_program(
    program: &NcProgram,
    edits: &ProgramEdits,
    opts: &NcOptions,
) -> Result<Vec<SourceFile>, Diagnostics> {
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
        if let Err(e) = crate::nc::check_corrected_segments(segs) {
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
        // 4. Speeds. A value that is the one in force at the file's resolution (and whose move has
        // no new move before it, which would change the value in force) is no edit: no byte of
        // the move changes, and an inherited `V=` stays inherited.
        let mut speeds: BTreeMap<u32, String> = BTreeMap::new();
        for (&m, &val) in &plan.speed {
            let Some(mv) = job.moves.get(m as usize) else { continue };
            let Some(src) = job.speed(mv.speed) else { continue };
            let Some(value) = self.format_speed(job, mv, val, decimals(slice(text, src.value))) else { continue };
            let same = parse_decimal(&value).is_some_and(|v| Some(v) == parse_decimal(slice(text, src.value)));
            if !same || plan.new_stmts.contains_key(&mv.stmt) {
                speeds.insert(m, value);
            }
        }
        for (&m, value) in &speeds {
            let Some(mv) = job.moves.get(m as usize) else { continue };
            let value = value.clone();
            match job.speed(mv.own) {
                Some(own) => edits.push(TextEdit { span: span(own.value), text: value }),
                None => edits.push(TextEdit { span: insert(mv.target_end), text: format!(" V={value}") }),
            }
            // The next TCP move that inherited the value in force before this one gets it written out.
            let Some(st) = job.stmts.get(mv.stmt as usize) else { continue };
            let next = job.moves.iter().enumerate().skip(m as usize + 1).find(|(_, x)| x.op != Op::J);
            if let Some((n, nm)) = next {
                let inherited = nm.own.is_none() && job.speed(nm.speed).is_some_and(|s| s.value.s() <= st.content.e());
                if inherited && !speeds.contains_key(&(n as u32)) {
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
