//! `robomach rewrite PROGRAM`: offline edits of a robot or NC program without optimization
//! (new feeds, a new workpiece placement, pages; [`crate::pipeline::rewrite`]), written through
//! the dialect's writer with the policy of [`write_rewritten`]: every other byte is kept.

use crate::inputs::job::Job;
use crate::nc::NcOptions;
use crate::nc::program_label::label_program;
use crate::nc::registry::read_program;
use crate::outputs::programs::{Destination, write_rewritten};
use crate::pipeline::program_edits::rewrite_program;
use crate::pipeline::rewrite::{RewriteEdits, rewrite_edits, rewrite_label};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What `robomach rewrite` changes and where it writes.
#[derive(Debug, Clone, Default)]
pub struct RewriteRequest {
    /// The program (main file; called files are read beside it).
    pub program: PathBuf,
    /// Job file: controller settings (`[program]`), robot, table and current placement.
    pub job: Option<PathBuf>,
    /// What to change.
    pub edits: RewriteEdits,
    /// Output file or directory.
    pub out: Option<PathBuf>,
    /// Overwrite the original files (each backed up first).
    pub in_place: bool,
    /// With `in_place`: replace read-only files too (they keep their mode).
    pub force: bool,
    /// KRL `$config.dat` (overrides the job's and the one beside the program).
    pub config_dat: Option<PathBuf>,
    /// New program name or number ([`crate::nc::program_label::ProgramLabel::program_name`]).
    pub program_name: Option<String>,
}

