//! Offline edits of one program without optimization (`robomach rewrite`): feed scaling or a
//! fixed feed (all cutting motions, or a motion or line range), a new workpiece placement
//! (written as the dialect's frame, [`placement_edit`]) and paging, as [`ProgramEdits`] for the
//! dialect's writer ([`rewrite_program`](crate::pipeline::program_edits::rewrite_program)).

use crate::inputs::job::Job;
use crate::nc::motion_toolpath::{ToolpathContext, cutting_tcp_feeds, motions_to_toolpath};
use crate::nc::program_label::ProgramLabel;
use crate::nc::{FeedEdit, NcOptions, NcProgram, ProgramEdits, SAME_FEED};
use crate::pipeline::program_edits::placement_edit;
use robomach::cell::{Cell, Placement};
use robomach::kinematics::Chain;
use robomach::robot::Robot;
use robomach::toolpath::MotionKind;
use std::collections::BTreeMap;
use std::path::Path;

/// An inclusive range of 1-based numbers (`A-B`, or `A` for one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NumberRange {
    /// First (1-based).
    pub first: usize,
    /// Last (1-based, inclusive).
    pub last: usize,
}

impl NumberRange {
    /// Parse `A-B` or `A` (1-based, `A <= B`).
    pub fn parse(what: &str, s: &str) -> Result<Self, String> {
        let num = |t: &str| t.trim().parse::<usize>().ok().filter(|n| *n >= 1);
        let (a, b) = match s.split_once('-') {
            Some((a, b)) => (num(a), num(b)),
            None => (num(s), num(s)),
        };
        match (a, b) {
            (Some(first), Some(last)) if first <= last => Ok(NumberRange { first, last }),
            _ => Err(format!("{what}: \"{s}\": expected a range FIRST-LAST of numbers from 1 (e.g. 3-40), or one number")),
        }
    }
    /// Whether `n` is in the range.
    pub fn contains(&self, n: usize) -> bool {
        (self.first..=self.last).contains(&n)
    }
}

/// What an offline rewrite changes (the numbers as typed: mm, mm/min, deg).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RewriteEdits {
    /// Multiply the feed of the selected cutting motions.
    pub feed_scale: Option<f64>,
    /// Set the feed of the selected cutting motions [mm/min].
    pub feed_mm_min: Option<f64>,
    /// Only these motions (1-based, execution order).
    pub motions: Option<NumberRange>,
    /// Only motions whose statement is on these lines of the main file.
    pub lines: Option<NumberRange>,
    /// New workpiece placement on the table [mm] (needs the job).
    pub placement_mm: Option<[f64; 3]>,
    /// New rotation about the table z axis [deg] (with `placement_mm`; default the job's).
    pub rotation_deg: Option<f64>,
    /// Page the program above this many lines per file.
    pub max_lines_per_page: Option<usize>,
}

impl RewriteEdits {
    /// Checks that the options go together (errors name the CLI options).
    pub fn validate(&self) -> Result<(), String> {
        let req = self;
        if req.feed_scale.is_some() && req.feed_mm_min.is_some() {
            return Err("--feed-scale and --feed-mm-min: expected one of them".into());
        }
        if let Some(s) = req.feed_scale.filter(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(format!("--feed-scale {s}: expected a positive number"));
        }
        if let Some(f) = req.feed_mm_min.filter(|f| !(f.is_finite() && *f > 0.0)) {
            return Err(format!("--feed-mm-min {f}: expected a positive number"));
        }
        if (req.motions.is_some() || req.lines.is_some()) && req.feed_scale.is_none() && req.feed_mm_min.is_none() {
            return Err("--motions/--lines select the motions of a feed edit: expected --feed-scale or --feed-mm-min".into());
        }
        if req.rotation_deg.is_some() && req.placement_mm.is_none() {
            return Err("--rotation-deg: expected it with --placement-mm X,Y,Z".into());
        }
        if req.max_lines_per_page == Some(0) {
            return Err("--max-lines-per-page 0: expected a positive number".into());
        }
        Ok(())
    }

    /// What the edits change, one phrase each, for the rewritten program's header
    /// ([`crate::nc::program_label`]): `feeds` cutting motions got a new feed.
    pub fn describe(&self, feeds: usize) -> Vec<String> {
        let mut out = Vec::new();
        let range = match (self.motions, self.lines) {
            (Some(m), _) => format!(" of motions {}-{}", m.first, m.last),
            (None, Some(l)) => format!(" on lines {}-{}", l.first, l.last),
            (None, None) => String::new(),
        };
        if let Some(s) = self.feed_scale {
            out.push(format!("feeds x{s} on {feeds} cutting motions{range}"));
        }
        if let Some(f) = self.feed_mm_min {
            out.push(format!("feed {f} mm/min on {feeds} cutting motions{range}"));
        }
        if let Some([x, y, z]) = self.placement_mm {
            let r = self.rotation_deg.map(|r| format!(", rotated {r} deg")).unwrap_or_default();
            out.push(format!("workpiece placed at {x}, {y}, {z} mm{r}"));
        }
        if let Some(n) = self.max_lines_per_page {
            out.push(format!("paged at {n} lines per file"));
        }
        out
    }
}

