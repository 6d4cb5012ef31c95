//! From optimization results to program edits, and the one policy for writing rewritten
//! programs.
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
//!   out. [`write_compensated_programs`] writes them in the program's dialect.
//! - [`write_rewritten`]: outputs are written atomically; an original file is never
//!   overwritten unless [`Destination::InPlace`] is asked for, and then a backup
//!   (`<file>.bak`, or `<file>.bak.N` if that exists) is written first. Multi-file programs
//!   (INFORM `CALL JOB`, KRL `.src` + `.dat`, G-code subprograms, pages) write every changed or
//!   new file in place, or every file of the program into an output directory.

use crate::atomic_write::write_atomic_bytes;
use crate::diagnostics::Diagnostics;
use crate::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
use crate::nc::{
    CorrectedSegment, DialectKind, FeedEdit, FeedSegment, NcDialect, NcOptions, NcProgram, PlacementEdit, ProgramEdits,
    SourceFile, TargetCorrection,
};
use robomach::cell::Cell;
use robomach::toolpath::{ClPoint, MotionKind, resample};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    dialect_of(program.dialect).rewrite(program, edits, options)
}

/// Where rewritten files go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Destination<'a> {
    /// A file (a path with an extension, for a single-file result) or a directory (an existing
    /// one, a path without extension, or whenever the result has several files; created if
    /// missing; files keep their names). Never one of the program's own files.
    Output(&'a Path),
    /// Over the original files, each backed up first; only changed and new files are written.
    InPlace,
}

/// One file written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WrittenFile {
    /// Where it was written.
    pub path: PathBuf,
    /// The backup of the file it replaced (in place).
    pub backup: Option<PathBuf>,
    /// Whether the text differs from the program's file of the same name (or is new).
    pub changed: bool,
}

