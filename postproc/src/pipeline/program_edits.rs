//! From optimization results to program edits, and the programs rewritten with them (the files
//! are written by [`crate::outputs::programs`]).
//!
//! - [`feed_edits`]: per-point feeds of a schedule (the feed of the segment ending at each
//!   toolpath point, `robomach::feed_schedule`) become per-motion [`FeedEdit`]s: `Set` where one
//!   feed holds over a motion, `Split` at the points where the schedule changes inside it.
//!   Neighbouring feeds within [`FeedEditSettings::feed_resolution`] form one segment and
//!   segments shorter than [`FeedEditSettings::min_segment_length`] are merged into a neighbour;
//!   a merged segment takes the *smallest* feed of its parts, so the written program never runs
//!   faster than the schedule anywhere.
//! - [`placement_edit`]: a re-placed cell becomes a [`PlacementEdit`] (the workpiece frame in
//!   the robot base before and after, Eq. 1), which each dialect writes as its frame or by
//!   transforming the targets.
//! - [`compensation_edits`]: a compensated toolpath (per-point corrections of the commanded
//!   position, `robomach::compensation`) becomes per-motion [`FeedEdit::Corrected`] edits: each
//!   cutting motion is replaced by straight moves to its corrected sample points, at the
//!   schedule's feeds, the corrections expressed in the frame the motion's target is written
//!   in. Sample points where the correction is linear in the path fraction (within
//!   [`CompensationEditSettings::correction_tolerance`]) and the feed does not change are left
//!   out. [`compensated_programs`] rewrites the programs with them in their dialects.
//! - [`scheduled_programs`]: the programs of a plan with its feed and placement edits.

use crate::diagnostics::Diagnostics;
use crate::inputs::job::Job;
use crate::inputs::job_inputs::{JobInputs, OperationInput};
use crate::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
use crate::nc::program_label::{ProgramLabel, label_program};
use crate::nc::{
    CorrectedSegment, DialectKind, FeedEdit, FeedSegment, NcDialect, NcOptions, NcProgram, PlacementEdit, ProgramEdits,
    SourceFile, TargetCorrection, is_programmed_feed,
};
use crate::pipeline::optimize::Optimization;
use robomach::cell::Cell;
use robomach::toolpath::{ClPoint, MotionKind, resample};
use std::collections::BTreeMap;

/// How a compensated toolpath is turned into motion edits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompensationEditSettings {
    /// A sample point is left out where the linear interpolation of its neighbours' corrections
    /// is within this distance of its own [m].
    pub correction_tolerance: f64,
    /// Neighbouring feeds whose ratio differs from 1 by at most this fraction are one segment
    /// (the smaller feed is written).
    pub feed_resolution: f64,
}

impl Default for CompensationEditSettings {
    /// 1 um (the mm dialects' coordinate resolution), 1 % feed steps.
    fn default() -> Self {
        CompensationEditSettings { correction_tolerance: 1e-6, feed_resolution: 0.01 }
    }
}

/// How schedule feeds are turned into motion edits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedEditSettings {
    /// Shortest sub-motion a split may write [m]; shorter segments join a neighbour.
    pub min_segment_length: f64,
    /// Neighbouring feeds whose ratio differs from 1 by at most this fraction are one segment.
    pub feed_resolution: f64,
}

impl Default for FeedEditSettings {
    /// 5 mm segments, 1 % feed steps.
    fn default() -> Self {
        FeedEditSettings { min_segment_length: 5e-3, feed_resolution: 0.01 }
    }
}

/// The dialect writer of a parsed program.
pub fn dialect_of(kind: DialectKind) -> &'static dyn NcDialect {
    match kind {
        DialectKind::Inform => &crate::nc::inform::Inform,
        DialectKind::Krl => &crate::nc::krl::Krl,
        DialectKind::Rapid => &crate::nc::rapid::Rapid,
        DialectKind::FanucLs => &crate::nc::fanuc_ls::FanucLs,
        DialectKind::Gcode => &crate::nc::gcode_program::Gcode,
        DialectKind::AptCldata => &crate::nc::apt_cldata::AptCldata,
    }
}

/// The toolpath points of one program (part frame, programmed feeds), sampled like a job's
/// operation: the points whose `motion` indices [`feed_edits`] maps back to the program.
pub fn program_points(
    program: &NcProgram,
    ctx: &ToolpathContext<'_>,
    chord_tolerance: f64,
    spacing: f64,
    operation: usize,
) -> Result<Vec<ClPoint>, Diagnostics> {
    Ok(resample(&motions_to_toolpath(program, ctx, chord_tolerance)?, spacing, operation))
}

/// One run of equal feeds along a motion: path length from the motion start to its end [m],
/// and the smallest and largest feed in it [m/s].
#[derive(Debug, Clone, Copy)]
struct Run {
    end: f64,
    min: f64,
    max: f64,
}