/// The header and name of a program rewritten offline with `req` and its `edits`
/// ([`crate::nc::program_label`]): what changed, no predicted deviation (an offline rewrite
/// runs no simulation), and the new name, if any.
pub fn rewrite_label(req: &RewriteEdits, edits: &ProgramEdits, program_name: Option<String>) -> ProgramLabel {
    ProgramLabel {
        changes: req.describe(edits.feeds.len()),
        max_deviation: None,
        left_out: 0,
        deviation_basis: String::new(),
        program_name,
    }
}

/// The edits of an offline rewrite and what it left as it was.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RewritePlan {
    /// The edits for the dialect's writer.
    pub edits: ProgramEdits,
    /// Selected motions left as they were, and why (for the user).
    pub notes: Vec<String>,
}

/// The edits of `req` on `program` (read as `name` with `options`): the new feeds of the
/// selected cutting motions (from the programmed TCP feeds of the motion model; a new feed equal
/// to the programmed one is no edit, and a motion without a TCP path, an orientation-only move,
/// keeps its own speed: both leave the motion's bytes as they are), the placement moved from the
/// job's cell and the paging. The robot and cell are the job's (default: the
/// GP225 demo cell).
pub fn rewrite_edits(
    program: &NcProgram,
    name: &Path,
    job: Option<&Job>,
    options: &NcOptions,
    req: &RewriteEdits,
) -> Result<RewritePlan, String> {
    let robot = job.map_or_else(Robot::gp225, |j| j.robot.clone());
    let cell = job.map_or_else(Cell::default_demo, |j| j.cell);
    let mut edits = ProgramEdits { max_lines_per_file: req.max_lines_per_page, ..ProgramEdits::default() };
    let mut notes = Vec::new();
    // Feeds: the programmed TCP feed of each cutting motion, from the motion model. Without a
    // job there is no robot to check the motions against, and where every cutting motion states
    // its TCP speed the feeds are read off the motions without sampling the toolpath; with a
    // job (joint limits, reach and base checked on the sampled chords) or a feed that depends on
    // the path length, from the toolpath.
    if req.feed_scale.is_some() || req.feed_mm_min.is_some() {
        let fast = if job.is_none() { cutting_tcp_feeds(program) } else { None };
        let feed_of = match fast {
            Some(feeds) => feeds,
            None => {
                let chain = Chain::new(&robot);
                let ctx = ToolpathContext {
                    robot: job.map(|j| &j.robot),
                    chain: &chain,
                    tcp: cell.tcp_frame(),
                    part_in_base: cell.part_in_base(),
                };
                let chord = job.map_or(options.chord_tolerance, |j| j.chord_tolerance);
                let vertices = motions_to_toolpath(program, &ctx, chord).map_err(|e| e.to_string())?;
                let mut feed_of: BTreeMap<usize, f64> = BTreeMap::new();
                for v in vertices.iter().filter(|v| v.kind == MotionKind::Feed) {
                    feed_of.entry(v.motion).or_insert(v.feed);
                }
                feed_of.into_iter().collect()
            }
        };
        let mut selected = 0usize;
        for &(m, f) in &feed_of {
            let motion = &program.motions[m];
            if req.motions.is_some_and(|r| !r.contains(m + 1))
                || req.lines.is_some_and(|r| motion.statement.file != 0 || !r.contains(motion.statement.line))
            {
                continue;
            }
            selected += 1;
            if f <= 0.0 {
                // No TCP path (an orientation-only move, e.g. Fanuc `L P[3] 30deg/sec` to a point
                // that only rotates): a TCP feed does not apply, its own speed is kept.
                notes.push(format!(
                    "motion {} ({}:{}): no TCP path (an orientation-only move): its own speed is kept",
                    m + 1,
                    program.files.get(motion.statement.file).map_or("", |f| f.name.as_str()),
                    motion.statement.line
                ));
                continue;
            }
            let new = req.feed_scale.map_or_else(|| req.feed_mm_min.unwrap_or(0.0) / 60e3, |s| s * f);
            // A feed that stays the same is no edit: no byte of the motion changes.
            if (new - f).abs() <= SAME_FEED * f {
                continue;
            }
            edits.feeds.insert(m, FeedEdit::Set(new));
        }
        if selected == 0 {
            return Err(format!(
                "{}: no cutting motion is selected: expected a range with linear, circular or spline motions",
                name.display()
            ));
        }
    }
    if let Some([x, y, z]) = req.placement_mm {
        let Some(j) = job else {
            return Err(
                "--placement-mm: expected --job JOB.toml (the table and the placement the program was written for)".into()
            );
        };
        let rotation = req.rotation_deg.map_or(j.cell.placement.rotation, f64::to_radians);
        let new = Cell { placement: Placement { x: x * 1e-3, y: y * 1e-3, z: z * 1e-3, rotation }, ..j.cell };
        edits.placement = placement_edit(&j.cell, &new);
    }
    Ok(RewritePlan { edits, notes })
}
