//! Writing programs: the one policy for rewritten programs ([`write_rewritten`]), the programs
//! of a plan ([`write_plan_programs`]) and the G-code fallback for toolpaths that are not
//! rewritten in their own dialect ([`toolpath_gcode`]).
//!
//! Outputs are written atomically; an original file is never overwritten unless
//! [`Destination::InPlace`] is asked for (read-only files only with `force`; mode and owner kept), and then a backup (`<file>.bak`, or `<file>.bak.N` if
//! that exists) is written first. Multi-file programs (INFORM `CALL JOB`, KRL `.src` + `.dat`,
//! G-code subprograms, pages) write every changed or new file in place, or every file of the
//! program into an output directory.

use crate::inputs::job_inputs::{JobInputs, OperationInput};
use crate::nc::{NcProgram, SourceFile};
use crate::outputs::atomic_write::{remove_stale_temps, write_atomic_bytes, write_atomic_bytes_like, write_atomic_set};
use crate::pipeline::program_edits::PlanPrograms;
use robomach::toolpath::{ClPoint, MotionKind};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Where rewritten files go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Destination<'a> {
    /// A directory (an existing one, a path ending in `/` or a path without an extension;
    /// created if missing; files keep their names; all files written or none) or a file (any
    /// other path, only for a one-file program; its folder created if missing). Never one of
    /// the program's own files.
    Output(&'a Path),
    /// Over the original files, each backed up first; only changed and new files are written.
    /// Each keeps the mode and (Unix) owner of the file it replaces (a new file those of the
    /// main file); a read-only file is refused unless `force`. Temp files that an interrupted
    /// write left beside a file are removed first.
    InPlace {
        /// Replace read-only files too.
        force: bool,
    },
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

/// The name a file of a rewritten program is written under in an output directory: its path's
/// file name, else that of its name.
pub fn file_name_of(f: &SourceFile) -> String {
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

/// The bytes of a rewritten file of `original`: its text in the program's encoding (UTF-8, or
/// byte for byte Latin-1 for files that are not UTF-8), or an error naming the file, line and
/// column of a char the encoding cannot hold.
fn encoded(original: &NcProgram, f: &SourceFile) -> Result<Vec<u8>, String> {
    original.encoding.encode(&f.name, &f.text).map_err(|d| d.to_string())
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
        Destination::InPlace { force } => {
            // Every check before the first write: a refused file leaves all files as they were.
            let main_metadata = original.files.first().and_then(|f| f.path.as_deref()).and_then(|p| std::fs::metadata(p).ok());
            let mut plan = Vec::new();
            for f in rewritten.iter().filter(|f| !unchanged(f)) {
                let Some(path) = f.path.as_deref() else {
                    return Err(format!("{}: not read from disk: expected an output path (-o) instead of in-place", f.name));
                };
                let metadata = match std::fs::metadata(path) {
                    Ok(m) => Some(m),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
                    Err(e) => return Err(format!("{}: {e}", path.display())),
                };
                if metadata.as_ref().is_some_and(|m| m.permissions().readonly()) && !force {
                    return Err(format!(
                        "{}: the file is read-only: expected a writable file, or --force to replace it (it keeps its mode; a backup is written first)",
                        path.display()
                    ));
                }
                plan.push((path, metadata, encoded(original, f)?));
            }
            for (path, metadata, bytes) in plan {
                remove_stale_temps(path);
                let backup = match &metadata {
                    Some(m) => {
                        let b = backup_path(path);
                        let old =
                            std::fs::read(path).map_err(|e| format!("{}: cannot read for the backup: {e}", path.display()))?;
                        write_atomic_bytes_like(&b, &old, m)
                            .map_err(|e| format!("{}: cannot write the backup: {e}", b.display()))?;
                        Some(b)
                    }
                    None => None,
                };
                // A new file (a page) takes the mode and owner of the program's main file.
                let written = match metadata.as_ref().or(main_metadata.as_ref()) {
                    Some(m) => write_atomic_bytes_like(path, &bytes, m),
                    None => write_atomic_bytes(path, &bytes),
                };
                written.map_err(|e| format!("{}: {e}", path.display()))?;
                out.push(WrittenFile { path: path.to_path_buf(), backup, changed: true });
            }
        }
        Destination::Output(target) => {
            let as_dir =
                target.is_dir() || target.extension().is_none() || target.as_os_str().to_string_lossy().ends_with(['/', '\\']);
            if !as_dir && rewritten.len() > 1 {
                return Err(format!(
                    "{}: the rewritten program has {} files: expected a directory for -o (an existing one, a path ending in / or a path without an extension)",
                    target.display(),
                    rewritten.len()
                ));
            }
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
            let bytes: Vec<Vec<u8>> = rewritten.iter().map(|f| encoded(original, f)).collect::<Result<_, _>>()?;
            if as_dir {
                let names: Vec<String> = rewritten.iter().map(file_name_of).collect();
                let set: Vec<(&str, &[u8])> = names.iter().zip(&bytes).map(|(n, b)| (n.as_str(), b.as_slice())).collect();
                write_atomic_set(target, &set)
                    .map_err(|e| format!("{}: cannot write the program's files: {e}", target.display()))?;
            } else if let Some(b) = bytes.first() {
                if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
                    std::fs::create_dir_all(parent)
                        .map_err(|e| format!("{}: cannot create the output directory: {e}", parent.display()))?;
                }
                write_atomic_bytes(target, b).map_err(|e| format!("{}: {e}", target.display()))?;
            }
            for (f, p) in rewritten.iter().zip(targets) {
                out.push(WrittenFile { path: p, backup: None, changed: !unchanged(f) });
            }
        }
    }
    Ok(out)
}