/// Per-motion feed edits from per-point feeds. `points` are a program's toolpath points
/// ([`program_points`]: `motion` indexes the program's motions, `feed` is the programmed
/// feed); `feeds[i]` [m/s] is the new feed of the segment ending at point `i`. Only cutting
/// motions whose feed changes get an edit. Errors: lengths differ, or a cutting feed is not a
/// finite positive number.
pub fn feed_edits(points: &[ClPoint], feeds: &[f64], settings: &FeedEditSettings) -> Result<BTreeMap<usize, FeedEdit>, String> {
    if points.len() != feeds.len() {
        return Err(format!("{} toolpath points but {} feeds: expected one feed per point", points.len(), feeds.len()));
    }
    let res = settings.feed_resolution.max(0.0);
    let min_len = settings.min_segment_length.max(0.0);
    let mut edits = BTreeMap::new();
    let mut runs: Vec<Run> = Vec::new();
    let mut i = 1;
    while i < points.len() {
        let motion = points[i].motion;
        if points[i].kind != MotionKind::Feed || points[i].operation != points[i - 1].operation {
            i += 1;
            continue;
        }
        let start = points[i - 1].arc_length;
        let programmed = points[i].feed;
        runs.clear();
        let mut j = i;
        while j < points.len()
            && points[j].motion == motion
            && points[j].kind == MotionKind::Feed
            && points[j].operation == points[i].operation
        {
            let f = feeds[j];
            if !(f.is_finite() && f > 0.0) {
                return Err(format!(
                    "point {j} (motion {motion}, line {}): feed {f} m/s: expected a positive number",
                    points[j].line
                ));
            }
            let end = points[j].arc_length - start;
            match runs.last_mut() {
                Some(r) if r.max.max(f) <= r.min.min(f) * (1.0 + res) => {
                    r.end = end;
                    r.min = r.min.min(f);
                    r.max = r.max.max(f);
                }
                _ => runs.push(Run { end, min: f, max: f }),
            }
            j += 1;
        }
        i = j;
        let length = runs.last().map_or(0.0, |r| r.end);
        if length <= 0.0 {
            continue;
        }
        merge_short_runs(&mut runs, min_len);
        let edit = match runs.as_slice() {
            [one] => {
                if (one.min - programmed).abs() <= 1e-12 * programmed.abs() {
                    continue;
                }
                FeedEdit::Set(one.min)
            }
            many => FeedEdit::Split(
                many.iter()
                    .enumerate()
                    .map(|(k, r)| FeedSegment {
                        end_fraction: if k + 1 == many.len() { 1.0 } else { r.end / length },
                        feed: r.min,
                    })
                    .collect(),
            ),
        };
        edits.insert(motion, edit);
    }
    Ok(edits)
}

