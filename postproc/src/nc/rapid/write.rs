//! Format-preserving RAPID writer: [`TextEdit`]s on the original text, nothing else touched.
//!
//! - **No edits**: the files come back byte for byte.
//! - **`FeedEdit::Set(v)`**: a speeddata is shared, so it is never edited. With a literal
//!   `\V:=number` the number is replaced (mm/s). Otherwise the motion's speed argument (with its
//!   `\T`, which would override a speed) is replaced by a new speeddata `vRm1`, `vRm2`, ...
//!   (names unused in the files), declared once per distinct value right after the last
//!   speeddata declaration of the motion's module (or its last declaration, or its header),
//!   in the same form (`VAR speeddata vRm1 := [13.3,500,5000,1000];`: storage, spacing and the
//!   v_ori, v_leax, v_reax of the motion's speeddata). v_tcp is written with the file's decimals
//!   (at least one, more if needed to stay within 0.5 %).
//! - **`FeedEdit::Split`** (MoveL, MoveLDO): before the statement, one `MoveL` per segment but
//!   the last, to the point at that fraction of the straight line from the previous motion's
//!   target (same work object and tool required), orientation by quaternion slerp, the original's
//!   confdata and external axes, its zone (`fine` becomes `z0` so the robot does not stop inside
//!   the cut), tool and `\WObj`, and a new speeddata per feed; the original statement keeps its
//!   target and gets the last segment's feed. Circular (MoveC) splits are errors: RAPID
//!   reorients along arcs by `CirPathMode`, which a sub-arc cannot reproduce exactly. A statement
//!   that runs more than once (its PROC is called several times) cannot be split, and its
//!   instances must get equal `Set` edits.
//! - **`FeedEdit::Corrected`** (compensation; MoveL, MoveLDO, MoveC, MoveCDO): `MoveL`s as for
//!   a split to the corrected segment ends (the path point, on the circle through the
//!   CirPoint for MoveC, orientation by slerp, moved by the correction in the work object),
//!   and the statement's target becomes an inline robtarget at the corrected end (a MoveC is
//!   rewritten up to its target as `MoveL [..]`: the corrected points are not on a circle).
//!   Declared robtargets are left as they are.
//! - **Placement** (`D = new_frame * old_frame^-1`, the move of the part in the base): the
//!   uframe of every wobjdata the motions use becomes `D * uframe` (oframe kept): the part pose
//!   uframe * oframe moves by `D`, and when it was `old_frame` the new uframe is exactly
//!   `new_frame * oframe^-1` (several work objects all move with the part). Targets of motions in wobj0 are transformed by
//!   `D` (inline ones in the statement, declared ones in their declaration; a declaration used
//!   in wobj0 and in a work object is an error). Joint targets (MoveAbsJ) are left as they are
//!   when the motions use work objects (they are robot positions, not part positions) and are
//!   errors when targets must be transformed (no inverse kinematics here). Work objects with
//!   ufprog FALSE and work objects not declared in the files are errors. Positions get at least 3
//!   decimals (µm), quaternions at least 6, more if the file writes more, trailing zeros dropped
//!   unless the file writes them (`100.000`); the quaternion keeps the sign of the original;
//!   confdata and external axes are kept (the configuration may need a check after a large
//!   re-placement).
//! - **Paging**: see [`super::paging`].

use super::paging;
use super::read::{
    Diags, Instr, LcName, Lookup, Model, MotionStmt, Pose, RobTarget, SpeedKind, TargetRef, Value, diag_at, motion_at,
    parse_files_mode, robtarget_at,
};
use super::walk::{PREDEFINED_REST, TVal, iso};
use crate::diagnostics::{Diagnostic, Diagnostics, Severity};
use crate::nc::text_edit::{TextEdit, apply_edits, line_end_of};
use crate::nc::{FeedEdit, FrameId, Interpolation, NcProgram, ProgramEdits, SourceFile, SourceSpan, Target};
use nalgebra::{Isometry3, Translation3};
use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};

/// Most segments of one split motion.
pub const MAX_SEGMENTS: usize = 10_000;

/// How a file writes numbers: most decimals seen and whether zeros are kept (`100.0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct NumStyle {
    pub decimals: usize,
    pub fixed: bool,
}

/// The style of the numeric literals in `text`.
pub(crate) fn style_of(text: &str) -> NumStyle {
    let mut s = NumStyle::default();
    for lit in text.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == 'E')) {
        if lit.contains(['e', 'E']) {
            continue;
        }
        if let Some((_, frac)) = lit.split_once('.') {
            s.decimals = s.decimals.max(frac.len());
            if frac.ends_with('0') {
                s.fixed = true;
            }
        }
    }
    s
}