fn file_name_of(f: &SourceFile) -> String {
    f.path
        .as_ref()
        .and_then(|p| p.file_name())
        .or_else(|| Path::new(&f.name).file_name())
        .map_or_else(|| f.name.clone(), |n| n.to_string_lossy().into_owned())
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// The first free backup name: `<file>.bak`, then `<file>.bak.1`, `.bak.2`, ...
pub fn backup_path(path: &Path) -> PathBuf {
    let base = path.as_os_str().to_owned();
    let with = |suffix: &str| {
        let mut s = base.clone();
        s.push(suffix);
        PathBuf::from(s)
    };
    let first = with(".bak");
    if !first.exists() {
        return first;
    }
    (1u32..).map(|n| with(&format!(".bak.{n}"))).find(|p| !p.exists()).unwrap_or(first)
}

/// Write the rewritten files of `original` (see the module doc for the policy).
pub fn write_rewritten(
    original: &NcProgram,
    rewritten: &[SourceFile],
    destination: Destination<'_>,
) -> Result<Vec<WrittenFile>, String> {
    let unchanged = |f: &SourceFile| {
        original.files.iter().any(|o| match (&o.path, &f.path) {
            (Some(a), Some(b)) => a == b && o.text == f.text,
            _ => o.name == f.name && o.text == f.text,
        })
    };
    let originals: Vec<&Path> = original.files.iter().filter_map(|f| f.path.as_deref()).collect();
    let mut out = Vec::new();
    match destination {
        Destination::InPlace => {
            for f in rewritten.iter().filter(|f| !unchanged(f)) {
                let Some(path) = f.path.as_deref() else {
                    return Err(format!("{}: not read from disk: expected an output path (-o) instead of in-place", f.name));
                };
                let backup = if path.exists() {
                    let b = backup_path(path);
                    let old = std::fs::read(path).map_err(|e| format!("{}: cannot read for the backup: {e}", path.display()))?;
                    write_atomic_bytes(&b, &old).map_err(|e| format!("{}: cannot write the backup: {e}", b.display()))?;
                    Some(b)
                } else {
                    None
                };
                write_atomic_bytes(path, f.text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
                out.push(WrittenFile { path: path.to_path_buf(), backup, changed: true });
            }
        }
        Destination::Output(target) => {
            let as_dir = target.is_dir()
                || rewritten.len() > 1
                || target.extension().is_none()
                || target.as_os_str().to_string_lossy().ends_with(['/', '\\']);
            let mut targets: Vec<PathBuf> = Vec::with_capacity(rewritten.len());
            for f in rewritten {
                let p = if as_dir { target.join(file_name_of(f)) } else { target.to_path_buf() };
                if let Some(o) = originals.iter().find(|o| same_file(o, &p)) {
                    return Err(format!(
                        "{}: is a file of the program being rewritten: write elsewhere with -o, or pass --in-place (the original is then backed up)",
                        o.display()
                    ));
                }
                if targets.contains(&p) {
                    return Err(format!("{}: two files of the rewritten program have this name", p.display()));
                }
                targets.push(p);
            }
            if as_dir {
                std::fs::create_dir_all(target)
                    .map_err(|e| format!("{}: cannot create the output directory: {e}", target.display()))?;
            }
            for (f, p) in rewritten.iter().zip(targets) {
                write_atomic_bytes(&p, f.text.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
                out.push(WrittenFile { path: p, backup: None, changed: !unchanged(f) });
            }
        }
    }
    Ok(out)
}

/// The programs of a plan written in their own dialects.
#[derive(Debug, Clone, Default)]
pub struct PlanPrograms {
    /// Per rewritten operation (index in the job): the files written.
    pub written: Vec<(usize, Vec<WrittenFile>)>,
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

/// Write the programs of a plan (per-point `feeds` on the job's toolpath `points`, the plan's
/// `cell`) in their own dialects: feed edits from the schedule ([`feed_edits`]) and the
/// placement edit from the job's cell to `cell`, into `dir` (one sub-directory `op<N>` per
/// operation when the job has several). An operation whose program is not a dialect program
/// (Excel interchange), whose toolpath differs from the dialect reader's, or whose writer
/// rejects the edits is listed in [`PlanPrograms::not_rewritten`] with a note. A placement the
/// writer rejects is left out (with a note) and the feeds are still written.
pub fn write_plan_programs(
    job: &crate::job::Job,
    points: &[ClPoint],
    feeds: &[f64],
    cell: &Cell,
    dir: &Path,
    settings: &FeedEditSettings,
) -> Result<PlanPrograms, String> {
    write_programs(job, points, feeds, None, cell, dir, settings, &CompensationEditSettings::default())
}

/// Write the compensated programs of a plan in their own dialects, like
/// [`write_plan_programs`]: `commanded` are the compensated points of the job's toolpath
/// `points` (same indices, part frame, `robomach::compensation`), `feeds` the plan's feeds;
/// every cutting motion becomes straight moves to its corrected points
/// ([`compensation_edits`]). The placement edit from the job's cell to `cell` is written too.
pub fn write_compensated_programs(
    job: &crate::job::Job,
    points: &[ClPoint],
    commanded: &[ClPoint],
    feeds: &[f64],
    cell: &Cell,
    dir: &Path,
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
    write_programs(job, points, feeds, Some(&deltas), cell, dir, &FeedEditSettings::default(), settings)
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

#[allow(clippy::too_many_arguments)]
fn write_programs(
    job: &crate::job::Job,
    points: &[ClPoint],
    feeds: &[f64],
    corrections: Option<&[nalgebra::Vector3<f64>]>,
    cell: &Cell,
    dir: &Path,
    settings: &FeedEditSettings,
    compensation: &CompensationEditSettings,
) -> Result<PlanPrograms, String> {
    let what = if corrections.is_some() { "compensated" } else { "scheduled" };
    let mut out = PlanPrograms::default();
    let chain = robomach::kinematics::Chain::new(&job.robot);
    let ctx = ToolpathContext { chain: &chain, tcp: job.cell.tcp_frame(), part_in_base: job.cell.part_in_base() };
    let placement = placement_edit(&job.cell, cell);
    for (i, op) in job.operations.iter().enumerate() {
        let name = op.program.display();
        if crate::nc::registry::dialect_for(&op.program).is_none() {
            out.not_rewritten.push(i);
            continue;
        }
        let program = match crate::nc::registry::read_program(&op.program, &job.nc_options) {
            Ok(p) => p,
            Err(e) => {
                out.notes.push(format!("{name}: not rewritten: {e}"));
                out.not_rewritten.push(i);
                continue;
            }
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
        let mapped = program_points(&program, &ctx, job.chord_tolerance, job.sample_spacing, i).ok().and_then(|mine| {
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
            Some(c) => compensation_edits(&program, &ctx, &mine, &program_feeds, c, compensation)?,
            None => feed_edits(&mine, &program_feeds, settings)?,
        };
        let mut edits = ProgramEdits { feeds, placement, max_lines_per_file: None };
        let files = match rewrite_program(&program, &edits, &job.nc_options) {
            Ok(f) => f,
            Err(e) if edits.placement.is_some() => {
                edits.placement = None;
                match rewrite_program(&program, &edits, &job.nc_options) {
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
        let target = if job.operations.len() > 1 { dir.join(format!("op{}", i + 1)) } else { dir.to_path_buf() };
        std::fs::create_dir_all(&target).map_err(|e| format!("{}: cannot create the output directory: {e}", target.display()))?;
        out.written.push((i, write_rewritten(&program, &files, Destination::Output(&target))?));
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
        let ctx = ToolpathContext { chain: &chain, tcp: cell.tcp_frame(), part_in_base: cell.part_in_base() };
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

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("robomach-rewrite-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn outputs_never_overwrite_the_original_and_in_place_keeps_backups() {
        let dir = scratch("policy");
        let path = dir.join("a.nc");
        std::fs::write(&path, "G1 X1 F100\n").unwrap();
        let program = crate::nc::registry::read_program(&path, &NcOptions::default()).unwrap();
        let mut new = program.files.clone();
        new[0].text = "G1 X1 F80\n".into();
        // -o onto the original, or into its directory, is refused.
        assert!(write_rewritten(&program, &new, Destination::Output(&path)).unwrap_err().contains("--in-place"));
        assert!(write_rewritten(&program, &new, Destination::Output(&dir)).is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "G1 X1 F100\n");
        // -o elsewhere: a file.
        let w = write_rewritten(&program, &new, Destination::Output(&dir.join("b.nc"))).unwrap();
        assert_eq!(w, vec![WrittenFile { path: dir.join("b.nc"), backup: None, changed: true }]);
        assert_eq!(std::fs::read_to_string(dir.join("b.nc")).unwrap(), "G1 X1 F80\n");
        // In place: backups are numbered, never overwritten.
        let w = write_rewritten(&program, &new, Destination::InPlace).unwrap();
        assert_eq!(w[0].backup.as_deref(), Some(dir.join("a.nc.bak").as_path()));
        assert_eq!(std::fs::read_to_string(dir.join("a.nc.bak")).unwrap(), "G1 X1 F100\n");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "G1 X1 F80\n");
        let again = crate::nc::registry::read_program(&path, &NcOptions::default()).unwrap();
        let mut newer = again.files.clone();
        newer[0].text = "G1 X1 F60\n".into();
        let w = write_rewritten(&again, &newer, Destination::InPlace).unwrap();
        assert_eq!(w[0].backup.as_deref(), Some(dir.join("a.nc.bak.1").as_path()));
        assert_eq!(std::fs::read_to_string(dir.join("a.nc.bak")).unwrap(), "G1 X1 F100\n");
        assert_eq!(std::fs::read_to_string(dir.join("a.nc.bak.1")).unwrap(), "G1 X1 F80\n");
        // Unchanged files are not rewritten in place.
        assert!(write_rewritten(&again, &again.files, Destination::InPlace).unwrap().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Position of a target (in its own frame); `None` for joint targets.
    fn target_position(t: &crate::nc::Target) -> Option<Vector3<f64>> {
        match t {
            crate::nc::Target::Pose { pose, .. } => Some(pose.translation.vector),
            crate::nc::Target::ToolAxis { position, .. } => Some(*position),
            crate::nc::Target::Joints(_) => None,
        }
    }

    /// The point at path fraction `f` of a straight or circular (start, via, end) motion:
    /// computed here from the three points, independently of the writers.
    fn path_point(start: &Vector3<f64>, m: &crate::nc::Motion, f: f64) -> Vector3<f64> {
        let end = target_position(&m.target).unwrap();
        match &m.interpolation {
            crate::nc::Interpolation::Circular { via } => {
                let via = target_position(via).unwrap();
                // Circumcentre of start, via, end.
                let (a, b) = (via - start, end - start);
                let n = a.cross(&b);
                let c = start + (b.cross(&n) * a.norm_squared() + n.cross(&a) * b.norm_squared()) / (2.0 * n.norm_squared());
                let (u, nz) = (start - c, n.normalize());
                let angle = |p: &Vector3<f64>| {
                    let d = p - c;
                    d.dot(&nz.cross(&u)).atan2(d.dot(&u)).rem_euclid(std::f64::consts::TAU)
                };
                let sweep = angle(&end);
                nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(nz), sweep * f) * u + c
            }
            crate::nc::Interpolation::Helical { centre, axis, sweep } => {
                // Radius and height linear in the angle (the motion model's definition).
                let a = axis.into_inner();
                let radial = |p: &Vector3<f64>| (p - centre) - a * (p - centre).dot(&a);
                let (us, ue) = (radial(start), radial(&end));
                let (hs, he) = ((start - centre).dot(&a), (end - centre).dot(&a));
                let r = us.norm() + (ue.norm() - us.norm()) * f;
                centre + nalgebra::Rotation3::from_axis_angle(axis, sweep * f) * us.normalize() * r + a * (hs + (he - hs) * f)
            }
            _ => start + (end - start) * f,
        }
    }

    fn lines(text: &str) -> Vec<&str> {
        text.lines().collect()
    }

    /// A deterministic correction of 0.05 .. 0.3 mm per motion and segment.
    fn correction(k: usize, j: usize) -> Vector3<f64> {
        let t = (k * 7 + j * 3) as f64;
        Vector3::new(0.1e-3 * t.sin(), 0.2e-3 * (1.3 * t).cos(), 0.05e-3 * (1.0 + (0.7 * t).sin()))
    }

    /// Rewrite `path` with every straight, circular and helical cutting motion corrected (segments
    /// ending at 30 %, 70 % and 100 % of the path), re-parse it and check: the motions are the
    /// original ones with each corrected motion replaced by three straight moves whose targets
    /// are the original path's point there plus the correction (within `precision` [m]), at the
    /// segments' feeds (within `feed_tolerance`: absolute [m/s], relative); uncorrected targets unchanged; the
    /// lines away from the corrected motions unchanged and in order (after `normalize`: what
    /// a dialect renumbers, e.g. INFORM C indices).
    fn check_corrected_round_trip(
        path: &Path,
        options: &NcOptions,
        precision: f64,
        feed_tolerance: (f64, f64),
        normalize: fn(&str) -> String,
    ) {
        let p = crate::nc::registry::read_program(path, options).unwrap();
        check_corrected_program(&p, &path.display().to_string(), options, precision, feed_tolerance, normalize);
    }

    fn check_corrected_program(
        p: &NcProgram,
        name: &str,
        options: &NcOptions,
        precision: f64,
        feed_tolerance: (f64, f64),
        normalize: fn(&str) -> String,
    ) {
        use crate::nc::{CorrectedSegment, Feed, Interpolation, TargetCorrection};
        let cutting = |k: usize, m: &crate::nc::Motion| {
            k > 0
                && matches!(
                    m.interpolation,
                    Interpolation::Linear | Interpolation::Circular { .. } | Interpolation::Helical { .. }
                )
                && matches!(m.feed, Feed::Tcp(_))
                && target_position(&m.target).is_some()
                && target_position(&p.motions[k - 1].target).is_some()
                && p.motions[k - 1].frame == m.frame
        };
        let mut edits = ProgramEdits::default();
        for (k, m) in p.motions.iter().enumerate().filter(|(k, m)| cutting(*k, m)) {
            let Feed::Tcp(v) = m.feed else { unreachable!() };
            let segs = [0.3, 0.7, 1.0]
                .iter()
                .enumerate()
                .map(|(j, &f)| CorrectedSegment {
                    end_fraction: f,
                    feed: v * (0.8 + 0.1 * j as f64),
                    correction: TargetCorrection::translation(correction(k, j)),
                })
                .collect();
            edits.feeds.insert(k, FeedEdit::Corrected(segs));
        }
        assert!(edits.feeds.len() >= 3, "{name}: {} corrected motions", edits.feeds.len());
        let files = rewrite_program(p, &edits, options).unwrap_or_else(|e| panic!("{name}: {e}"));
        if std::env::var_os("ROBOMACH_SHOW_REWRITE").is_some() {
            for f in &files {
                eprintln!("==== {}\n{}", f.name, f.text);
            }
        }
        let q = dialect_of(p.dialect).parse(files.clone(), options).unwrap_or_else(|e| panic!("{name}: re-parse: {e}"));
        let added: usize = edits.feeds.len() * 2;
        assert_eq!(q.motions.len(), p.motions.len() + added, "{name}");
        let mut at = 0;
        for (k, m) in p.motions.iter().enumerate() {
            match edits.feeds.get(&k) {
                Some(FeedEdit::Corrected(segs)) => {
                    let start = target_position(&p.motions[k - 1].target).unwrap();
                    for s in segs {
                        let r = &q.motions[at];
                        assert_eq!(r.interpolation, Interpolation::Linear, "{name}: motion {k} -> {at}");
                        assert_eq!(r.frame, m.frame, "{name}: motion {k}");
                        let want = path_point(&start, m, s.end_fraction) + s.correction.translation;
                        let got = target_position(&r.target).unwrap();
                        assert!(
                            (got - want).norm() <= precision,
                            "{name}: motion {k} at {}: {got:?} vs {want:?} ({:.2e} m)",
                            s.end_fraction,
                            (got - want).norm()
                        );
                        let Feed::Tcp(f) = r.feed else { panic!("{name}: motion {k}: {:?}", r.feed) };
                        assert!(
                            (f - s.feed).abs() <= feed_tolerance.0 + feed_tolerance.1 * s.feed,
                            "{name}: motion {k}: feed {f} vs {}",
                            s.feed
                        );
                        at += 1;
                    }
                }
                _ => {
                    let r = &q.motions[at];
                    let (a, b) = (target_position(&m.target), target_position(&r.target));
                    match (a, b) {
                        (Some(a), Some(b)) => assert!((a - b).norm() <= 1e-9, "{name}: motion {k}: {a:?} vs {b:?}"),
                        _ => assert_eq!(m.target, r.target, "{name}: motion {k}"),
                    }
                    assert_eq!(m.feed, r.feed, "{name}: motion {k}");
                    at += 1;
                }
            }
        }
        // Lines away from the corrected motions (their statements and targets, what stands
        // between them and the motion before, and the next statement) are kept, in order.
        for (fi, f) in p.files.iter().enumerate() {
            let mut touched = std::collections::BTreeSet::new();
            let line_of = |off: usize| f.text[..off.min(f.text.len())].matches('\n').count();
            for &k in edits.feeds.keys() {
                let m = &p.motions[k];
                let mut spans = vec![m.statement];
                spans.extend(m.target_span);
                spans.extend(p.motions.get(k + 1).map(|n| n.statement));
                for sp in spans.iter().filter(|sp| sp.file == fi) {
                    touched.extend(line_of(sp.start)..=line_of(sp.end));
                }
                let prev = p.motions[k - 1].statement;
                if prev.file == fi && m.statement.file == fi && prev.end <= m.statement.start {
                    touched.extend(line_of(prev.end) + 1..line_of(m.statement.start));
                }
            }
            let out = files.iter().find(|o| o.name == f.name).unwrap_or_else(|| panic!("{name}: {} not written", f.name));
            let new: Vec<String> = lines(&out.text).into_iter().map(normalize).collect();
            let mut it = new.iter();
            for (li, l) in lines(&f.text).iter().enumerate() {
                if touched.contains(&li) {
                    continue;
                }
                let l = normalize(l);
                assert!(it.any(|n| *n == l), "{name}: {}: line {} `{l}` is not kept in order", f.name, li + 1);
            }
        }
    }

    fn same(l: &str) -> String {
        l.to_owned()
    }

    /// INFORM renumbers every C index and the `///NPOS` count when points are added.
    fn inform_numbering(l: &str) -> String {
        if l.starts_with("///NPOS") {
            return "///NPOS".into();
        }
        let b = l.as_bytes();
        let mut out = String::with_capacity(l.len());
        let mut i = 0;
        while i < b.len() {
            if b[i] == b'C' && b.len() >= i + 6 && b[i + 1..i + 6].iter().all(u8::is_ascii_digit) {
                out.push_str("C#");
                i += 6;
            } else {
                out.push(b[i] as char);
                i += 1;
            }
        }
        out
    }

    /// Fanuc renumbers the statements after an insertion and updates the /ATTR sizes.
    fn fanuc_numbering(l: &str) -> String {
        let t = l.trim_start();
        if ["LINE_COUNT", "PROG_SIZE", "MEMORY_SIZE"].iter().any(|k| t.starts_with(k)) {
            return String::new();
        }
        match t.split_once(':') {
            Some((n, rest)) if !n.is_empty() && n.bytes().all(|c| c.is_ascii_digit()) => format!("#:{rest}"),
            _ => l.to_owned(),
        }
    }

    #[test]
    fn corrected_cam_programs_reread_to_the_corrected_targets() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples");
        let o = NcOptions::default();
        // G-code: 3 decimals (0.5 um per axis, 0.87 um in 3D); F with 4 significant digits or more.
        check_corrected_round_trip(&root.join("gcode/bracket-finish.nc"), &o, 0.9e-6, (0.0, 1e-3), same);
        check_corrected_round_trip(&root.join("gcode/impeller-5axis.nc"), &o, 0.9e-6, (0.0, 1e-3), same);
        // APT: the files 4 decimals (at least 3 for new numbers).
        check_corrected_round_trip(&root.join("apt/bracket-5axis.cl"), &o, 0.9e-6, (0.0, 1e-3), same);
    }

    #[test]
    fn corrected_robot_programs_reread_to_the_corrected_targets() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples");
        let o = NcOptions::default();
        // INFORM: 3 decimals (mm); V= in mm/s with one decimal (0.05 mm/s).
        for f in ["inform/POCKET.JBI", "inform/FACE.JBI"] {
            check_corrected_round_trip(&root.join(f), &o, 0.9e-6, (0.05e-3 + 1e-9, 0.0), inform_numbering);
        }
        // KRL: 3 decimals; $VEL.CP in m/s with the site's decimals (new values: 6 significant).
        check_corrected_round_trip(&root.join("krl/POCKET_MILL.src"), &o, 0.9e-6, (1e-6, 1e-3), same);
        let krl = |n: &str| {
            let path = root.join("krl").join(n);
            crate::nc::SourceFile { name: n.into(), text: std::fs::read_to_string(&path).unwrap(), path: Some(path) }
        };
        let face = crate::nc::krl::Krl.parse(vec![krl("FACE_ILF.src"), krl("FACE_ILF.dat"), krl("$config.dat")], &o).unwrap();
        check_corrected_program(&face, "FACE_ILF", &o, 0.9e-6, (1e-6, 1e-3), same);
        // RAPID: new positions with at least 3 decimals; v_tcp within 0.5 %.
        // (FaceMill.prg cuts with TriggL, which is not corrected: its events would move.)
        for f in ["rapid/PocketMill.mod", "rapid/SurfaceFinish.mod"] {
            check_corrected_round_trip(&root.join(f), &o, 0.9e-6, (0.0, 5e-3), same);
        }
        // Fanuc: 3 decimals; mm/sec as integers (0.5 mm/s) unless the file writes decimals.
        for f in ["fanuc/POCKET_FINISH.LS", "fanuc/FACE_WORLD.LS"] {
            check_corrected_round_trip(&root.join(f), &o, 0.9e-6, (0.5e-3 + 1e-9, 0.0), fanuc_numbering);
        }
    }

    /// A job over one sample program in the GP225 cell (2 mm sampling).
    fn plan_job(dir: &Path, program: &Path) -> crate::job::Job {
        let toml = format!(
            "tolerance_mm = 0.2\n[path]\nsample_spacing_mm = 2\n[[operation]]\nprogram = \"{}\"\naxial_depth_mm = 8\nradial_depth_mm = 2\nmode = \"climb\"\nspindle_rpm = 11000\n",
            program.display()
        );
        let no_urdf =
            |_: &Path, _: Option<&str>, _: Option<[f64; 6]>| -> Result<robomach::robot::Robot, String> { Err("no URDF".into()) };
        crate::job::Job::from_toml(&toml, &dir.join("job.toml"), dir, &no_urdf).unwrap()
    }

    /// The time-optimal schedule of `job` with the tolerance at 70 % of the initial largest
    /// period-mean deviation, so that it binds somewhere.
    fn schedule(job: &crate::job::Job, tp: &crate::simulate::JobToolpath) -> (Vec<f64>, f64) {
        use robomach::quasi_static::{DeviationModel, deviations, poses_along_path};
        let model = DeviationModel::new(&job.robot, &job.cell).unwrap();
        let poses = poses_along_path(&model, &tp.points, &job.path);
        let before = deviations(&model, &tp.points, &poses, &tp.operations, &|_, _| {});
        let dmax = before.iter().filter(|d| d.cutting).map(|d| d.deviation_base.mean.norm()).fold(0.0, f64::max);
        let upper = 0.7 * dmax;
        let speeds: [f64; 6] = std::array::from_fn(|i| job.robot.joints[i].max_speed);
        let s = robomach::feed_schedule::linear_schedule(
            &model,
            &tp.points,
            &poses,
            &tp.operations,
            upper,
            robomach::deviation::ToleranceMetric::PeriodMean,
            &job.optimize.limits,
            &speeds,
        );
        (s.feed, upper)
    }

    /// The compensated program written in its dialect, re-read and re-simulated from scratch,
    /// lands the deflected tool on the nominal path. At every written corrected point (of the
    /// points the compensation compensates: cutting, with a prediction) the re-simulated mean
    /// tool position `p + d(p)` is within the compensation's own predicted residual of the
    /// nominal point, plus the file's coordinate rounding (0.87 um), the feed rounding's effect
    /// on the forces (1.5 |d| times the written feed's relative error) and a term for the feed
    /// direction: the simulator takes it from the written path, the compensation from the
    /// nominal one; where they differ by `a` below 2 mrad, `3 |d| a`, above (corners, where the
    /// correction changes fast, and arcs, written as 2 mm chords) a quarter of the uncompensated
    /// |d|. Where the direction is kept within 2 mrad (at least a quarter of the points) the
    /// largest re-simulated residual agrees with the reported one within those bounds. The uncompensated plan deviates by much more.
    #[test]
    fn compensated_programs_reread_and_resimulated_land_on_the_nominal_path() {
        use robomach::quasi_static::{DeviationModel, deviations, poses_along_path};
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples");
        for program in [root.join("gcode/bracket-finish.nc"), root.join("inform/FINISH.JBI")] {
            let name = program.display().to_string();
            let dir = scratch(&format!("comp-{}", program.file_stem().unwrap().to_string_lossy()));
            let job = plan_job(&dir, &program);
            let tp = crate::simulate::build_toolpath(&job).unwrap();
            let model = DeviationModel::new(&job.robot, &job.cell).unwrap();
            let c = robomach::compensation::compensate(&model, &tp.points, &job.path, &tp.operations, 1e-9, 30);
            assert!(c.converged, "{name}: {} iterations", c.iterations);
            let poses = poses_along_path(&model, &tp.points, &job.path);
            let before = deviations(&model, &tp.points, &poses, &tp.operations, &|_, _| {});
            let max_before = before.iter().filter(|d| d.cutting).map(|d| d.deviation_part.mean.norm()).fold(0.0, f64::max);
            assert!(max_before > 50e-6, "{name}: something to compensate ({max_before} m)");
            let feeds: Vec<f64> = tp.points.iter().map(|p| p.feed).collect();
            let out = dir.join("compensated");
            // Every sample point kept, so that the written vertices are the compensated points.
            let exact = CompensationEditSettings { correction_tolerance: 0.0, feed_resolution: 0.0 };
            let w = write_compensated_programs(&job, &tp.points, &c.points, &feeds, &job.cell, &out, &exact).unwrap();
            assert!(w.not_rewritten.is_empty(), "{name}: {:?}", w.notes);
            let job2 = plan_job(&dir, &out.join(program.file_name().unwrap()));
            let tp2 = crate::simulate::build_toolpath(&job2).unwrap();
            let sim = crate::simulate::simulate_toolpath(&job2, &job2.cell, &tp2, false).unwrap();
            // Coordinate rounding of the file (0.5 um per axis) and of the arithmetic.
            let tol = 0.87e-6 + 1e-7;
            let mut near = 0.0f64;
            let (mut matched, mut straight, mut worst) = (0, 0, 0.0f64);
            for (q, d) in tp2.points.iter().zip(&sim.points).filter(|(_, d)| d.cutting && d.status.has_deviation()) {
                let compensated = |k: usize| c.predicted[k].cutting && c.predicted[k].status.has_deviation();
                let Some(k) = (0..c.points.len()).filter(|&k| compensated(k)).min_by(|&a, &b| {
                    (c.points[a].position - q.position).norm().total_cmp(&(c.points[b].position - q.position).norm())
                }) else {
                    continue;
                };
                if (c.points[k].position - q.position).norm() > 1e-6 {
                    continue;
                }
                matched += 1;
                // The simulator takes the feed direction from the written (corrected) path, the
                // compensation the nominal one: where they differ by `turn`, the cutting force
                // turns with it and moves the deviation by about |d| turn (3 |d| turn allowed,
                // for the anisotropic compliance).
                let (a, b) = (q.feed_direction, tp.points[k].feed_direction);
                let turn = if a.norm() > 0.5 && b.norm() > 0.5 { a.angle(&b) } else { 0.0 };
                // The written feed's rounding scales the (affine in feed) forces by at most its
                // relative error, 1.5 times for the edge forces.
                let d1 = c.predicted[k].deviation_part.mean.norm();
                let feed_error = (q.feed - tp.points[k].feed).abs() / tp.points[k].feed;
                // Where the direction turns by more than 2 mrad, the force model's dependence on
                // it is not bounded here: the compensation must still remove three quarters of
                // the deviation.
                let allowed = tol + 1.5 * d1 * feed_error + if turn < 2e-3 { 3.0 * d1 * turn } else { 0.25 * d1 };
                let landed = (q.position + d.deviation_part.mean - tp.points[k].position).norm();
                assert!(
                    landed <= c.residual[k] + allowed,
                    "{name}: point {k}: lands {landed} m off (predicted {}, direction turned {turn} rad, |d| {d1} m, feed error {feed_error})",
                    c.residual[k]
                );
                if turn < 2e-3 {
                    straight += 1;
                    worst = worst.max(landed);
                    near = near.max(allowed);
                }
            }
            let cutting = c.predicted.iter().filter(|d| d.cutting && d.status.has_deviation()).count();
            assert!(matched * 10 >= cutting * 9, "{name}: {matched} of {cutting} cutting points written as vertices");
            assert!(
                straight * 4 >= matched && straight >= 10,
                "{name}: the feed direction is kept at only {straight} of {matched} points"
            );
            assert!((worst - c.max_residual()).abs() <= near, "{name}: re-simulated {worst} vs reported {}", c.max_residual());
            assert!(worst < 0.05 * max_before, "{name}: {worst} vs uncompensated {max_before}");
            let _ = std::fs::remove_dir_all(&dir);
        }
    }

    /// The feed of the re-read program's segment holding each original segment's middle.
    fn reread_feeds(points: &[ClPoint], reread: &[ClPoint]) -> Vec<f64> {
        (1..points.len())
            .map(|k| {
                let s = 0.5 * (points[k - 1].arc_length + points[k].arc_length);
                reread[reread.partition_point(|q| q.arc_length < s).min(reread.len() - 1)].feed
            })
            .collect()
    }

    /// The scheduled program written in its dialect, re-read and re-simulated, runs the
    /// schedule: exact edits (no merging) give the schedule's feed on every segment within the
    /// file's number formatting and the same predicted deviations; the default edits (5 mm
    /// segments, 1 % steps) never run faster than the schedule.
    #[test]
    fn scheduled_programs_reread_and_resimulated_give_the_schedule() {
        use robomach::quasi_static::{DeviationModel, deviations, poses_along_path};
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples");
        // INFORM V= with one decimal (0.1 mm/s); G-code F to a relative 1e-4.
        for (program, resolution) in
            [(root.join("inform/POCKET.JBI"), 0.05e-3 + 1e-9), (root.join("gcode/bracket-finish.nc"), 0.0)]
        {
            let dir = scratch(&format!("plan-{}", program.file_stem().unwrap().to_string_lossy()));
            let job = plan_job(&dir, &program);
            let tp = crate::simulate::build_toolpath(&job).unwrap();
            let (feeds, upper) = schedule(&job, &tp);
            let changed = tp.points.iter().zip(&feeds).filter(|(p, f)| (p.feed - **f).abs() > 1e-6).count();
            assert!(changed > 10, "{}: the schedule changes feeds ({changed})", program.display());
            for (settings, exact) in
                [(FeedEditSettings { min_segment_length: 0.0, feed_resolution: 0.0 }, true), (FeedEditSettings::default(), false)]
            {
                let out = dir.join(if exact { "exact" } else { "merged" });
                let w = write_plan_programs(&job, &tp.points, &feeds, &job.cell, &out, &settings).unwrap();
                assert!(w.not_rewritten.is_empty(), "{}: {:?}", program.display(), w.notes);
                let main = out.join(program.file_name().unwrap());
                let job2 = plan_job(&dir, &main);
                let tp2 = crate::simulate::build_toolpath(&job2).unwrap();
                let got = reread_feeds(&tp.points, &tp2.points);
                for k in 1..tp.points.len() {
                    if tp.points[k].kind != MotionKind::Feed {
                        continue;
                    }
                    let (want, have) = (feeds[k], got[k - 1]);
                    let tol = resolution + 2e-4 * want;
                    if exact {
                        assert!(
                            (have - want).abs() <= tol,
                            "{}: point {k}: written {have} vs schedule {want}",
                            program.display()
                        );
                    } else {
                        assert!(have <= want + tol, "{}: point {k}: written {have} above the schedule {want}", program.display());
                    }
                }
                if exact {
                    // Re-simulated: the deviations of the scheduled plan, within the feed rounding.
                    let model = DeviationModel::new(&job.robot, &job.cell).unwrap();
                    let scheduled: Vec<ClPoint> = tp.points.iter().zip(&feeds).map(|(p, &f)| ClPoint { feed: f, ..*p }).collect();
                    let poses = poses_along_path(&model, &scheduled, &job.path);
                    let planned = deviations(&model, &scheduled, &poses, &tp.operations, &|_, _| {});
                    let sim = crate::simulate::simulate_toolpath(&job2, &job2.cell, &tp2, false).unwrap();
                    let max = |d: &[robomach::deviation::PointDeviation]| {
                        d.iter().filter(|d| d.cutting).map(|d| d.deviation_base.mean.norm()).fold(0.0, f64::max)
                    };
                    let (a, b) = (max(&planned), max(&sim.points));
                    assert!((a - b).abs() <= 5e-3 * a, "{}: max |d| planned {a} vs re-simulated {b}", program.display());
                    assert!(b <= upper * 1.005, "{}: {b} vs tolerance {upper}", program.display());
                }
            }
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}