/// Per-motion corrected edits ([`FeedEdit::Corrected`]) of a compensated toolpath. `points` are
/// a program's toolpath points ([`program_points`]), `feeds[i]` [m/s] the feed of the segment
/// ending at point `i`, `corrections[i]` [m] the commanded-minus-nominal position of point `i`
/// in the part frame. Every cutting motion with a correction or a feed change gets an edit; the
/// corrections are rotated into the motion's target frame
/// ([`crate::nc::motion_toolpath::target_frame_in_part`]). A feed motion of zero length (no
/// points of its own, e.g. a repeated target) right after a corrected motion gets that motion's
/// end correction, so that the tool stays there. Errors: lengths differ, a feed is not a finite
/// positive number, a correction is not finite.
pub fn compensation_edits(
    program: &NcProgram,
    ctx: &ToolpathContext<'_>,
    points: &[ClPoint],
    feeds: &[f64],
    corrections: &[nalgebra::Vector3<f64>],
    settings: &CompensationEditSettings,
) -> Result<BTreeMap<usize, FeedEdit>, String> {
    if points.len() != feeds.len() || points.len() != corrections.len() {
        return Err(format!(
            "{} toolpath points, {} feeds and {} corrections: expected one of each per point",
            points.len(),
            feeds.len(),
            corrections.len()
        ));
    }
    let tol = settings.correction_tolerance.max(0.0);
    let res = settings.feed_resolution.max(0.0);
    let mut edits = BTreeMap::new();
    // Part-frame correction and feed at the end of each corrected motion.
    let mut last_correction: BTreeMap<usize, (nalgebra::Vector3<f64>, f64)> = BTreeMap::new();
    let mut i = 1;
    while i < points.len() {
        let motion = points[i].motion;
        if points[i].kind != MotionKind::Feed || points[i].operation != points[i - 1].operation {
            i += 1;
            continue;
        }
        let start = points[i - 1].arc_length;
        let mut j = i;
        while j < points.len()
            && points[j].motion == motion
            && points[j].kind == MotionKind::Feed
            && points[j].operation == points[i].operation
        {
            let (f, c) = (feeds[j], corrections[j]);
            if !(f.is_finite() && f > 0.0) {
                return Err(format!(
                    "point {j} (motion {motion}, line {}): feed {f} m/s: expected a positive number",
                    points[j].line
                ));
            }
            if !c.iter().all(|v| v.is_finite()) {
                return Err(format!(
                    "point {j} (motion {motion}, line {}): correction {c:?}: expected finite values",
                    points[j].line
                ));
            }
            j += 1;
        }
        let range = i..j;
        i = j;
        let length = points[range.end - 1].arc_length - start;
        if length <= 0.0 {
            continue;
        }
        let programmed = points[range.start].feed;
        let changed = range.clone().any(|k| corrections[k].norm() > 1e-12 || (feeds[k] - programmed).abs() > 1e-12 * programmed);
        if !changed {
            continue;
        }
        let Some(frame) = crate::nc::motion_toolpath::target_frame_in_part(program, motion, ctx) else {
            return Err(format!("motion {motion}: the program has {} motions", program.motions.len()));
        };
        // Corrections and fractions of the motion's points; keep the ends of straight runs.
        let fraction = |k: usize| if k + 1 == range.end { 1.0 } else { (points[k].arc_length - start) / length };
        let kept = keep_points(range.clone(), &fraction, corrections, feeds, tol, res);
        let mut segments = Vec::with_capacity(kept.len());
        let mut prev = range.start;
        for &k in &kept {
            let feed = (prev..=k).map(|q| feeds[q]).fold(f64::INFINITY, f64::min);
            let t = frame.r.transpose() * corrections[k];
            segments.push(CorrectedSegment { end_fraction: fraction(k), feed, correction: TargetCorrection::translation(t) });
            prev = k + 1;
        }
        last_correction.insert(motion, (corrections[range.end - 1], feeds[range.end - 1]));
        edits.insert(motion, FeedEdit::Corrected(segments));
    }
    // Motions of zero length (no points of their own) right after a corrected motion stay at
    // its corrected end, or the tool would jump back to the nominal point there.
    for (motion, m) in program.motions.iter().enumerate().skip(1) {
        if edits.contains_key(&motion)
            || matches!(m.interpolation, crate::nc::Interpolation::Rapid | crate::nc::Interpolation::Joint)
            || points.iter().any(|p| p.motion == motion && p.kind == MotionKind::Feed)
        {
            continue;
        }
        let Some(&(c, feed)) = last_correction.get(&(motion - 1)) else { continue };
        let Some(frame) = crate::nc::motion_toolpath::target_frame_in_part(program, motion, ctx) else { continue };
        let correction = TargetCorrection::translation(frame.r.transpose() * c);
        edits.insert(motion, FeedEdit::Corrected(vec![CorrectedSegment { end_fraction: 1.0, feed, correction }]));
        last_correction.insert(motion, (c, feed));
    }
    Ok(edits)
}

/// The points of `range` (one motion, preceded by its start point) that end corrected
/// segments: the last one, and each point that cannot be left out because the correction
/// leaves the straight interpolation between the kept neighbours by more than `tol`, or the
/// feed changes by more than `res`, somewhere along the merged piece.
fn keep_points(
    range: std::ops::Range<usize>,
    fraction: &dyn Fn(usize) -> f64,
    corrections: &[nalgebra::Vector3<f64>],
    feeds: &[f64],
    tol: f64,
    res: f64,
) -> Vec<usize> {
    let fits = |a: usize, e: usize| {
        let (fa, fe) = (fraction(a), fraction(e));
        let (lo, hi) = (a + 1..=e).map(|q| feeds[q]).fold((f64::INFINITY, 0.0f64), |(l, h), f| (l.min(f), h.max(f)));
        hi <= lo * (1.0 + res)
            && (a + 1..e).all(|q| {
                let t = if fe > fa { (fraction(q) - fa) / (fe - fa) } else { 0.0 };
                (corrections[a] + (corrections[e] - corrections[a]) * t - corrections[q]).norm() <= tol
            })
    };
    let mut kept = Vec::new();
    let mut a = range.start.saturating_sub(1);
    for k in range.start..range.end.saturating_sub(1) {
        if !fits(a, k + 1) {
            kept.push(k);
            a = k;
        }
    }
    kept.push(range.end - 1);
    kept
}

/// Merge runs shorter than `min_len` into the neighbour with the closer feed (the merged run
/// keeps the smaller feed) until every run is long enough or one is left.
fn merge_short_runs(runs: &mut Vec<Run>, min_len: f64) {
    loop {
        let len = |k: usize, runs: &[Run]| runs[k].end - if k == 0 { 0.0 } else { runs[k - 1].end };
        let Some(k) = (0..runs.len()).filter(|&k| len(k, runs) < min_len).min_by(|&a, &b| len(a, runs).total_cmp(&len(b, runs)))
        else {
            return;
        };
        if runs.len() < 2 {
            return;
        }
        let into_previous = match (k.checked_sub(1), (k + 1 < runs.len()).then_some(k + 1)) {
            (Some(p), Some(n)) => (runs[p].min - runs[k].min).abs() <= (runs[n].min - runs[k].min).abs(),
            (Some(_), None) => true,
            _ => false,
        };
        let (a, b) = if into_previous { (k - 1, k) } else { (k, k + 1) };
        runs[a] = Run { end: runs[b].end, min: runs[a].min.min(runs[b].min), max: runs[a].max.max(runs[b].max) };
        runs.remove(b);
    }
}