/// `v` with `decimals` decimals, trailing zeros removed unless `fixed`; never `-0`.
pub(crate) fn fmt_num(v: f64, decimals: usize, fixed: bool) -> String {
    let mut s = format!("{v:.decimals$}");
    if !fixed && s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s.remove(0);
    }
    s
}

/// A speed [mm/s] in `style`: at least one decimal, more until within 0.5 %.
pub(crate) fn fmt_speed(v: f64, style: NumStyle) -> String {
    let mut d = style.decimals.clamp(1, 6);
    loop {
        let s = fmt_num(v, d, style.fixed);
        let back: f64 = s.parse().unwrap_or(0.0);
        if d >= 6 || (back > 0.0 && (back - v).abs() <= 0.005 * v) {
            return s;
        }
        d += 1;
    }
}

/// Offset just after the line end at or after `off` (or the end of the text) and whether the
/// text ended without a line end there.
fn after_line(text: &str, off: usize) -> (usize, bool) {
    match text.as_bytes().get(off..).and_then(|b| b.iter().position(|&c| c == b'\n')) {
        Some(p) => (off + p + 1, false),
        None => (text.len(), true),
    }
}

/// Leading whitespace of the line holding `off`, if only whitespace precedes `off` on it.
pub(crate) fn indent_at(text: &str, off: usize) -> &str {
    let off = off.min(text.len());
    let start = text.as_bytes()[..off].iter().rposition(|&c| c == b'\n').map_or(0, |p| p + 1);
    let lead = &text[start..off];
    if lead.chars().all(|c| c == ' ' || c == '\t') { lead } else { "" }
}

/// Separator of an aggregate as written (`", "` or `","`).
fn sep_of(text: &str) -> &'static str {
    if text.contains(", ") { ", " } else { "," }
}

fn list(v: &[f64], decimals: usize, fixed: bool, sep: &str) -> String {
    let mut s = String::from("[");
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            s.push_str(sep);
        }
        s.push_str(&fmt_num(*x, decimals, fixed));
    }
    s.push(']');
    s
}

/// Position `[x,y,z]` [mm] and quaternion `[q1..q4]` text of `pose` [m] in the style of
/// `like` (the sign of the quaternion chosen nearest to `like`'s).
fn pose_texts(pose: &Isometry3<f64>, like: &Pose, text: &str) -> (String, String) {
    let ptxt = &text[like.pos_span.s()..like.pos_span.e()];
    let rtxt = &text[like.rot_span.s()..like.rot_span.e()];
    let (ps, rs) = (style_of(ptxt), style_of(rtxt));
    let t = pose.translation.vector * 1000.0;
    let q = pose.rotation.quaternion();
    let mut qv = [q.w, q.i, q.j, q.k];
    let dot: f64 = qv.iter().zip(like.quat.iter()).map(|(a, b)| a * b).sum();
    if dot < 0.0 {
        qv.iter_mut().for_each(|x| *x = -*x);
    }
    (list(&[t.x, t.y, t.z], ps.decimals.max(3), ps.fixed, sep_of(ptxt)), list(&qv, rs.decimals.max(6), rs.fixed, sep_of(rtxt)))
}

struct Writer<'a> {
    files: &'a [SourceFile],
    program: &'a NcProgram,
    model: &'a Model,
    edits: Vec<TextEdit>,
    errors: Vec<Diagnostic>,
    names: HashSet<String>,
    next_speed: usize,
    speed_names: HashMap<String, String>,
    /// Per module: its last speeddata declaration and its last declaration.
    templates: HashMap<usize, (Option<usize>, Option<usize>)>,
    /// Routine extents sorted by (file, start): (file, start, end, routine).
    extents: Vec<(usize, u32, u32, usize)>,
    /// Statement text replaced by a corrected motion: (file, start, end).
    replaced: Vec<(usize, usize, usize)>,
}

/// A motion statement read again from the text at the program's span.
struct Stmt {
    m: MotionStmt,
    file: usize,
    routine: usize,
}