/// Run `robomach rewrite` (job files read with `load_job`); returns the text the CLI prints.
pub fn run(req: &RewriteRequest, load_job: &dyn Fn(&Path) -> Result<Job, String>) -> Result<String, String> {
    if req.force && !req.in_place {
        return Err("--force: expected it with --in-place (it allows replacing read-only files)".into());
    }
    let destination = match (&req.out, req.in_place) {
        (Some(_), true) => return Err("-o and --in-place: expected one of them".into()),
        (Some(o), false) => Destination::Output(o),
        (None, true) => Destination::InPlace { force: req.force },
        (None, false) => {
            return Err(format!(
                "{}: expected -o OUT (a new file or directory) or --in-place (overwrites the program, keeping a .bak backup)",
                req.program.display()
            ));
        }
    };
    req.edits.validate()?;
    let job = req.job.as_deref().map(load_job).transpose()?;
    let mut options = job.as_ref().map_or_else(NcOptions::default, |j| j.nc_options.clone());
    if let Some(c) = &req.config_dat {
        options.krl_config_dat = Some(c.clone());
    }
    let program = read_program(&req.program, &options).map_err(|e| e.to_string())?;
    let plan = rewrite_edits(&program, &req.program, job.as_ref(), &options, &req.edits)?;
    let mut edits = plan.edits;
    let label = rewrite_label(&req.edits, &edits, req.program_name.clone());
    label.check_name(program.dialect)?;
    label.make_room(program.dialect, &mut edits)?;
    let files = rewrite_program(&program, &edits, &options).map_err(|e| e.to_string())?;
    let files = label_program(program.dialect, &program.files, files, &label)?;
    let written = write_rewritten(&program, &files, destination)?;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{}: {:?} program, {} motions in {} file(s)",
        req.program.display(),
        program.dialect,
        program.motions.len(),
        program.files.len()
    );
    for w in &program.warnings {
        let _ = writeln!(t, "  warning: {w}");
    }
    if !edits.feeds.is_empty() {
        let _ = writeln!(t, "  new feeds: {} cutting motions", edits.feeds.len());
    } else if req.edits.feed_scale.is_some() || req.edits.feed_mm_min.is_some() {
        let _ = writeln!(t, "  new feeds: none (every selected feed stays as programmed)");
    }
    for n in &plan.notes {
        let _ = writeln!(t, "  note: {n}");
    }
    if let Some(p) = &edits.placement {
        let n = p.new_frame.translation.vector * 1e3;
        let _ = writeln!(t, "  new workpiece frame in the robot base: ({:.3}, {:.3}, {:.3}) mm", n.x, n.y, n.z);
    } else if req.edits.placement_mm.is_some() {
        let _ = writeln!(t, "  placement: unchanged (the same as the job's)");
    }
    if let Some(n) = req.edits.max_lines_per_page {
        let _ = writeln!(t, "  pages: at most {n} lines per file ({} files written)", files.len());
    }
    t.push_str("outputs:\n");
    for w in &written {
        let _ = write!(t, "  {}", w.path.display());
        if !w.changed {
            t.push_str(" (unchanged)");
        }
        if let Some(b) = &w.backup {
            let _ = write!(t, " (backup {})", b.display());
        }
        t.push('\n');
    }
    Ok(t)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
    use crate::nc::{Feed, FrameId, NcProgram, Target};
    use crate::pipeline::rewrite::NumberRange;
    use nalgebra::Vector3;
    use robomach::cell::{Cell, Placement};
    use robomach::kinematics::Chain;
    use robomach::robot::Robot;
    use robomach::toolpath::MotionKind;
    use std::collections::BTreeMap;

    fn samples() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples")
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("robomach-rewrite-cmd-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A job with the controller settings the samples need (PULSE positions, a Fanuc frame
    /// register), the GP225 cell and a placement 20 mm above the table.
    fn job_file(dir: &Path) -> PathBuf {
        let p = dir.join("job.toml");
        std::fs::write(
            &p,
            "[placement]\nz_mm = 20\n[program]\ninform_pulses_per_degree = [1000, 1000, 1000, 1000, 1000, 1000]\nfanuc_frame_register = 50\n\
             [[operation]]\nprogram = \"none.nc\"\naxial_depth_mm = 2\nradial_depth_mm = 1\nspindle_rpm = 10000\n",
        )
        .unwrap();
        p
    }

    const PROGRAMS: [&str; 10] = [
        "inform/MAIN.JBI",
        "inform/POCKET.JBI",
        "krl/POCKET_MILL.src",
        "rapid/PocketMill.mod",
        "fanuc/POCKET_FINISH.LS",
        "fanuc/DRILL_MAIN.LS",
        "gcode/bracket-finish.nc",
        "gcode/blade-g93.nc",
        "gcode/impeller-5axis.nc",
        "apt/bracket-5axis.cl",
    ];

    /// Lines of `a` that a longest common subsequence with `b` leaves out (0-based).
    fn removed_lines(a: &str, b: &str) -> Vec<usize> {
        let (x, y): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
        let (n, m) = (x.len(), y.len());
        let mut t = vec![0u32; (n + 1) * (m + 1)];
        for i in (0..n).rev() {
            for j in (0..m).rev() {
                t[i * (m + 1) + j] = if x[i] == y[j] {
                    t[(i + 1) * (m + 1) + j + 1] + 1
                } else {
                    t[(i + 1) * (m + 1) + j].max(t[i * (m + 1) + j + 1])
                };
            }
        }
        let (mut i, mut j, mut out) = (0, 0, Vec::new());
        while i < n {
            if j < m && x[i] == y[j] {
                i += 1;
                j += 1;
            } else if j < m && t[i * (m + 1) + j + 1] >= t[(i + 1) * (m + 1) + j] {
                j += 1;
            } else {
                out.push(i);
                i += 1;
            }
        }
        out
    }

    /// Effective TCP feed of each cutting motion [m/s].
    fn cutting_feeds(p: &NcProgram, cell: &Cell) -> BTreeMap<usize, f64> {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let ctx =
            ToolpathContext { robot: Some(&robot), chain: &chain, tcp: cell.tcp_frame(), part_in_base: cell.part_in_base() };
        let mut out = BTreeMap::new();
        for v in motions_to_toolpath(p, &ctx, 1e-5).unwrap().into_iter().filter(|v| v.kind == MotionKind::Feed) {
            out.entry(v.motion).or_insert(v.feed);
        }
        out
    }

    fn load(p: &Path) -> Result<Job, String> {
        crate::inputs::job::load_job(p)
    }

    /// Each sample: `--feed-scale 0.8` into a new directory; re-parsed, every cutting motion has
    /// 0.8 x its feed (within the file's number formatting), every other motion and every target
    /// is unchanged, and the only lines that differ hold a motion's statement or its feed.
    #[test]
    fn feed_scale_changes_the_feeds_and_nothing_else_in_every_dialect() {
        let dir = scratch("scale");
        let job = job_file(&dir);
        let j = load(&job).unwrap();
        for (k, prog) in PROGRAMS.iter().enumerate() {
            let path = samples().join(prog);
            let out = dir.join(format!("out{k}"));
            let req = RewriteRequest {
                program: path.clone(),
                job: Some(job.clone()),
                out: Some(out.clone()),
                edits: RewriteEdits { feed_scale: Some(0.8), ..Default::default() },
                ..Default::default()
            };
            let text = run(&req, &load).unwrap_or_else(|e| panic!("{prog}: {e}"));
            let before = read_program(&path, &j.nc_options).unwrap();
            let after = read_program(&out.join(path.file_name().unwrap()), &j.nc_options)
                .unwrap_or_else(|e| panic!("{prog}: {e}\n{text}"));
            assert_eq!(before.motions.len(), after.motions.len(), "{prog}");
            let (f0, f1) = (cutting_feeds(&before, &j.cell), cutting_feeds(&after, &j.cell));
            assert!(!f0.is_empty(), "{prog}");
            assert_eq!(f0.keys().collect::<Vec<_>>(), f1.keys().collect::<Vec<_>>(), "{prog}");
            // Fanuc writes integer mm/sec, the others keep the decimals of the value in force.
            let unit = if prog.starts_with("fanuc") { 0.5e-3 } else { 0.05e-3 };
            for (m, (a, b)) in f0.values().zip(f1.values()).enumerate() {
                assert!((b - 0.8 * a).abs() <= unit + 1e-4 * a, "{prog}: motion {m}: {b} vs 0.8 x {a}");
            }
            for (m, (a, b)) in before.motions.iter().zip(&after.motions).enumerate() {
                assert_eq!(a.target, b.target, "{prog}: motion {m}");
                assert_eq!(a.interpolation, b.interpolation, "{prog}: motion {m}");
                assert_eq!(a.frame, b.frame, "{prog}: motion {m}");
                if !f0.contains_key(&m) && !matches!(a.feed, Feed::Tcp(_)) {
                    assert_eq!(a.feed, b.feed, "{prog}: non-cutting motion {m}");
                }
            }
            // Nothing else changed: removed lines are motion statements or feed values.
            for (fi, (fa, fb)) in before.files.iter().zip(&after.files).enumerate() {
                let allowed: std::collections::HashSet<usize> = before
                    .motions
                    .iter()
                    .flat_map(|m| [Some(m.statement), m.feed_span].into_iter().flatten())
                    .filter(|s| s.file == fi)
                    .map(|s| s.line - 1)
                    .collect();
                // the header lines and (Fanuc) the renumbering they bring are not edits of lines
                let fanuc = prog.starts_with("fanuc");
                let plain = |t: &str, header: bool| -> String {
                    let mut out = String::new();
                    let ours = |l: &str| {
                        l.trim_start_matches(|c: char| c.is_ascii_digit() || " \t:($'!;".contains(c)).starts_with("robomach")
                    };
                    for l in t.lines().filter(|l| !(header && ours(l))) {
                        let l = if fanuc { l.trim_start().trim_start_matches(|c: char| c.is_ascii_digit()) } else { l };
                        if !(fanuc && l.starts_with("LINE_COUNT")) {
                            out.push_str(l);
                        }
                        out.push('\n');
                    }
                    out
                };
                assert!(
                    fb.text == fa.text || fb.text.contains(&format!("robomach {} rewrite", env!("CARGO_PKG_VERSION"))),
                    "{prog}: a changed file has the header"
                );
                for l in removed_lines(&plain(&fa.text, false), &plain(&fb.text, true)) {
                    assert!(allowed.contains(&l), "{prog}: {}: line {} changed: {:?}", fa.name, l + 1, fa.text.lines().nth(l));
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Tool-tip position of a motion in the robot base: the program's frame definition if it
    /// has one, else the controller's frame, which is the job's original workpiece frame.
    fn base_position(p: &NcProgram, m: usize, controller: &robomach::robot::Frame) -> Option<Vector3<f64>> {
        let motion = &p.motions[m];
        let local = match &motion.target {
            Target::Pose { pose, .. } => pose.translation.vector,
            Target::ToolAxis { position, .. } => *position,
            Target::Joints(_) => return None,
        };
        let frame = match &motion.frame {
            FrameId::Base => robomach::robot::Frame::identity(),
            id => p.frames.iter().find(|f| &f.id == id).map_or(*controller, |f| robomach::robot::Frame::from(&f.pose)),
        };
        Some(frame.transform_point(&local))
    }

    /// `--placement-mm`: re-parsed, every Cartesian target sits where the moved workpiece puts
    /// it (frames the program defines are moved, targets in the base are transformed); a frame
    /// only taught on the controller (INFORM) gets the operator's frame data file instead.
    #[test]
    fn placement_moves_every_target_with_the_workpiece() {
        let dir = scratch("placement");
        let job = job_file(&dir);
        let j = load(&job).unwrap();
        let new_cell = Cell { placement: Placement { x: 0.03, y: -0.02, z: 0.02, rotation: 0.0 }, ..j.cell };
        let (old, new) = (j.cell.part_in_base(), new_cell.part_in_base());
        let shift = new.compose(&old.inverse());
        let main = RewriteRequest {
            program: samples().join("inform/MAIN.JBI"),
            job: Some(job.clone()),
            out: Some(dir.join("main")),
            edits: RewriteEdits { placement_mm: Some([30.0, -20.0, 20.0]), ..Default::default() },
            ..Default::default()
        };
        assert!(run(&main, &load).unwrap_err().contains("PULSE"), "joint targets in the base cannot follow a placement");
        for (k, prog) in PROGRAMS.iter().enumerate().skip(1) {
            let path = samples().join(prog);
            let out = dir.join(format!("out{k}"));
            let req = RewriteRequest {
                program: path.clone(),
                job: Some(job.clone()),
                out: Some(out.clone()),
                edits: RewriteEdits { placement_mm: Some([30.0, -20.0, 20.0]), ..Default::default() },
                ..Default::default()
            };
            let text = run(&req, &load).unwrap_or_else(|e| panic!("{prog}: {e}"));
            let before = read_program(&path, &j.nc_options).unwrap();
            let after = read_program(&out.join(path.file_name().unwrap()), &j.nc_options)
                .unwrap_or_else(|e| panic!("{prog}: {e}\n{text}"));
            assert_eq!(before.motions.len(), after.motions.len(), "{prog}");
            if prog.starts_with("inform") && before.motions.iter().all(|m| !matches!(m.frame, FrameId::Base)) {
                // Taught user frames: the jobs are unchanged, the frame data are for the operator.
                let uf = std::fs::read_dir(&out)
                    .unwrap()
                    .filter_map(|e| e.ok())
                    .find(|e| e.file_name().to_string_lossy().starts_with("UFRAME"));
                if before.motions.iter().any(|m| matches!(m.frame, FrameId::Number(_)) && matches!(m.target, Target::Pose { .. }))
                {
                    let uf = uf.unwrap_or_else(|| panic!("{prog}: no UFRAME file\n{text}"));
                    let t = std::fs::read_to_string(uf.path()).unwrap();
                    let n = new.p * 1e3;
                    assert!(t.contains(&format!("X={:.3} Y={:.3} Z={:.3}", n.x, n.y, n.z)), "{prog}: {t}");
                }
                continue;
            }
            let mut moved = 0;
            for m in 0..before.motions.len() {
                let (Some(a), Some(b)) = (base_position(&before, m, &old), base_position(&after, m, &old)) else { continue };
                assert!(
                    (shift.transform_point(&a) - b).norm() < 2e-6,
                    "{prog}: motion {m}: {a} -> {b}, expected {}",
                    shift.transform_point(&a)
                );
                moved += 1;
            }
            assert!(moved > 0, "{prog}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn motion_and_line_ranges_select_the_edited_motions() {
        let dir = scratch("ranges");
        let path = samples().join("gcode/bracket-finish.nc");
        let before = read_program(&path, &NcOptions::default()).unwrap();
        let cell = Cell::default_demo();
        let f0 = cutting_feeds(&before, &cell);
        // Lines 19-21 of the file: N120 .. N140.
        let out = dir.join("lines.nc");
        let req = RewriteRequest {
            program: path.clone(),
            out: Some(out.clone()),
            edits: RewriteEdits {
                feed_mm_min: Some(1200.0),
                lines: Some(NumberRange { first: 19, last: 21 }),
                ..Default::default()
            },
            ..Default::default()
        };
        run(&req, &load).unwrap();
        let after = read_program(&out, &NcOptions::default()).unwrap();
        let f1 = cutting_feeds(&after, &cell);
        for (m, a) in &f0 {
            let line = before.motions[*m].statement.line;
            let expected = if (19..=21).contains(&line) { 0.02 } else { *a };
            assert!((f1[m] - expected).abs() < 1e-9, "motion {m} line {line}: {} vs {expected}", f1[m]);
        }
        let req = RewriteRequest {
            program: path.clone(),
            out: Some(dir.join("none.nc")),
            edits: RewriteEdits { feed_scale: Some(0.5), motions: Some(NumberRange { first: 1, last: 2 }), ..Default::default() },
            ..Default::default()
        };
        assert!(run(&req, &load).unwrap_err().contains("no cutting motion"), "motions 1-2 are rapids");
        assert!(NumberRange::parse("--motions", "5-3").is_err() && NumberRange::parse("--motions", "0").is_err());
        assert_eq!(NumberRange::parse("--lines", "7").unwrap(), NumberRange { first: 7, last: 7 });
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_original_needs_in_place_and_then_keeps_a_backup() {
        let dir = scratch("inplace");
        for f in ["MAIN.JBI", "ROUGH.JBI", "FINISH.JBI"] {
            std::fs::copy(samples().join("inform").join(f), dir.join(f)).unwrap();
        }
        let job = job_file(&dir);
        let main = dir.join("MAIN.JBI");
        let original: Vec<String> =
            ["MAIN.JBI", "ROUGH.JBI", "FINISH.JBI"].iter().map(|f| std::fs::read_to_string(dir.join(f)).unwrap()).collect();
        let base = RewriteRequest {
            program: main.clone(),
            job: Some(job.clone()),
            edits: RewriteEdits { feed_scale: Some(0.9), ..Default::default() },
            ..Default::default()
        };
        assert!(run(&base, &load).unwrap_err().contains("--in-place"), "no destination");
        let onto = RewriteRequest { out: Some(dir.clone()), ..base.clone() };
        assert!(run(&onto, &load).unwrap_err().contains("--in-place"), "-o onto the program's own directory");
        assert_eq!(std::fs::read_to_string(&main).unwrap(), original[0]);
        let t = run(&RewriteRequest { in_place: true, ..base.clone() }, &load).unwrap();
        // MAIN has only joint moves: the called jobs change, each with a backup.
        for (f, o) in ["ROUGH.JBI", "FINISH.JBI"].iter().zip(&original[1..]) {
            assert_eq!(&std::fs::read_to_string(dir.join(format!("{f}.bak"))).unwrap(), o, "{t}");
            assert_ne!(&std::fs::read_to_string(dir.join(f)).unwrap(), o);
        }
        assert!(!dir.join("MAIN.JBI.bak").exists(), "unchanged files are not rewritten: {t}");
        assert_eq!(std::fs::read_to_string(&main).unwrap(), original[0]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn paging_writes_every_page() {
        let dir = scratch("pages");
        let path = samples().join("fanuc/POCKET_FINISH.LS");
        let out = dir.join("pages");
        let req = RewriteRequest {
            program: path.clone(),
            out: Some(out.clone()),
            edits: RewriteEdits { max_lines_per_page: Some(40), ..Default::default() },
            ..Default::default()
        };
        let t = run(&req, &load).unwrap();
        let before = read_program(&path, &NcOptions::default()).unwrap();
        let after = read_program(&out.join("POCKET_FINISH.LS"), &NcOptions::default()).unwrap();
        assert!(after.files.len() > 2, "{t}");
        assert_eq!(before.motions.len(), after.motions.len());
        for (a, b) in before.motions.iter().zip(&after.motions) {
            assert_eq!((&a.target, a.feed), (&b.target, b.feed));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