/// Write the rewritten programs of a plan (`plan`, from
/// [`scheduled_programs`](crate::pipeline::program_edits::scheduled_programs) or
/// [`compensated_programs`](crate::pipeline::program_edits::compensated_programs)) into `dir`,
/// one sub-directory `op<N>` per operation when the job has several; returns the files written
/// per operation.
pub fn write_plan_programs(
    inputs: &JobInputs,
    plan: &PlanPrograms,
    dir: &Path,
) -> Result<Vec<(usize, Vec<WrittenFile>)>, String> {
    let mut written = Vec::new();
    for (i, files) in &plan.rewritten {
        let Some(OperationInput::Program(program)) = inputs.operations.get(*i) else {
            return Err(format!("operation {}: the rewritten program has no read program", i + 1));
        };
        let target = if inputs.operations.len() > 1 { dir.join(format!("op{}", i + 1)) } else { dir.to_path_buf() };
        std::fs::create_dir_all(&target).map_err(|e| format!("{}: cannot create the output directory: {e}", target.display()))?;
        written.push((*i, write_rewritten(program, files, Destination::Output(&target))?));
    }
    Ok(written)
}

/// G-code of a toolpath with per-point feeds (part frame, mm, G1 per point, F in mm/min):
/// the fallback writer for programs that are not rewritten in their own dialect.
pub fn toolpath_gcode(title: &str, points: &[ClPoint], feed: &[f64]) -> String {
    let mut g = String::with_capacity(points.len() * 40);
    let _ = writeln!(g, "%");
    // G-code comments do not nest: keep the title's own parentheses out of the comment.
    let title: String = title
        .chars()
        .map(|c| match c {
            '(' => '[',
            ')' => ']',
            c if c.is_control() => ' ',
            c => c,
        })
        .collect();
    let _ = writeln!(g, "({title})");
    let _ = writeln!(g, "(written by robomach: one block per toolpath point, part frame, mm, feeds mm/min)");
    let _ = writeln!(g, "G21 G90 G94 G17");
    let mut last_f = f64::NAN;
    for (p, &f) in points.iter().zip(feed) {
        let (x, y, z) = (p.position.x * 1e3, p.position.y * 1e3, p.position.z * 1e3);
        if p.kind == MotionKind::Rapid {
            let _ = writeln!(g, "G0 X{x:.4} Y{y:.4} Z{z:.4}");
        } else {
            let fm = (f * 60e3 * 10.0).round() / 10.0;
            if fm != last_f {
                let _ = writeln!(g, "G1 X{x:.4} Y{y:.4} Z{z:.4} F{fm:.1}");
                last_f = fm;
            } else {
                let _ = writeln!(g, "G1 X{x:.4} Y{y:.4} Z{z:.4}");
            }
        }
    }
    let _ = writeln!(g, "M30");
    let _ = writeln!(g, "%");
    g
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::inputs::job_inputs::load_job_inputs;
    use crate::nc::{FeedEdit, NcDialect, NcOptions, ProgramEdits};
    use crate::pipeline::NoProgress;
    use crate::pipeline::program_edits::*;
    use nalgebra::Vector3;

    /// The toolpath of a job, its files read.
    fn toolpath_of(job: &crate::inputs::job::Job) -> crate::pipeline::toolpath::JobToolpath {
        crate::pipeline::toolpath::build_toolpath(job, &load_job_inputs(job).unwrap()).unwrap()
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
        let w = write_rewritten(&program, &new, Destination::InPlace { force: false }).unwrap();
        assert_eq!(w[0].backup.as_deref(), Some(dir.join("a.nc.bak").as_path()));
        assert_eq!(std::fs::read_to_string(dir.join("a.nc.bak")).unwrap(), "G1 X1 F100\n");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "G1 X1 F80\n");
        let again = crate::nc::registry::read_program(&path, &NcOptions::default()).unwrap();
        let mut newer = again.files.clone();
        newer[0].text = "G1 X1 F60\n".into();
        let w = write_rewritten(&again, &newer, Destination::InPlace { force: false }).unwrap();
        assert_eq!(w[0].backup.as_deref(), Some(dir.join("a.nc.bak.1").as_path()));
        assert_eq!(std::fs::read_to_string(dir.join("a.nc.bak")).unwrap(), "G1 X1 F100\n");
        assert_eq!(std::fs::read_to_string(dir.join("a.nc.bak.1")).unwrap(), "G1 X1 F80\n");
        // Unchanged files are not rewritten in place.
        assert!(write_rewritten(&again, &again.files, Destination::InPlace { force: false }).unwrap().is_empty());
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
    fn plan_job(dir: &Path, program: &Path) -> crate::inputs::job::Job {
        let toml = format!(
            "tolerance_mm = 0.2\n[path]\nsample_spacing_mm = 2\n[[operation]]\nprogram = \"{}\"\naxial_depth_mm = 8\nradial_depth_mm = 2\nmode = \"climb\"\nspindle_rpm = 11000\n",
            program.display()
        );
        let no_urdf =
            |_: &Path, _: Option<&str>, _: Option<[f64; 6]>| -> Result<robomach::robot::Robot, String> { Err("no URDF".into()) };
        crate::inputs::job::Job::from_toml(&toml, &dir.join("job.toml"), dir, &no_urdf).unwrap()
    }

    /// The time-optimal schedule of `job` with the tolerance at 70 % of the initial largest
    /// period-mean deviation, so that it binds somewhere.
    fn schedule(job: &crate::inputs::job::Job, tp: &crate::pipeline::toolpath::JobToolpath) -> (Vec<f64>, f64) {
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
            let tp = toolpath_of(&job);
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
            let inputs = load_job_inputs(&job).unwrap();
            let w = compensated_programs(&job, &inputs, &tp.points, &c.points, &feeds, &job.cell, &exact).unwrap();
            write_plan_programs(&inputs, &w, &out).unwrap();
            assert!(w.not_rewritten.is_empty(), "{name}: {:?}", w.notes);
            let job2 = plan_job(&dir, &out.join(program.file_name().unwrap()));
            let tp2 = toolpath_of(&job2);
            let sim = crate::pipeline::simulate::simulate_toolpath(&job2, &job2.cell, &tp2, &NoProgress).unwrap();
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
            let tp = toolpath_of(&job);
            let (feeds, upper) = schedule(&job, &tp);
            let changed = tp.points.iter().zip(&feeds).filter(|(p, f)| (p.feed - **f).abs() > 1e-6).count();
            assert!(changed > 10, "{}: the schedule changes feeds ({changed})", program.display());
            for (settings, exact) in
                [(FeedEditSettings { min_segment_length: 0.0, feed_resolution: 0.0 }, true), (FeedEditSettings::default(), false)]
            {
                let out = dir.join(if exact { "exact" } else { "merged" });
                let inputs = load_job_inputs(&job).unwrap();
                let w = scheduled_programs(&job, &inputs, &tp.points, &feeds, &job.cell, &settings).unwrap();
                write_plan_programs(&inputs, &w, &out).unwrap();
                assert!(w.not_rewritten.is_empty(), "{}: {:?}", program.display(), w.notes);
                let main = out.join(program.file_name().unwrap());
                let job2 = plan_job(&dir, &main);
                let tp2 = toolpath_of(&job2);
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
                    let sim = crate::pipeline::simulate::simulate_toolpath(&job2, &job2.cell, &tp2, &NoProgress).unwrap();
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