/// The placement edit of moving the workpiece from `old` to `new` (the workpiece frame in the
/// robot base, Eq. 1); `None` when the frames agree.
pub fn placement_edit(old: &Cell, new: &Cell) -> Option<PlacementEdit> {
    let (a, b) = (old.part_in_base(), new.part_in_base());
    if (a.p - b.p).norm() < 1e-12 && (a.r - b.r).norm() < 1e-12 {
        return None;
    }
    Some(PlacementEdit { old_frame: a.to_isometry(), new_frame: b.to_isometry() })
}

/// Write `program` with `edits` through its dialect's writer.
pub fn rewrite_program(program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    // A feed set to the one programmed is no edit: the writers keep an unedited motion's feed
    // (also after an edited modal one), so the motion's bytes stay as they are.
    let same = |m: &usize, e: &FeedEdit| matches!(e, FeedEdit::Set(v) if program.motions.get(*m).is_some_and(|motion| is_programmed_feed(motion, *v)));
    if edits.feeds.iter().any(|(m, e)| same(m, e)) {
        let mut kept = edits.clone();
        kept.feeds.retain(|m, e| !same(m, e));
        return dialect_of(program.dialect).rewrite(program, &kept, options);
    }
    dialect_of(program.dialect).rewrite(program, edits, options)
}

/// The programs of a plan rewritten in their own dialects (not yet written: see
/// [`write_plan_programs`](crate::outputs::programs::write_plan_programs)).
#[derive(Debug, Clone, Default)]
pub struct PlanPrograms {
    /// Per rewritten operation (index in the job): the program's files as rewritten.
    pub rewritten: Vec<(usize, Vec<SourceFile>)>,
    /// Operations whose program could not be written in its dialect (the caller writes the
    /// G-code fallback for them).
    pub not_rewritten: Vec<usize>,
    /// What was assumed or left out, per operation.
    pub notes: Vec<String>,
}

/// The schedule's feeds on a program's own points: the feed of each point's segment is the
/// job feed at the segment's middle (by path length along the operation). The job's toolpath
/// and the program's are the same path (checked: the positions at equal path length agree to
/// `tolerance` [m]); `None` if they do not.
fn feeds_on_program_points(
    program_points: &[ClPoint],
    job_points: &[ClPoint],
    job_feeds: &[f64],
    tolerance: f64,
) -> Option<Vec<f64>> {
    if program_points.len() == job_points.len()
        && program_points.iter().zip(job_points).all(|(a, b)| (a.position - b.position).norm() <= 1e-9 && a.motion == b.motion)
    {
        return Some(job_feeds.to_vec());
    }
    // The readers may start at different points (the G-code toolpath reader starts at the
    // origin, the motion model at the first target): align the path lengths at the program's
    // first point.
    let first = program_points.first()?;
    let j0 = job_points.iter().position(|q| (q.position - first.position).norm() <= tolerance)?;
    let offset = job_points[j0].arc_length - first.arc_length;
    let end = |p: &[ClPoint]| p.last().map_or(0.0, |q| q.arc_length);
    if (end(program_points) + offset - end(job_points)).abs() > tolerance {
        return None;
    }
    let mut out = Vec::with_capacity(program_points.len());
    for (k, p) in program_points.iter().enumerate() {
        let s = offset + if k == 0 { 0.0 } else { 0.5 * (program_points[k - 1].arc_length + p.arc_length) };
        let j = job_points.partition_point(|q| q.arc_length < s).min(job_points.len().saturating_sub(1));
        let q = job_points.get(j)?;
        // The job point ends the segment holding s: p lies on it, at most one segment away.
        let step = if j > 0 { q.arc_length - job_points[j - 1].arc_length } else { 0.0 };
        if (p.position - q.position).norm() > step + (p.arc_length + offset - q.arc_length).abs() + tolerance {
            return None;
        }
        out.push(job_feeds[j]);
    }
    Some(out)
}

/// The corrections (part frame [m]) on a program's own points: linear in path length between
/// the job's points (aligned like [`feeds_on_program_points`]); `None` if the paths differ.
fn corrections_on_program_points(
    program_points: &[ClPoint],
    job_points: &[ClPoint],
    job_corrections: &[nalgebra::Vector3<f64>],
    tolerance: f64,
) -> Option<Vec<nalgebra::Vector3<f64>>> {
    if program_points.len() == job_points.len()
        && program_points.iter().zip(job_points).all(|(a, b)| (a.position - b.position).norm() <= 1e-9 && a.motion == b.motion)
    {
        return Some(job_corrections.to_vec());
    }
    let first = program_points.first()?;
    let j0 = job_points.iter().position(|q| (q.position - first.position).norm() <= tolerance)?;
    let offset = job_points[j0].arc_length - first.arc_length;
    let mut out = Vec::with_capacity(program_points.len());
    for p in program_points {
        let s = offset + p.arc_length;
        let j = job_points.partition_point(|q| q.arc_length < s).min(job_points.len().saturating_sub(1));
        let q = job_points.get(j)?;
        let (c, at) = match j.checked_sub(1).map(|i| (&job_points[i], i)) {
            Some((r, i)) if q.arc_length > r.arc_length && s < q.arc_length => {
                let t = ((s - r.arc_length) / (q.arc_length - r.arc_length)).clamp(0.0, 1.0);
                (job_corrections[i] + (job_corrections[j] - job_corrections[i]) * t, r.position + (q.position - r.position) * t)
            }
            _ => (job_corrections[j], q.position),
        };
        if (p.position - at).norm() > tolerance {
            return None;
        }
        out.push(c);
    }
    Some(out)
}