impl<'a> Writer<'a> {
    fn text(&self, file: usize) -> &'a str {
        let files: &'a [SourceFile] = self.files;
        files.get(file).map_or("", |f| f.text.as_str())
    }

    fn err_motion(&mut self, i: usize, msg: String) {
        let Some(m) = self.program.motions.get(i) else { return };
        let Some(f) = self.files.get(m.statement.file) else { return self.err_plain(format!("motion {i}: {msg}")) };
        self.errors.push(diag_at(
            Severity::Error,
            &f.name,
            &f.text,
            m.statement.start,
            m.statement.line as u32,
            format!("motion {i}: {msg}"),
        ));
    }

    fn err_plain(&mut self, msg: String) {
        let name = self.files.first().map_or("", |f| f.name.as_str());
        self.errors.push(Diagnostic::error(name, 0, 0, "", msg));
    }

    fn mismatch(&mut self, i: usize, why: &str) {
        self.err_plain(format!(
            "motion {i}: the program's motions do not match its files ({why}): expected the NcProgram that parse returned for these files"
        ));
    }

    /// The routine holding byte `off` of `file`.
    fn routine_of(&self, file: usize, off: usize) -> Option<usize> {
        let k = self.extents.partition_point(|&(f, s, _, _)| (f, s as usize) <= (file, off));
        let &(f, s, e, r) = self.extents.get(k.checked_sub(1)?)?;
        (f == file && off >= s as usize && off < e as usize).then_some(r)
    }

    /// Motion `i`'s statement, read from the files at its span.
    fn stmt(&mut self, i: usize) -> Option<Stmt> {
        let sp = self.program.motions.get(i)?.statement;
        let text = self.text(sp.file);
        if sp.file >= self.files.len() || sp.end > text.len() || !text.is_char_boundary(sp.start) {
            self.mismatch(i, "statement outside the files");
            return None;
        }
        let Some(routine) = self.routine_of(sp.file, sp.start) else {
            self.mismatch(i, "statement outside every PROC");
            return None;
        };
        match motion_at(text, sp.start, sp.line as u32) {
            Ok((m, end)) if end == sp.end => Some(Stmt { m, file: sp.file, routine }),
            Ok(_) => {
                self.mismatch(i, "statement ends elsewhere");
                None
            }
            Err(e) => {
                self.mismatch(i, &e);
                None
            }
        }
    }

    fn edit(&mut self, file: usize, start: usize, end: usize, text: String) {
        self.edits.push(TextEdit { span: SourceSpan { file, start, end, line: 0 }, text });
    }

    /// A target of a statement: its robtarget and the file holding it.
    fn robtarget_of<'s>(&self, s: &'s Stmt, t: &'s TargetRef) -> Option<(&'s RobTarget, usize)>
    where
        'a: 's,
    {
        let model: &'s Model = self.model;
        match model.resolve_target(s.routine, t, self.text(s.file)) {
            Ok((TVal::Pose(r), d)) => Some((r, d.map_or(s.file, |d| model.decls[d].file))),
            _ => None,
        }
    }

    /// The name of a speeddata with v_tcp = `v_mm` [mm/s] and the other values of `s`'s
    /// speeddata, declared (once) if new.
    fn speed_decl(&mut self, s: &Stmt, v_mm: f64) -> Option<String> {
        let model = self.model;
        let module = model.routines.get(s.routine)?.module;
        let text = self.text(s.file);
        // the motion's own speeddata: values after v_tcp, and its number style
        let own = match &s.m.speed.kind {
            SpeedKind::Inline(x) => Some((x.as_ref(), s.file)),
            SpeedKind::Named(sp) => match model.lookup_decl(s.routine, LcName::of(sp.text(text)).as_str()) {
                Lookup::Found(d) => match &model.decls[d].value {
                    Value::Speed(x) => Some((x.as_ref(), model.decls[d].file)),
                    _ => None,
                },
                _ => None,
            },
        };
        // the declaration the new one copies: last speeddata of the module, else its last data
        let (template_speed, template_any) = *self.templates.entry(module).or_insert_with(|| {
            let decls = &model.modules[module].decls;
            (decls.iter().rev().copied().find(|&d| matches!(model.decls[d].value, Value::Speed(_))), decls.last().copied())
        });
        let mfile = model.modules[module].file;
        let mtext = self.text(mfile);
        let tspeed = template_speed.and_then(|d| match &model.decls[d].value {
            Value::Speed(x) => Some((x.as_ref(), d)),
            _ => None,
        });
        let sep = match tspeed {
            Some((x, _)) => mtext.get(x.elems[0].e()..x.elems[1].s()).unwrap_or(",").to_owned(),
            None => {
                own.map_or(",".to_owned(), |(x, f)| self.text(f).get(x.elems[0].e()..x.elems[1].s()).unwrap_or(",").to_owned())
            }
        };
        let rest = match own {
            Some((x, f)) => self.text(f).get(x.elems[1].s()..x.elems[3].e()).unwrap_or("500,5000,1000").to_owned(),
            None => PREDEFINED_REST.join(&sep),
        };
        let style = match (tspeed, own) {
            (Some((x, _)), _) => style_of(x.elems[0].text(mtext)),
            (None, Some((x, f))) => style_of(x.elems[0].text(self.text(f))),
            _ => NumStyle::default(),
        };
        // padding inside the brackets, as the template writes it (`[ 25, 300, 5000, 1000 ]`)
        let (open_pad, close_pad) = match tspeed {
            Some((x, _)) => (
                mtext.get(x.span.s() + 1..x.elems[0].s()).unwrap_or("").to_owned(),
                mtext.get(x.elems[3].e()..x.span.e().saturating_sub(1)).unwrap_or("").to_owned(),
            ),
            None => (String::new(), String::new()),
        };
        let value = format!("[{open_pad}{}{sep}{rest}{close_pad}]", fmt_speed(v_mm, style));
        if let Some(n) = self.speed_names.get(&value) {
            return Some(n.clone());
        }
        let name = loop {
            self.next_speed += 1;
            let n = format!("vRm{}", self.next_speed);
            if !self.names.contains(&n.to_ascii_lowercase()) {
                break n;
            }
        };
        self.names.insert(name.to_ascii_lowercase());
        let le = line_end_of(mtext);
        let (storage, typ, gap, at) = match (tspeed, template_any) {
            (Some((_, d)), _) => {
                let t = &model.decls[d];
                (
                    t.storage_tok.text(mtext).to_owned(),
                    t.type_tok.text(mtext).to_owned(),
                    t.assign_gap.text(mtext).to_owned(),
                    Some(d),
                )
            }
            (None, Some(d)) => {
                ("CONST".to_owned(), "speeddata".to_owned(), model.decls[d].assign_gap.text(mtext).to_owned(), Some(d))
            }
            (None, None) => ("CONST".to_owned(), "speeddata".to_owned(), ":=".to_owned(), None),
        };
        let gap = if gap.contains(":=") { gap } else { ":=".to_owned() };
        let (offset, indent) = match at {
            Some(d) => {
                let t = &model.decls[d];
                (after_line(mtext, t.stmt.e().saturating_sub(1)), indent_at(mtext, t.stmt.s()).to_owned())
            }
            None => {
                let mi = &model.modules[module];
                let indent = mi
                    .routines
                    .first()
                    .map_or("  ".to_owned(), |&r| indent_at(mtext, model.routines[r].start as usize).to_owned());
                (after_line(mtext, mi.header_end as usize), indent)
            }
        };
        let line = format!("{indent}{storage} {typ} {name}{gap}{value};");
        let text = if offset.1 { format!("{le}{line}") } else { format!("{line}{le}") };
        self.edit(mfile, offset.0, offset.0, text);
        self.speed_names.insert(value, name.clone());
        Some(name)
    }

    /// Give the statement `s` the TCP feed `v` [m/s].
    fn set_feed(&mut self, s: &Stmt, v: f64) {
        let v_mm = v * 1000.0;
        if let (Some((_, sp)), None) = (s.m.speed.v, s.m.speed.t) {
            let style = style_of(sp.text(self.text(s.file)));
            let txt = fmt_speed(v_mm, style);
            self.edit(s.file, sp.s(), sp.e(), txt);
            return;
        }
        if let Some(name) = self.speed_decl(s, v_mm) {
            self.edit(s.file, s.m.speed.full.s(), s.m.speed.full.e(), name);
        }
    }

    /// `FeedEdit::Corrected`: `MoveL`s to the corrected segment ends before the statement,
    /// whose target becomes the corrected end (a `MoveC` becomes a `MoveL`).
    fn corrected(&mut self, i: usize, s: &Stmt, segments: &[crate::nc::CorrectedSegment], transform: Option<&Isometry3<f64>>) {
        let m = &s.m;
        let circular = matches!(m.instr, Instr::MoveC | Instr::MoveCDO);
        if !(circular || matches!(m.instr, Instr::MoveL | Instr::MoveLDO)) {
            return self.err_motion(
                i,
                "only MoveL, MoveLDO, MoveC and MoveCDO can be corrected (joint motions have no TCP path; Trigg/Sync motions would move their events)".into(),
            );
        }
        if i == 0 {
            return self.err_motion(i, "the first motion has no start point: cannot be corrected".into());
        }
        let (prev, cur) = (&self.program.motions[i - 1], &self.program.motions[i]);
        let (Target::Pose { pose: a, .. }, Target::Pose { pose: b, .. }) = (&prev.target, &cur.target) else {
            return self.err_motion(
                i,
                "the motion or the previous one goes to a joint target: expected Cartesian targets to correct (joint targets need inverse kinematics)".into(),
            );
        };
        if prev.frame != cur.frame || prev.tool != cur.tool {
            return self
                .err_motion(i, "the previous motion uses another work object or tool: expected the same to correct".into());
        }
        let via = match &cur.interpolation {
            Interpolation::Circular { via } => match via.as_ref() {
                Target::Pose { pose, .. } => Some(pose.translation.vector),
                _ => return self.err_motion(i, "the circle point is a joint target".into()),
            },
            _ => None,
        };
        let Some((rt, tfile)) = self.robtarget_of(s, &m.target) else { return self.mismatch(i, "target not found") };
        let target_span = match &m.target {
            TargetRef::Inline(r) => r.span,
            TargetRef::Named { span, .. } => *span,
            TargetRef::InlineJoint(_) => return self.mismatch(i, "joint target"),
        };
        let ttext = self.text(tfile);
        let text = self.text(s.file);
        let conf = rt.conf_span.text(ttext);
        let extax = rt.extax_span.text(ttext);
        let zone = if m.zone.text(text).eq_ignore_ascii_case("fine") { "z0" } else { m.zone_full.text(text) };
        let tool = &text[m.tool.s()..m.after_tool.e()];
        let stmt_span = cur.statement;
        let sep = sep_of(&text[stmt_span.start..stmt_span.end]);
        let le = line_end_of(text);
        let indent = indent_at(text, stmt_span.start);
        let (qa, qb) = (a.rotation, b.rotation);
        let (pa, pb) = (a.translation.vector, b.translation.vector);
        let rt = rt.clone();
        let mut targets = Vec::with_capacity(segments.len());
        for seg in segments {
            let f = seg.end_fraction.min(1.0);
            let Some(q) = qa.try_slerp(&qb, f, 1e-9) else {
                return self.err_motion(i, "the orientation turns by 180 degrees along the motion: slerp is ambiguous".into());
            };
            let at = match &via {
                Some(v) => match crate::nc::motion_toolpath::arc_point_through(&pa, v, &pb, f) {
                    Some(p) => p,
                    None => return self.err_motion(i, "circular motion through three collinear points".into()),
                },
                None => pa + (pb - pa) * f,
            };
            let mut p = seg.correction.apply(&Isometry3::from_parts(Translation3::from(at), q));
            if let Some(t) = transform {
                p = t * p;
            }
            let (pos, rot) = pose_texts(&p, &rt.pose, ttext);
            targets.push(format!("[{pos},{rot},{conf},{extax}]"));
        }
        let mut insert = String::new();
        for (seg, t) in segments.iter().zip(&targets).take(segments.len() - 1) {
            let Some(speed) = self.speed_decl(s, seg.feed * 1000.0) else { return };
            insert.push_str(&format!("MoveL {t}{sep}{speed}{sep}{zone}{sep}{tool};{le}{indent}"));
        }
        self.edit(s.file, stmt_span.start, stmt_span.start, insert);
        let Some(last) = targets.last() else { return };
        let (start, end) = if circular { (stmt_span.start, target_span.e()) } else { (target_span.s(), target_span.e()) };
        let text = if circular { format!("MoveL {last}") } else { last.clone() };
        self.edit(s.file, start, end, text);
        self.replaced.push((s.file, start, end));
        if let Some(seg) = segments.last() {
            self.set_feed(s, seg.feed);
        }
    }

    fn split(&mut self, i: usize, s: &Stmt, segments: &[crate::nc::FeedSegment], transform: Option<&Isometry3<f64>>) {
        let m = &s.m;
        if !matches!(m.instr, Instr::MoveL | Instr::MoveLDO) {
            let what = if matches!(self.program.motions[i].interpolation, Interpolation::Circular { .. }) {
                "circular motions cannot be split exactly (RAPID reorients along arcs by CirPathMode): expected a FeedEdit::Set"
            } else {
                "only MoveL and MoveLDO can be split (joint motions have no straight path; Trigg/Sync motions would move their events)"
            };
            return self.err_motion(i, what.to_owned());
        }
        if i == 0 {
            return self.err_motion(i, "the first motion has no start point: cannot be split".into());
        }
        let (prev, cur) = (&self.program.motions[i - 1], &self.program.motions[i]);
        let (Target::Pose { pose: a, .. }, Target::Pose { pose: b, .. }) = (&prev.target, &cur.target) else {
            return self.err_motion(
                i,
                "the previous motion goes to a joint target: the start pose of the line is unknown without forward kinematics"
                    .into(),
            );
        };
        if prev.frame != cur.frame || prev.tool != cur.tool {
            return self
                .err_motion(i, "the previous motion uses another work object or tool: expected the same for a split".into());
        }
        let d = b.translation.vector - a.translation.vector;
        if d.norm() < 1e-9 {
            return self.err_motion(i, "zero-length linear motion: cannot be split by path length".into());
        }
        let Some((rt, tfile)) = self.robtarget_of(s, &m.target) else { return self.mismatch(i, "target not found") };
        let ttext = self.text(tfile);
        let text = self.text(s.file);
        let conf = rt.conf_span.text(ttext);
        let extax = rt.extax_span.text(ttext);
        let zone = if m.zone.text(text).eq_ignore_ascii_case("fine") { "z0" } else { m.zone_full.text(text) };
        let tool = &text[m.tool.s()..m.after_tool.e()];
        let stmt_span = cur.statement;
        let sep = sep_of(&text[stmt_span.start..stmt_span.end]);
        let le = line_end_of(text);
        let indent = indent_at(text, stmt_span.start);
        let mut insert = String::new();
        let (qa, qb) = (a.rotation, b.rotation);
        let start_t = a.translation.vector;
        let rt = rt.clone();
        for seg in &segments[..segments.len() - 1] {
            let f = seg.end_fraction;
            let Some(q) = qa.try_slerp(&qb, f, 1e-9) else {
                return self.err_motion(i, "the orientation turns by 180 degrees along the line: slerp is ambiguous".into());
            };
            let mut p = Isometry3::from_parts(Translation3::from(start_t + d * f), q);
            if let Some(t) = transform {
                p = t * p;
            }
            let (pos, rot) = pose_texts(&p, &rt.pose, ttext);
            let Some(speed) = self.speed_decl(s, seg.feed * 1000.0) else { return };
            insert.push_str(&format!("MoveL [{pos},{rot},{conf},{extax}]{sep}{speed}{sep}{zone}{sep}{tool};{le}{indent}"));
        }
        self.edit(s.file, stmt_span.start, stmt_span.start, insert);
        if let Some(last) = segments.last() {
            self.set_feed(s, last.feed);
        }
    }

    fn feeds(&mut self, edits: &BTreeMap<usize, FeedEdit>, transform: Option<&Isometry3<f64>>) {
        let n = self.program.motions.len();
        // instances of the edited statements (a PROC called more than once runs them again)
        let mut by_stmt: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
        for &i in edits.keys() {
            if let Some(m) = self.program.motions.get(i) {
                by_stmt.insert((m.statement.file, m.statement.start), Vec::new());
            }
        }
        if !by_stmt.is_empty() {
            for (i, m) in self.program.motions.iter().enumerate() {
                if let Some(v) = by_stmt.get_mut(&(m.statement.file, m.statement.start)) {
                    v.push(i);
                }
            }
        }
        let mut done: HashSet<(usize, usize)> = HashSet::new();
        for (&i, e) in edits {
            if i >= n {
                self.err_plain(format!("feed edit for motion {i}: the program has {n} motions"));
                continue;
            }
            if let Err(msg) = check_edit(e) {
                self.err_motion(i, msg);
                continue;
            }
            let m = &self.program.motions[i];
            let key = (m.statement.file, m.statement.start);
            if !done.insert(key) {
                continue;
            }
            let inst = by_stmt.get(&key).cloned().unwrap_or_else(|| vec![i]);
            if inst.len() > 1 {
                if matches!(e, FeedEdit::Split(_) | FeedEdit::Corrected(_)) {
                    self.err_motion(
                        i,
                        format!(
                            "the statement runs {} times (motions {inst:?}, its PROC is called more than once): cannot be split",
                            inst.len()
                        ),
                    );
                    continue;
                }
                if !inst.iter().all(|j| edits.get(j) == Some(e)) {
                    self.err_motion(i, format!("motions {inst:?} are one statement (its PROC is called more than once): expected the same feed edit for all of them"));
                    continue;
                }
            }
            let transform = if self.program.motions[i].frame == FrameId::Base { transform } else { None };
            let Some(s) = self.stmt(i) else { continue };
            match e {
                FeedEdit::Set(v) => self.set_feed(&s, *v),
                FeedEdit::Split(segs) => self.split(i, &s, segs, transform),
                FeedEdit::Corrected(segs) => self.corrected(i, &s, segs, transform),
            }
        }
    }

    fn placement(&mut self, d: &Isometry3<f64>) {
        let model = self.model;
        let mut wobjs: BTreeSet<usize> = BTreeSet::new();
        let mut undeclared: BTreeSet<String> = BTreeSet::new();
        let mut base_targets: BTreeMap<(usize, usize), (RobTarget, usize)> = BTreeMap::new();
        let mut wobj_targets: HashSet<(usize, usize)> = HashSet::new();
        let mut joints = Vec::new();
        let mut last_frame: Option<(usize, String, Option<usize>)> = None;
        for (i, m) in self.program.motions.iter().enumerate() {
            let base = m.frame == FrameId::Base;
            if let FrameId::Name(n) = &m.frame {
                let routine = self.routine_of(m.statement.file, m.statement.start);
                let decl = match &last_frame {
                    Some((r, ln, d)) if Some(*r) == routine && ln == n => *d,
                    _ => {
                        let d = routine.and_then(|r| match model.lookup_decl(r, LcName::of(n).as_str()) {
                            Lookup::Found(d) if matches!(model.decls[d].value, Value::Wobj(_)) => Some(d),
                            _ => None,
                        });
                        if let Some(r) = routine {
                            last_frame = Some((r, n.clone(), d));
                        }
                        d
                    }
                };
                match decl {
                    Some(w) => {
                        wobjs.insert(w);
                    }
                    None => {
                        if undeclared.insert(n.clone()) {
                            self.err_motion(
                                i,
                                format!(
                                    "work object {n} is not declared in the program files: cannot write the new placement into it"
                                ),
                            );
                        }
                    }
                }
            }
            if matches!(m.target, Target::Joints(_)) {
                if base {
                    joints.push(i);
                }
                continue;
            }
            let mut keys: Vec<(usize, usize, u32)> = Vec::with_capacity(2);
            if let Some(ts) = m.target_span {
                keys.push((ts.file, ts.start, ts.line as u32));
            }
            if matches!(m.interpolation, Interpolation::Circular { .. }) {
                if let Some(s) = self.stmt(i) {
                    if let Some((via, f)) = s.m.via.as_ref().and_then(|v| self.robtarget_of(&s, v)) {
                        if base {
                            base_targets.entry((f, via.span.s())).or_insert_with(|| (via.clone(), f));
                        } else {
                            wobj_targets.insert((f, via.span.s()));
                        }
                    }
                }
            }
            for (f, start, line) in keys {
                if !base {
                    wobj_targets.insert((f, start));
                    continue;
                }
                if base_targets.contains_key(&(f, start)) {
                    continue;
                }
                match robtarget_at(self.text(f), start, line) {
                    Ok(rt) => {
                        base_targets.insert((f, start), (rt, f));
                    }
                    Err(e) => self.mismatch(i, &e),
                }
            }
        }
        // Inline targets a corrected motion rewrote are written already.
        base_targets.retain(|(f, st), _| !self.replaced.iter().any(|(rf, a, b)| rf == f && st >= a && st < b));
        let transforms = !base_targets.is_empty();
        if transforms {
            if let Some(&first) = joints.first() {
                self.err_motion(
                    first,
                    format!("{} MoveAbsJ joint target(s) cannot follow a re-placement of targets in wobj0 without inverse kinematics: expected the motions in a wobjdata (the placement then goes into its uframe)", joints.len()),
                );
            }
        }
        for &w in &wobjs {
            let decl = &model.decls[w];
            let text = self.text(decl.file);
            let Value::Wobj(wd) = &decl.value else { continue };
            if !wd.ufprog {
                let f = &self.files[decl.file];
                self.errors.push(diag_at(
                    Severity::Error,
                    &f.name,
                    text,
                    decl.stmt.s(),
                    decl.line,
                    format!(
                        "work object {} has a moving user frame (ufprog FALSE): cannot write a fixed placement into it",
                        decl.name.text(text)
                    ),
                ));
                continue;
            }
            let new_u = d * iso(&wd.uframe);
            let (pos, rot) = pose_texts(&new_u, &wd.uframe, text);
            self.edit(decl.file, wd.uframe.pos_span.s(), wd.uframe.pos_span.e(), pos);
            self.edit(decl.file, wd.uframe.rot_span.s(), wd.uframe.rot_span.e(), rot);
        }
        for (key, (rt, file)) in &base_targets {
            if wobj_targets.contains(key) {
                let f = &self.files[*file];
                self.errors.push(diag_at(
                    Severity::Error,
                    &f.name,
                    &f.text,
                    rt.span.s(),
                    0,
                    "this robtarget is used in wobj0 and in a work object: cannot transform it for one and not the other".into(),
                ));
                continue;
            }
            let text = self.text(*file);
            let new = d * iso(&rt.pose);
            let (pos, rot) = pose_texts(&new, &rt.pose, text);
            self.edit(*file, rt.pose.pos_span.s(), rt.pose.pos_span.e(), pos);
            self.edit(*file, rt.pose.rot_span.s(), rt.pose.rot_span.e(), rot);
        }
    }
}