/// The programs of a plan (per-point `feeds` on the job's toolpath `points`, the plan's `cell`)
/// rewritten in their own dialects: feed edits from the schedule ([`feed_edits`]) and the
/// placement edit from the job's cell to `cell`. An operation whose program is not a dialect
/// program (Excel interchange), whose toolpath differs from the dialect reader's, or whose
/// writer rejects the edits is listed in [`PlanPrograms::not_rewritten`] with a note. A
/// placement the writer rejects is left out (with a note) and the feeds are still written.
pub fn scheduled_programs(
    job: &Job,
    inputs: &JobInputs,
    points: &[ClPoint],
    feeds: &[f64],
    cell: &Cell,
    settings: &FeedEditSettings,
) -> Result<PlanPrograms, String> {
    plan_programs(job, inputs, points, feeds, None, cell, settings, &CompensationEditSettings::default())
}

/// The compensated programs of a plan rewritten in their own dialects, like
/// [`scheduled_programs`]: `commanded` are the compensated points of the job's toolpath
/// `points` (same indices, part frame, `robomach::compensation`), `feeds` the plan's feeds;
/// every cutting motion becomes straight moves to its corrected points
/// ([`compensation_edits`]). The placement edit from the job's cell to `cell` is written too.
pub fn compensated_programs(
    job: &Job,
    inputs: &JobInputs,
    points: &[ClPoint],
    commanded: &[ClPoint],
    feeds: &[f64],
    cell: &Cell,
    settings: &CompensationEditSettings,
) -> Result<PlanPrograms, String> {
    if commanded.len() != points.len() {
        return Err(format!(
            "{} compensated points for {} toolpath points: expected one per point",
            commanded.len(),
            points.len()
        ));
    }
    let deltas: Vec<nalgebra::Vector3<f64>> = commanded.iter().zip(points).map(|(c, p)| c.position - p.position).collect();
    plan_programs(job, inputs, points, feeds, Some(&deltas), cell, &FeedEditSettings::default(), settings)
}

/// The programs of an optimization's robomach plan with the default edit settings: scheduled
/// (its feeds and placement, [`scheduled_programs`]) and, when the job compensates, compensated
/// ([`compensated_programs`]).
pub fn optimized_programs(
    job: &Job,
    inputs: &JobInputs,
    o: &Optimization,
) -> Result<(PlanPrograms, Option<PlanPrograms>), String> {
    let (points, plan) = (&o.points, &o.ours);
    let mut scheduled = scheduled_programs(job, inputs, points, &plan.feed, &plan.cell, &FeedEditSettings::default())?;
    let placed = placement_edit(&job.cell, &plan.cell).is_some();
    let s = &plan.summary;
    let left_out = s.unreachable + s.out_of_limits;
    let mut changes = vec!["feeds of the robomach optimize schedule".to_string()];
    if placed {
        changes.push("workpiece placement of the robomach optimize plan".to_string());
    }
    let label = ProgramLabel {
        changes: changes.clone(),
        max_deviation: Some(s.base.max_norm),
        left_out,
        deviation_basis: "period-mean |d|".into(),
        program_name: None,
    };
    label_plan(inputs, &mut scheduled, &label)?;
    let compensated = match &o.compensation {
        Some(c) => {
            let mut compensated = compensated_programs(
                job,
                inputs,
                points,
                &c.points,
                &plan.feed,
                &plan.cell,
                &CompensationEditSettings::default(),
            )?;
            changes.push(if c.converged {
                "targets moved by the robomach deflection compensation".to_string()
            } else {
                format!("targets moved by the robomach deflection compensation, not converged after {} iterations", c.iterations)
            });
            let label = ProgramLabel {
                changes,
                max_deviation: Some(c.max_residual()),
                left_out,
                deviation_basis: "residual from the nominal path".into(),
                program_name: None,
            };
            label_plan(inputs, &mut compensated, &label)?;
            Some(compensated)
        }
        None => None,
    };
    Ok((scheduled, compensated))
}