fn check_edit(e: &FeedEdit) -> Result<(), String> {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    match e {
        FeedEdit::Set(v) if ok(*v) => Ok(()),
        FeedEdit::Set(v) => Err(format!("invalid feed {v} m/s: expected a positive finite speed")),
        FeedEdit::Corrected(s) => {
            if s.len() > MAX_SEGMENTS {
                return Err(format!("expected 1 to {MAX_SEGMENTS} segments, found {}", s.len()));
            }
            crate::nc::check_corrected_segments(s)
        }
        FeedEdit::Split(s) => {
            if s.is_empty() || s.len() > MAX_SEGMENTS {
                return Err(format!("expected 1 to {MAX_SEGMENTS} segments, found {}", s.len()));
            }
            let mut prev = 0.0;
            for seg in s {
                if !(seg.end_fraction > prev && seg.end_fraction <= 1.0 + 1e-12) {
                    return Err(format!(
                        "segment end fractions must increase within (0, 1]: found {} after {prev}",
                        seg.end_fraction
                    ));
                }
                if !ok(seg.feed) {
                    return Err(format!("invalid feed {} m/s in a segment: expected a positive finite speed", seg.feed));
                }
                prev = seg.end_fraction;
            }
            if (prev - 1.0).abs() > 1e-9 {
                return Err(format!("the last segment must end at fraction 1, found {prev}"));
            }
            Ok(())
        }
    }
}