/// Give every rewritten program of `plan` the header of `label` ([`label_program`]).
fn label_plan(inputs: &JobInputs, plan: &mut PlanPrograms, label: &ProgramLabel) -> Result<(), String> {
    for (i, files) in &mut plan.rewritten {
        if let Some(OperationInput::Program(program)) = inputs.operations.get(*i) {
            *files = label_program(program.dialect, &program.files, std::mem::take(files), label)?;
        }
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn plan_programs(
    job: &Job,
    inputs: &JobInputs,
    points: &[ClPoint],
    feeds: &[f64],
    corrections: Option<&[nalgebra::Vector3<f64>]>,
    cell: &Cell,
    settings: &FeedEditSettings,
    compensation: &CompensationEditSettings,
) -> Result<PlanPrograms, String> {
    let what = if corrections.is_some() { "compensated" } else { "scheduled" };
    let mut out = PlanPrograms::default();
    let chain = robomach::kinematics::Chain::new(&job.robot);
    let ctx = ToolpathContext {
        robot: Some(&job.robot),
        chain: &chain,
        tcp: job.cell.tcp_frame(),
        part_in_base: job.cell.part_in_base(),
    };
    let placement = placement_edit(&job.cell, cell);
    for (i, (op, input)) in job.operations.iter().zip(&inputs.operations).enumerate() {
        let name = op.program.display();
        let OperationInput::Program(program) = input else {
            out.not_rewritten.push(i);
            continue;
        };
        let range = points
            .iter()
            .position(|p| p.operation == i)
            .map(|a| a..a + points[a..].iter().take_while(|p| p.operation == i).count());
        let Some(range) = range else {
            out.not_rewritten.push(i);
            continue;
        };
        let tolerance = 10.0 * job.chord_tolerance + 1e-6;
        let mapped = program_points(program, &ctx, job.chord_tolerance, job.sample_spacing, i).ok().and_then(|mine| {
            let f = feeds_on_program_points(&mine, &points[range.clone()], &feeds[range.clone()], tolerance)?;
            let c = match corrections {
                Some(c) => Some(corrections_on_program_points(&mine, &points[range.clone()], &c[range.clone()], tolerance)?),
                None => None,
            };
            Some((f, c, mine))
        });
        let Some((program_feeds, program_corrections, mine)) = mapped else {
            out.notes.push(format!(
                "{name}: the dialect reader's toolpath differs from the job's: the {what} program is written as G-code"
            ));
            out.not_rewritten.push(i);
            continue;
        };
        let feeds = match &program_corrections {
            Some(c) => compensation_edits(program, &ctx, &mine, &program_feeds, c, compensation)?,
            None => feed_edits(&mine, &program_feeds, settings)?,
        };
        let mut edits = ProgramEdits { feeds, placement, max_lines_per_file: None };
        let files = match rewrite_program(program, &edits, &job.nc_options) {
            Ok(f) => f,
            Err(e) if edits.placement.is_some() => {
                edits.placement = None;
                match rewrite_program(program, &edits, &job.nc_options) {
                    Ok(f) => {
                        out.notes.push(format!(
                            "{name}: the new placement is not written into the program ({e}): set it up from the setup file"
                        ));
                        f
                    }
                    Err(e) => {
                        out.notes.push(format!("{name}: not rewritten in its dialect: {e}"));
                        out.not_rewritten.push(i);
                        continue;
                    }
                }
            }
            Err(e) => {
                out.notes.push(format!("{name}: not rewritten in its dialect: {e}"));
                out.not_rewritten.push(i);
                continue;
            }
        };
        out.rewritten.push((i, files));
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use robomach::toolpath::PathVertex;

    /// A rapid to the origin, then two straight feed motions of 100 mm and 40 mm along x at
    /// 20 mm/s, sampled every 10 mm.
    fn points() -> Vec<ClPoint> {
        let v = |x: f64, kind: MotionKind, motion: usize| PathVertex {
            position: Vector3::new(x, 0.0, 0.0),
            tool_axis: Vector3::z_axis(),
            tool_x: None,
            feed: if kind == MotionKind::Feed { 0.02 } else { 0.0 },
            kind,
            motion,
            line: motion + 1,
        };
        resample(&[v(0.0, MotionKind::Rapid, 0), v(0.1, MotionKind::Feed, 1), v(0.14, MotionKind::Feed, 2)], 0.01, 0)
    }

    #[test]
    fn constant_and_changing_schedules_become_set_and_split() {
        let p = points();
        let exact = FeedEditSettings { min_segment_length: 0.0, feed_resolution: 0.0 };
        // Unchanged feeds: no edits.
        let same: Vec<f64> = p.iter().map(|q| q.feed).collect();
        assert!(feed_edits(&p, &same, &exact).unwrap().is_empty());
        // Motion 1 at 15 mm/s for its first 30 mm, 12 mm/s after; motion 2 at 18 mm/s.
        let f: Vec<f64> = p
            .iter()
            .map(|q| if q.motion == 1 { if q.arc_length <= 0.03 + 1e-12 { 0.015 } else { 0.012 } } else { 0.018 })
            .collect();
        let e = feed_edits(&p, &f, &exact).unwrap();
        assert_eq!(e.len(), 2);
        let FeedEdit::Split(s) = &e[&1] else { panic!("{e:?}") };
        assert_eq!(s.len(), 2);
        assert!((s[0].end_fraction - 0.3).abs() < 1e-12 && s[0].feed == 0.015);
        assert!(s[1].end_fraction == 1.0 && s[1].feed == 0.012);
        assert_eq!(e[&2], FeedEdit::Set(0.018));
        // A 10 mm dip below the minimum segment length joins its neighbour, at the smaller feed.
        let dip: Vec<f64> =
            p.iter().map(|q| if q.motion == 1 && (q.arc_length - 0.05).abs() < 1e-9 { 0.01 } else { q.feed }).collect();
        let e = feed_edits(&p, &dip, &FeedEditSettings { min_segment_length: 0.015, feed_resolution: 0.0 }).unwrap();
        let FeedEdit::Split(s) = &e[&1] else { panic!("{e:?}") };
        assert_eq!(s.len(), 2, "{s:?}");
        assert!((s[0].end_fraction - 0.5).abs() < 1e-12 && s[0].feed == 0.01 && s[1].feed == 0.02, "{s:?}");
        // Every point's written feed is at most the schedule's.
        let written = |q: &ClPoint| s.iter().find(|g| (q.arc_length) / 0.1 <= g.end_fraction + 1e-12).unwrap().feed;
        assert!(p.iter().filter(|q| q.motion == 1).all(|q| written(q) <= dip[p.iter().position(|r| r == q).unwrap()] + 1e-15));
        // Within the feed resolution: one Set at the smallest feed.
        let wobble: Vec<f64> =
            p.iter().enumerate().map(|(k, q)| if q.motion == 2 { 0.018 * (1.0 + 0.001 * k as f64) } else { q.feed }).collect();
        let e = feed_edits(&p, &wobble, &FeedEditSettings { min_segment_length: 0.0, feed_resolution: 0.01 }).unwrap();
        assert_eq!(e.len(), 1);
        let FeedEdit::Set(v) = e[&2] else { panic!() };
        let first = p.iter().position(|q| q.motion == 2).unwrap();
        assert!((v - 0.018 * (1.0 + 0.001 * first as f64)).abs() < 1e-15, "the smallest feed: the first point of motion 2");
        // Bad input is an error, not a panic.
        assert!(feed_edits(&p, &f[1..], &exact).is_err());
        let mut bad = f.clone();
        bad[5] = f64::NAN;
        assert!(feed_edits(&p, &bad, &exact).unwrap_err().contains("positive"));
    }

    /// Corrections linear along the first 50 mm of a 100 mm line, then bending: the kept
    /// segment ends reproduce every point's correction within the tolerance (linear
    /// interpolation between them), the bend and the feed change are kept, the straight run is
    /// one segment, and the feed written is the smallest of the merged points'.
    #[test]
    fn compensation_edits_keep_the_bends_and_reproduce_the_corrections() {
        let text = "G21 G90 G94\nG0 X0 Y0 Z0\nG1 X100 F1200\nG1 X140\n";
        let files = vec![SourceFile { name: "t.nc".into(), path: None, text: text.into() }];
        let program = crate::nc::gcode_program::Gcode.parse(files, &NcOptions::default()).unwrap();
        let robot = robomach::robot::Robot::gp225();
        let cell = Cell::default_demo();
        let chain = robomach::kinematics::Chain::new(&robot);
        let ctx =
            ToolpathContext { robot: Some(&robot), chain: &chain, tcp: cell.tcp_frame(), part_in_base: cell.part_in_base() };
        let p = program_points(&program, &ctx, 1e-5, 0.002, 0).unwrap();
        let c: Vec<Vector3<f64>> = p
            .iter()
            .map(|q| {
                let x = q.position.x;
                if q.kind != MotionKind::Feed {
                    Vector3::zeros()
                } else if x <= 0.05 + 1e-12 {
                    Vector3::new(0.0, 1e-3 * x, 0.0)
                } else if q.motion == 1 {
                    Vector3::new(0.0, 5e-5 + 2e-2 * (x - 0.05).powi(2), 1e-5)
                } else {
                    Vector3::new(0.0, 1e-4, 1e-5)
                }
            })
            .collect();
        let feeds_of = |q: &ClPoint| if q.motion == 2 && q.position.x > 0.12 { 0.015 } else { 0.02 };
        let feeds: Vec<f64> = p.iter().map(feeds_of).collect();
        let settings = CompensationEditSettings { correction_tolerance: 1e-6, feed_resolution: 0.0 };
        let e = compensation_edits(&program, &ctx, &p, &feeds, &c, &settings).unwrap();
        let FeedEdit::Corrected(s1) = &e[&1] else { panic!("{e:?}") };
        assert!(s1.len() < 30, "merged: {} segments", s1.len());
        assert!(s1.iter().any(|s| (s.end_fraction - 0.5).abs() < 1e-9), "the bend at 50 mm is kept: {s1:?}");
        assert!(s1.iter().all(|s| s.feed == 0.02));
        // Every point of motion 1 is reproduced by the interpolation of the kept ends.
        let start = Vector3::zeros();
        for (q, cq) in p.iter().zip(&c).filter(|(q, _)| q.motion == 1 && q.kind == MotionKind::Feed) {
            let f = q.position.x / 0.1;
            let k = s1.partition_point(|s| s.end_fraction < f - 1e-12);
            let (f0, c0) = if k == 0 { (0.0, start) } else { (s1[k - 1].end_fraction, s1[k - 1].correction.translation) };
            let (f1, c1) = (s1[k].end_fraction, s1[k].correction.translation);
            let interp = c0 + (c1 - c0) * ((f - f0) / (f1 - f0));
            assert!((interp - cq).norm() <= 1e-6 + 1e-12, "x = {}: {interp:?} vs {cq:?}", q.position.x);
        }
        // Motion 2: the feed change after 120 mm is the one inner segment end (at the last point
        // before it); the constant correction merges.
        let FeedEdit::Corrected(s2) = &e[&2] else { panic!("{e:?}") };
        let last_fast = p.iter().filter(|q| q.motion == 2 && feeds_of(q) == 0.02).map(|q| q.position.x).fold(0.0, f64::max);
        assert_eq!(s2.len(), 2, "{s2:?}");
        assert!((s2[0].end_fraction - (last_fast - 0.1) / 0.04).abs() < 1e-9, "{s2:?} vs {last_fast}");
        assert!(s2[0].feed == 0.02 && s2[1].feed == 0.015, "{s2:?}");
        // No change at all: no edit; bad input: errors.
        let zero = vec![Vector3::zeros(); p.len()];
        let same: Vec<f64> = p.iter().map(|q| q.feed).collect();
        assert!(compensation_edits(&program, &ctx, &p, &same, &zero, &settings).unwrap().is_empty());
        assert!(compensation_edits(&program, &ctx, &p, &same[1..], &zero, &settings).is_err());
        let mut bad = c.clone();
        bad[5] = Vector3::new(f64::NAN, 0.0, 0.0);
        assert!(compensation_edits(&program, &ctx, &p, &feeds, &bad, &settings).unwrap_err().contains("finite"));
    }

    /// What a corrected G-code motion cannot be, as clear errors naming the block: G91, a
    /// rapid, and an uncorrected arc starting at a corrected point.
    #[test]
    fn corrected_gcode_errors_name_the_block() {
        use crate::nc::{CorrectedSegment, TargetCorrection};
        let edit = |k: usize| {
            let seg = CorrectedSegment {
                end_fraction: 1.0,
                feed: 0.02,
                correction: TargetCorrection::translation(Vector3::y() * 1e-4),
            };
            ProgramEdits { feeds: [(k, FeedEdit::Corrected(vec![seg]))].into_iter().collect(), ..Default::default() }
        };
        let err = |text: &str, k: usize| {
            let files = vec![SourceFile { name: "t.nc".into(), path: None, text: text.into() }];
            let p = crate::nc::gcode_program::Gcode.parse(files, &NcOptions::default()).unwrap();
            rewrite_program(&p, &edit(k), &NcOptions::default()).unwrap_err().to_string()
        };
        assert!(err("G21 G91\nG1 X10 F100\n", 0).contains("G91"));
        assert!(err("G21 G90\nG0 X10\n", 0).contains("rapid"));
        let e = err("G21 G90 G17\nG1 X10 F100\nG2 X20 Y0 I5 J0\n", 0);
        assert!(e.contains("t.nc:3") && e.contains("expected it corrected too"), "{e}");
        // The same arc corrected too: fine, and written as G1.
        let files =
            vec![SourceFile { name: "t.nc".into(), path: None, text: "G21 G90 G17\nG1 X10 F100\nG2 X20 Y0 I5 J0\n".into() }];
        let p = crate::nc::gcode_program::Gcode.parse(files, &NcOptions::default()).unwrap();
        let mut both = edit(0);
        both.feeds.extend(edit(1).feeds);
        let out = rewrite_program(&p, &both, &NcOptions::default()).unwrap();
        assert_eq!(out[0].text, "G21 G90 G17\nG1 X10 F1200 Y0.1\nG1 X20 Y0.1\n", "{}", out[0].text);
    }

    #[test]
    fn placement_edit_is_the_part_frame_before_and_after() {
        let cell = robomach::cell::Cell::default_demo();
        assert!(placement_edit(&cell, &cell).is_none());
        let moved = Cell { placement: robomach::cell::Placement { x: 0.1, y: -0.05, z: 0.02, rotation: 0.3 }, ..cell };
        let e = placement_edit(&cell, &moved).unwrap();
        let p = nalgebra::Point3::new(0.01, 0.02, 0.03);
        assert!(((e.new_frame * p).coords - moved.part_in_base().transform_point(&p.coords)).norm() < 1e-12);
        assert!(((e.old_frame * p).coords - cell.part_in_base().transform_point(&p.coords)).norm() < 1e-12);
    }
}