/// Write `program` with `edits` (see the module documentation).
pub(crate) fn rewrite(program: &NcProgram, edits: &ProgramEdits) -> Result<Vec<SourceFile>, Diagnostics> {
    // The writer's view of the files: declarations and routine extents (statements are read
    // again only where an edit needs them, at the spans the program carries).
    let mut diags = Diags::default();
    let model = parse_files_mode(&program.files, &mut diags, true);
    if !diags.errors.is_empty() {
        return Err(Diagnostics(diags.errors));
    }
    let mut extents: Vec<(usize, u32, u32, usize)> =
        model.routines.iter().enumerate().map(|(i, r)| (r.file, r.start, r.end, i)).collect();
    extents.sort_unstable();
    let mut w = Writer {
        files: &program.files,
        program,
        model: &model,
        edits: Vec::new(),
        errors: Vec::new(),
        names: model.declared_names(),
        next_speed: 0,
        speed_names: HashMap::new(),
        templates: HashMap::new(),
        extents,
        replaced: Vec::new(),
    };
    let transform = edits.placement.map(|p| p.new_frame * p.old_frame.inverse());
    if let Some(d) = &transform {
        if !(d.translation.vector.iter().all(|x| x.is_finite()) && d.rotation.coords.iter().all(|x| x.is_finite())) {
            w.err_plain("invalid placement: expected finite frames".into());
        } else {
            w.placement(d);
        }
    }
    w.feeds(&edits.feeds, transform.as_ref());
    if !w.errors.is_empty() {
        return Err(Diagnostics(w.errors));
    }
    let edits_list = std::mem::take(&mut w.edits);
    let mut out = apply_edits(&program.files, &edits_list).map_err(|e| {
        let name = program.files.first().map_or("", |f| f.name.as_str());
        Diagnostics(vec![Diagnostic::error(name, 0, 0, "", format!("internal writer error: {e}"))])
    })?;
    if let Some(n) = edits.max_lines_per_file {
        out = paging::paginate(out, n)?;
    }
    Ok(out)
}
