//! The motion sequence: from `PROC main`, statements in order, calls to the program's
//! parameterless PROCs inlined (recursion and depth guarded), every motion resolved to its
//! target, speed, work object and tool.

use super::read::{
    DType, Diags, Instr, ItemKind, JointTarget, LcName, Lookup, Model, MotionStmt, Pose, RKind, RobTarget, Section, Sp,
    SpeedKind, TargetRef, Value, lower,
};
use crate::nc::{ArmConfiguration, Feed, FrameDefinition, FrameId, Interpolation, Motion, SourceFile, SourceSpan, Target};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use robomach::deviation::Configuration;
use robomach::robot::Joints;
use std::collections::HashSet;

/// Most motions of one program (after inlining calls).
pub const MAX_MOTIONS: usize = 20_000_000;
/// Deepest chain of PROC calls followed.
pub const MAX_CALL_DEPTH: usize = 64;

/// Lower-case words that stand alone before `;` without being calls of a program's PROCs:
/// keywords and RAPID's parameterless instructions (RAPID reference manual, instructions).
pub const NON_CALL_WORDS: &[&str] = &[
    "return",
    "exit",
    "stop",
    "break",
    "exitcycle",
    "stopmove",
    "startmove",
    "storepath",
    "restopath",
    "clearpath",
    "tperase",
    "pdispoff",
    "eoffsoff",
    "corrclear",
    "resetretrycount",
    "stopmovereset",
    "spystop",
    "retry",
    "trynext",
    "raise",
    "endproc",
    "endfunc",
    "endtrap",
    "endmodule",
    "else",
    "endif",
    "endfor",
    "endwhile",
    "endtest",
];

/// Predefined speeddata (RAPID reference manual, "speeddata", predefined data): name and
/// v_tcp [mm/s]; all have v_ori = 500 deg/s, v_leax = 5000 mm/s, v_reax = 1000 deg/s.
pub const PREDEFINED_SPEEDS: [(&str, f64); 25] = [
    ("v5", 5.0),
    ("v10", 10.0),
    ("v20", 20.0),
    ("v30", 30.0),
    ("v40", 40.0),
    ("v50", 50.0),
    ("v60", 60.0),
    ("v80", 80.0),
    ("v100", 100.0),
    ("v150", 150.0),
    ("v200", 200.0),
    ("v300", 300.0),
    ("v400", 400.0),
    ("v500", 500.0),
    ("v600", 600.0),
    ("v800", 800.0),
    ("v1000", 1000.0),
    ("v1500", 1500.0),
    ("v2000", 2000.0),
    ("v2500", 2500.0),
    ("v3000", 3000.0),
    ("v4000", 4000.0),
    ("v5000", 5000.0),
    ("v6000", 6000.0),
    ("v7000", 7000.0),
];

/// v_ori, v_leax, v_reax of the predefined speeddata, as RAPID writes them.
pub const PREDEFINED_REST: [&str; 3] = ["500", "5000", "1000"];

pub(crate) fn predefined_speed(lc: &str) -> Option<f64> {
    PREDEFINED_SPEEDS.iter().find(|(n, _)| *n == lc).map(|(_, v)| *v)
}

/// A RAPID pose (mm, quaternion w first) as an isometry in metres.
pub(crate) fn iso(p: &Pose) -> Isometry3<f64> {
    let [w, x, y, z] = p.quat;
    Isometry3::from_parts(
        Translation3::new(p.pos[0] * 1e-3, p.pos[1] * 1e-3, p.pos[2] * 1e-3),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

/// Decode `[cf1, cf4, cf6, cfx]` where clear: cfx 0..7 of a serial 6-axis robot (RAPID
/// reference manual, confdata): bit 4 = wrist centre behind axis 1, bit 2 = wrist centre behind
/// the lower arm (elbow down), bit 1 = axis 5 negative (wrist flipped against the tool-down
/// pose, robomach's `flip`).
pub(crate) fn decode_conf(conf: &[f64; 4]) -> Option<Configuration> {
    let cfx = conf[3];
    if conf.iter().all(|c| c.fract() == 0.0) && (0.0..=7.0).contains(&cfx) {
        let x = cfx as u8;
        Some(Configuration { back: x & 4 != 0, elbow_down: x & 2 != 0, flip: x & 1 != 0 })
    } else {
        None
    }
}

/// A resolved target.
#[derive(Debug, Clone, Copy)]
pub(crate) enum TVal<'m> {
    Pose(&'m RobTarget),
    Joints(&'m JointTarget),
}

/// The walk's output.
#[derive(Debug, Default)]
pub(crate) struct Walked {
    pub motions: Vec<Motion>,
    pub frames: Vec<FrameDefinition>,
}

struct Walker<'m> {
    model: &'m Model,
    files: &'m [SourceFile],
    diags: &'m mut Diags,
    out: Walked,
    stack: Vec<usize>,
    moves: Vec<u8>,
    stop: bool,
    lc: String,
    warned: HashSet<(usize, u32)>,
    warned_extax: bool,
    warned_handler: bool,
    /// Unresolved calls already warned about (lower case).
    warned_calls: HashSet<String>,
    cache: Cache,
}

impl Model {
    /// Resolve a target reference seen from `routine`: value and declaration.
    pub(crate) fn resolve_target<'m>(
        &'m self,
        routine: usize,
        t: &'m TargetRef,
        text: &str,
    ) -> Result<(TVal<'m>, Option<usize>), String> {
        match t {
            TargetRef::Inline(r) => Ok((TVal::Pose(r), None)),
            TargetRef::InlineJoint(j) => Ok((TVal::Joints(j), None)),
            TargetRef::Named { name, index, .. } => {
                let written = name.text(text);
                let lcb = LcName::of(written);
                let lc = lcb.as_str();
                let d = match self.lookup_decl(routine, lc) {
                    Lookup::Found(d) => d,
                    Lookup::NotFound => {
                        return Err(format!(
                            "unknown target {written}: expected a robtarget or jointtarget declared in the program files (e.g. CONST robtarget {written} := [...];)"
                        ));
                    }
                    Lookup::Ambiguous => {
                        return Err(format!("{written} is declared in several modules: expected one declaration"));
                    }
                };
                let decl = &self.decls[d];
                self.check_assigned(lc, written)?;
                let v = match (&decl.value, index) {
                    (Value::Robtarget(r), None) => TVal::Pose(r),
                    (Value::Jointtarget(j), None) => TVal::Joints(j),
                    (Value::Robtargets(v), Some(i)) => TVal::Pose(
                        v.get(i - 1).ok_or_else(|| format!("index {i} is outside the array {written}{{{}}}", v.len()))?,
                    ),
                    (Value::Jointtargets(v), Some(i)) => TVal::Joints(
                        v.get(i - 1).ok_or_else(|| format!("index {i} is outside the array {written}{{{}}}", v.len()))?,
                    ),
                    (Value::Robtargets(_) | Value::Jointtargets(_), None) => {
                        return Err(format!("{written} is an array: expected {written}{{index}}"));
                    }
                    (Value::Robtarget(_) | Value::Jointtarget(_), Some(_)) => return Err(format!("{written} is not an array")),
                    (Value::Missing, _) => return Err(format!("{written} has no value in its declaration: expected := [...]")),
                    (Value::MultiDim, _) => return Err(format!("{written} is a multi-dimensional array: not supported")),
                    (Value::Unread, _) if decl.dtype == DType::Robtarget || decl.dtype == DType::Jointtarget => {
                        return Err(String::new());
                    }
                    _ => return Err(format!("{written} is {}: expected a robtarget or jointtarget", decl.dtype.name())),
                };
                Ok((v, Some(d)))
            }
        }
    }

    fn check_assigned(&self, lc: &str, written: &str) -> Result<(), String> {
        if let Some(&(_, _, line)) = self.assigned.get(lc) {
            return Err(format!("{written} is changed by an assignment on line {line}: only declared values are supported"));
        }
        Ok(())
    }

    /// The speeddata of a motion: its v_tcp [mm/s] (None = vmax) and its declaration (None =
    /// predefined or inline).
    pub(crate) fn speed_base(&self, routine: usize, m: &MotionStmt, text: &str) -> Result<SpeedBase, String> {
        match &m.speed.kind {
            SpeedKind::Inline(s) => Ok((Some(s.v[0]), None)),
            SpeedKind::Named(sp) => {
                let written = sp.text(text);
                let lcb = LcName::of(written);
                let lc = lcb.as_str();
                match self.lookup_decl(routine, lc) {
                    Lookup::Found(d) => {
                        let decl = &self.decls[d];
                        self.check_assigned(lc, written)?;
                        match &decl.value {
                            Value::Speed(s) => Ok((Some(s.v[0]), Some(d))),
                            Value::Unread if decl.dtype == DType::Speeddata => Err(String::new()),
                            Value::Missing if decl.dtype == DType::Speeddata => {
                                Err(format!("speeddata {written} has no value in its declaration"))
                            }
                            _ => Err(format!("{written} is {}: expected a speeddata", decl.dtype.name())),
                        }
                    }
                    Lookup::Ambiguous => Err(format!("{written} is declared in several modules: expected one declaration")),
                    Lookup::NotFound => match predefined_speed(lc) {
                        Some(v) => Ok((Some(v), None)),
                        None if lc == "vmax" => Ok((None, None)),
                        None => Err(format!(
                            "unknown speeddata {written}: expected a predefined one (v5 .. v7000, vmax) or one declared in the program files"
                        )),
                    },
                }
            }
        }
    }
}

/// The feed of a motion whose speeddata has v_tcp `v` [mm/s] (None = vmax).
fn feed_of(m: &MotionStmt, v: Option<f64>) -> Feed {
    if let Some((t, _)) = m.speed.t {
        Feed::Duration(t)
    } else if let Some((v, _)) = m.speed.v {
        Feed::Tcp(v * 1e-3)
    } else {
        match v {
            Some(v) => Feed::Tcp(v * 1e-3),
            None => Feed::Maximum,
        }
    }
}

/// A speeddata's v_tcp [mm/s] (None = vmax) and its declaration.
type SpeedBase = (Option<f64>, Option<usize>);

/// Single-entry caches of names resolved for the previous motion (CAM programs repeat them).
#[derive(Debug, Default)]
struct Cache {
    speed: Option<(usize, String, SpeedBase)>,
    wobj: Option<(usize, String, FrameId, Option<usize>)>,
    tool: Option<(usize, String, String)>,
}

impl<'m> Walker<'m> {
    fn text(&self, file: usize) -> &'m str {
        let files: &'m [SourceFile] = self.files;
        files.get(file).map_or("", |f| f.text.as_str())
    }

    fn err(&mut self, file: usize, sp: Sp, line: u32, msg: String) {
        if msg.is_empty() {
            return; // the declaration's own error was reported
        }
        let f = &self.files[file];
        self.diags.error(&f.name, &f.text, sp.s(), line, msg);
    }

    fn warn(&mut self, file: usize, sp: Sp, line: u32, msg: String) {
        let f = &self.files[file];
        self.diags.warning(&f.name, &f.text, sp.s(), line, msg);
    }

    /// Whether routine `r` (or a PROC it calls) has motions.
    fn moves(&mut self, r: usize) -> bool {
        self.moves_at(r, 0)
    }

    /// `moves` with the call depth bounded (deeper chains are taken as moving: the walk then
    /// reports them as too deep).
    fn moves_at(&mut self, r: usize, depth: usize) -> bool {
        if depth > MAX_CALL_DEPTH {
            return true;
        }
        match self.moves.get(r).copied() {
            Some(1) => return false, // in progress (recursion): decided by the other path
            Some(2) => return false,
            Some(3) => return true,
            _ => {}
        }
        self.moves[r] = 1;
        let model = self.model;
        let rt = &model.routines[r];
        let mut yes = false;
        for item in &rt.items {
            match &item.kind {
                ItemKind::Motion(_) => yes = true,
                ItemKind::Call { name, .. } => {
                    let t = self.text(rt.file);
                    let lc = lower(name.text(t), &mut self.lc).to_owned();
                    if let Lookup::Found(c) = model.lookup_routine(rt.module, &lc) {
                        if model.routines[c].kind == RKind::Proc && self.moves_at(c, depth + 1) {
                            yes = true;
                        }
                    }
                }
                _ => {}
            }
            if yes {
                break;
            }
        }
        self.moves[r] = if yes { 3 } else { 2 };
        yes
    }

    fn walk(&mut self, r: usize) {
        let model = self.model;
        let rt = &model.routines[r];
        self.stack.push(r);
        for item in &rt.items {
            if self.stop || self.diags.full() {
                break;
            }
            if item.section == Section::Handler {
                if matches!(item.kind, ItemKind::Motion(_)) && !self.warned_handler {
                    self.warned_handler = true;
                    self.warn(
                        rt.file,
                        item.stmt,
                        item.line,
                        "motions in ERROR/UNDO/BACKWARD handlers are not part of the normal flow: ignored".into(),
                    );
                }
                continue;
            }
            match &item.kind {
                ItemKind::Motion(m) => self.motion(r, m, item.stmt, item.line),
                ItemKind::Call { name, args } => {
                    let lc = lower(name.text(self.text(rt.file)), &mut self.lc).to_owned();
                    let c = match model.lookup_routine(rt.module, &lc) {
                        Lookup::Found(c) => c,
                        Lookup::NotFound => {
                            // an instruction, or a routine outside the files: a parameterless
                            // call that is no instruction may be a PROC with motions (a page)
                            let lc_name = lc.as_str();
                            if !*args && !NON_CALL_WORDS.contains(&lc_name) && self.warned_calls.insert(lc.clone()) {
                                let written = name.text(self.text(rt.file)).to_owned();
                                self.warn(
                                    rt.file,
                                    *name,
                                    item.line,
                                    format!("call of {written}: no PROC {written} in the modules read (looked up among the folder's modules): its motions, if any, are not read"),
                                );
                            }
                            continue;
                        }
                        Lookup::Ambiguous => {
                            self.err(
                                rt.file,
                                *name,
                                item.line,
                                format!("PROC {} is declared in several modules", name.text(self.text(rt.file))),
                            );
                            continue;
                        }
                    };
                    let callee = &model.routines[c];
                    if callee.kind != RKind::Proc || !self.moves(c) {
                        continue;
                    }
                    let written = name.text(self.text(rt.file)).to_owned();
                    if item.depth > 0 {
                        self.err(rt.file, *name, item.line, format!("call of {written} (which moves the robot) inside IF/FOR/WHILE/TEST: the reader follows straight-line motion code only"));
                    } else if callee.has_params || *args {
                        self.err(
                            rt.file,
                            *name,
                            item.line,
                            format!("call of {written} with parameters: only parameterless PROCs with motions are followed"),
                        );
                    } else if self.stack.contains(&c) {
                        self.err(
                            rt.file,
                            *name,
                            item.line,
                            format!("recursive call of {written}: expected no recursion in the motion code"),
                        );
                    } else if self.stack.len() >= MAX_CALL_DEPTH {
                        self.err(rt.file, *name, item.line, format!("calls nested deeper than {MAX_CALL_DEPTH}"));
                    } else {
                        self.walk(c);
                    }
                }
                ItemKind::CompactIf(names) => {
                    for n in names {
                        let lc = lower(n.text(self.text(rt.file)), &mut self.lc).to_owned();
                        if let Lookup::Found(c) = model.lookup_routine(rt.module, &lc) {
                            if model.routines[c].kind == RKind::Proc && self.moves(c) {
                                self.err(rt.file, *n, item.line, format!("call of {} (which moves the robot) in a compact IF: the reader follows straight-line motion code only", n.text(self.text(rt.file))));
                            }
                        }
                    }
                }
                ItemKind::Return | ItemKind::Exit if item.depth == 0 => {
                    if matches!(item.kind, ItemKind::Exit) {
                        self.stop = true;
                    }
                    break;
                }
                ItemKind::Return | ItemKind::Exit => {
                    if self.moves(r) {
                        self.warn(
                            rt.file,
                            item.stmt,
                            item.line,
                            "conditional RETURN/EXIT: the motions after it are read as executed".into(),
                        );
                    }
                }
                ItemKind::Goto => {
                    if self.moves(r) {
                        self.err(
                            rt.file,
                            item.stmt,
                            item.line,
                            "GOTO in a routine with motions: the reader follows straight-line motion code only".into(),
                        );
                    }
                }
                ItemKind::LateCall => {
                    self.warn(
                        rt.file,
                        item.stmt,
                        item.line,
                        "late-bound call (%...%): not followed, its motions (if any) are not read".into(),
                    );
                }
            }
        }
        self.stack.pop();
    }

    /// File and line of a target value: in the statement or in its declaration `decl`.
    fn target_place(&self, file: usize, stmt: Sp, line: u32, decl: Option<usize>, at: Sp) -> (usize, u32) {
        match decl.and_then(|d| self.model.decls.get(d)) {
            Some(d) => (d.file, d.line + sp_lines(self.text(d.file), d.stmt.s(), at.s()) as u32),
            None => (file, line + sp_lines(self.text(file), stmt.s(), at.s()) as u32),
        }
    }

    /// `line` = the line where `r` starts.
    fn pose_target(&mut self, file: usize, r: &RobTarget, line: u32) -> Target {
        let n2: f64 = r.pose.quat.iter().map(|q| q * q).sum();
        if (n2.sqrt() - 1.0).abs() > 1e-3 && self.warned.insert((file, r.pose.rot_span.start)) {
            self.warn(
                file,
                r.pose.rot_span,
                line,
                format!("the orientation quaternion has length {:.6}: normalized (expected a unit quaternion)", n2.sqrt()),
            );
        }
        if r.extax_used {
            self.extax(file, r.extax_span, line);
        }
        let raw = r.conf_span.text(self.text(file)).to_owned();
        Target::Pose { pose: iso(&r.pose), configuration: Some(ArmConfiguration { raw, decoded: decode_conf(&r.conf) }) }
    }

    fn extax(&mut self, file: usize, sp: Sp, line: u32) {
        if !self.warned_extax {
            self.warned_extax = true;
            self.warn(file, sp, line, "external axis values (other than 9E9) are kept but not modelled".into());
        }
    }

    /// The work object `w` of a motion in routine `r`: frame and declaration (None: reported).
    fn wobj(&mut self, r: usize, w: Sp, file: usize, line: u32) -> Option<(FrameId, Option<usize>)> {
        let model = self.model;
        let written = w.text(self.text(file));
        if let Some((cr, cn, f, d)) = &self.cache.wobj {
            if *cr == r && cn == written {
                return Some((f.clone(), *d));
            }
        }
        let lcb = LcName::of(written);
        let lc = lcb.as_str();
        let out = if lc == "wobj0" {
            (FrameId::Base, None)
        } else {
            match model.lookup_decl(r, lc) {
                Lookup::Found(d) => {
                    let decl = &model.decls[d];
                    match &decl.value {
                        Value::Wobj(wd) => {
                            if let Err(e) = model.check_assigned(lc, written) {
                                self.err(file, w, line, e);
                                return None;
                            }
                            if wd.robhold {
                                self.err(file, w, line, format!("work object {written} is held by the robot (robhold TRUE, stationary tool): not supported"));
                                return None;
                            }
                            if !wd.ufprog && self.warned.insert((decl.file, decl.stmt.start)) {
                                let ufmec = wd.ufmec.text(self.text(decl.file)).to_owned();
                                self.warn(file, w, line, format!("work object {written} has a moving user frame (ufprog FALSE, ufmec {ufmec}): its programmed uframe is used, the coordinated motion is not modelled"));
                            }
                            (FrameId::Name(decl.name.text(self.text(decl.file)).to_owned()), Some(d))
                        }
                        Value::Unread if decl.dtype == DType::Wobjdata => return None,
                        Value::Missing if decl.dtype == DType::Wobjdata => {
                            self.err(file, w, line, format!("wobjdata {written} has no value in its declaration"));
                            return None;
                        }
                        _ => {
                            self.err(file, w, line, format!("{written} is {}: expected a wobjdata", decl.dtype.name()));
                            return None;
                        }
                    }
                }
                Lookup::Ambiguous => {
                    self.err(file, w, line, format!("{written} is declared in several modules"));
                    return None;
                }
                Lookup::NotFound => (FrameId::Name(written.to_owned()), None),
            }
        };
        self.cache.wobj = Some((r, written.to_owned(), out.0.clone(), out.1));
        Some(out)
    }

    /// The tool name of a motion (the declaration's spelling; None: reported).
    fn tool(&mut self, r: usize, sp: Sp, file: usize, line: u32) -> Option<String> {
        let model = self.model;
        let written = sp.text(self.text(file));
        if let Some((cr, cn, name)) = &self.cache.tool {
            if *cr == r && cn == written {
                return Some(name.clone());
            }
        }
        let lcb = LcName::of(written);
        let mut name = written.to_owned();
        if let Lookup::Found(d) = model.lookup_decl(r, lcb.as_str()) {
            let decl = &model.decls[d];
            match &decl.value {
                Value::Tool(t) => {
                    if t.robhold {
                        name = decl.name.text(self.text(decl.file)).to_owned();
                    } else {
                        self.err(file, sp, line, format!("tool {written} is stationary (robhold FALSE): not supported"));
                        return None;
                    }
                }
                Value::Unread | Value::Missing if decl.dtype == DType::Tooldata => {}
                _ => {
                    self.err(file, sp, line, format!("{written} is {}: expected a tooldata", decl.dtype.name()));
                    return None;
                }
            }
        }
        self.cache.tool = Some((r, written.to_owned(), name.clone()));
        Some(name)
    }

    fn motion(&mut self, r: usize, m: &MotionStmt, stmt: Sp, line: u32) {
        let model = self.model;
        let file = model.routines[r].file;
        let text = self.text(file);
        if self.out.motions.len() >= MAX_MOTIONS {
            if self.out.motions.len() == MAX_MOTIONS {
                self.err(file, stmt, line, format!("more than {MAX_MOTIONS} motions: expected a smaller program"));
                self.stop = true;
            }
            return;
        }
        let (target, target_decl) = match model.resolve_target(r, &m.target, text) {
            Ok((TVal::Pose(p), d)) if m.instr != Instr::MoveAbsJ => {
                let (f, l) = self.target_place(file, stmt, line, d, p.span);
                (self.pose_target(f, p, l), d)
            }
            Ok((TVal::Joints(j), d)) if m.instr == Instr::MoveAbsJ => {
                if j.extax_used {
                    let (f, l) = self.target_place(file, stmt, line, d, j.span);
                    self.extax(f, j.span, l);
                }
                (Target::Joints(Joints::from_fn(|i, _| j.robax[i].to_radians())), d)
            }
            Ok(_) => {
                let msg = if m.instr == Instr::MoveAbsJ {
                    "MoveAbsJ needs a jointtarget"
                } else {
                    "expected a robtarget, found a jointtarget (MoveAbsJ moves to jointtargets)"
                };
                return self.err(file, target_span(&m.target), line, msg.into());
            }
            Err(e) => return self.err(file, target_span(&m.target), line, e),
        };
        let interpolation = match &m.via {
            Some(v) => match model.resolve_target(r, v, text) {
                Ok((TVal::Pose(p), d)) => {
                    let (f, l) = self.target_place(file, stmt, line, d, p.span);
                    Interpolation::Circular { via: Box::new(self.pose_target(f, p, l)) }
                }
                Ok(_) => {
                    return self.err(
                        file,
                        target_span(v),
                        line,
                        "expected a robtarget as the circle point, found a jointtarget".into(),
                    );
                }
                Err(e) => return self.err(file, target_span(v), line, e),
            },
            None if m.instr.is_joint() => Interpolation::Joint,
            None => Interpolation::Linear,
        };
        let base = match &m.speed.kind {
            SpeedKind::Named(sp) => {
                let written = sp.text(text);
                match &self.cache.speed {
                    Some((cr, cn, v)) if *cr == r && cn == written => Ok(*v),
                    _ => {
                        let v = model.speed_base(r, m, text);
                        if let Ok(v) = v {
                            self.cache.speed = Some((r, written.to_owned(), v));
                        }
                        v.map_err(|e| e.to_owned())
                    }
                }
            }
            SpeedKind::Inline(_) => model.speed_base(r, m, text).map_err(|e| e.to_owned()),
        };
        let feed = match base {
            Ok((v, _)) => feed_of(m, v),
            Err(e) => return self.err(file, m.speed.expr, line, e),
        };
        // work object
        // (MoveAbsJ uses its \WObj only for the speed: joint targets are in no frame)
        let (frame, _wobj_decl) = match m.wobj {
            Some(w) => match self.wobj(r, w, file, line) {
                Some(_) if m.instr == Instr::MoveAbsJ => (FrameId::Base, None),
                Some(x) => x,
                None => return,
            },
            None => (FrameId::Base, None),
        };
        // tool
        let Some(tool_name) = self.tool(r, m.tool, file, line) else { return };
        let feed_span = match m.speed.v {
            Some((_, sp)) if m.speed.t.is_none() => sp,
            _ => m.speed.full,
        };
        let ss = |sp: Sp| SourceSpan { file, start: sp.s(), end: sp.e(), line: line as usize };
        let target_span = match target_decl {
            Some(d) => {
                let decl = &model.decls[d];
                let sp = match (&m.target, &decl.value) {
                    (TargetRef::Named { index: Some(i), .. }, Value::Robtargets(v)) => v.get(i - 1).map(|x| x.span),
                    (TargetRef::Named { index: Some(i), .. }, Value::Jointtargets(v)) => v.get(i - 1).map(|x| x.span),
                    (_, Value::Robtarget(x)) => Some(x.span),
                    (_, Value::Jointtarget(x)) => Some(x.span),
                    _ => None,
                }
                .unwrap_or(decl.stmt);
                // the declaration's line, not the motion's
                let line = decl.line as usize + sp_lines(self.text(decl.file), decl.stmt.s(), sp.s());
                SourceSpan { file: decl.file, start: sp.s(), end: sp.e(), line }
            }
            None => ss(target_span(&m.target)),
        };
        self.out.motions.push(Motion {
            interpolation,
            target,
            feed,
            frame,
            tool: Some(FrameId::Name(tool_name)),
            statement: ss(stmt),
            feed_span: Some(ss(feed_span)),
            target_span: Some(target_span),
        });
        // Lines of the feed span / statement may differ from `line` for multi-line statements;
        // fix them exactly.
        if let Some(last) = self.out.motions.last_mut() {
            if let Some(f) = last.feed_span.as_mut() {
                f.line = line as usize + sp_lines(text, stmt.s(), f.start);
            }
            if let Some(t) = last.target_span.as_mut() {
                if t.file == file && target_decl.is_none() {
                    t.line = line as usize + sp_lines(text, stmt.s(), t.start);
                }
            }
        }
    }
}

/// Number of line ends between two offsets.
fn sp_lines(text: &str, from: usize, to: usize) -> usize {
    text.as_bytes().get(from..to).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count())
}

pub(crate) fn target_span(t: &TargetRef) -> Sp {
    match t {
        TargetRef::Inline(r) => r.span,
        TargetRef::InlineJoint(j) => j.span,
        TargetRef::Named { span, .. } => *span,
    }
}

/// Walk the program from its entry routine.
pub(crate) fn walk(model: &Model, files: &[SourceFile], diags: &mut Diags) -> Walked {
    let mut w = Walker {
        model,
        files,
        diags,
        out: Walked::default(),
        stack: Vec::new(),
        moves: vec![0; model.routines.len()],
        stop: false,
        lc: String::new(),
        warned: HashSet::new(),
        warned_extax: false,
        warned_handler: false,
        warned_calls: HashSet::new(),
        cache: Cache::default(),
    };
    let n: usize = model.routines.iter().map(|r| r.items.iter().filter(|i| matches!(i.kind, ItemKind::Motion(_))).count()).sum();
    w.out.motions.reserve(n.min(MAX_MOTIONS));
    // frames: every module-level wobjdata with a value
    for d in &model.decls {
        if d.routine.is_some() {
            continue;
        }
        if let Value::Wobj(wd) = &d.value {
            let text = w.text(d.file);
            w.out.frames.push(FrameDefinition {
                id: FrameId::Name(d.name.text(text).to_owned()),
                pose: iso(&wd.uframe) * iso(&wd.oframe),
                span: SourceSpan { file: d.file, start: d.stmt.s(), end: d.stmt.e(), line: d.line as usize },
            });
        }
    }
    let mains: Vec<usize> = model
        .routine_names
        .get("main")
        .map(|v| v.iter().copied().filter(|&r| model.routines[r].kind == RKind::Proc).collect())
        .unwrap_or_default();
    let entry = match mains.as_slice() {
        [r] => Some(*r),
        [] => {
            let procs: Vec<usize> = (0..model.routines.len()).filter(|&r| model.routines[r].kind == RKind::Proc).collect();
            match procs.as_slice() {
                [r] => {
                    let rt = &model.routines[*r];
                    let name = rt.name.text(w.text(rt.file)).to_owned();
                    w.warn(
                        rt.file,
                        rt.name,
                        rt.line,
                        format!("no PROC main: the only PROC, {name}, is read as the entry routine"),
                    );
                    Some(*r)
                }
                _ => {
                    if let Some(f) = files.first() {
                        w.diags.errors.push(crate::diagnostics::Diagnostic::error(
                            &f.name,
                            0,
                            0,
                            "",
                            "no PROC main: expected the entry routine PROC main() in one of the program files",
                        ));
                    }
                    None
                }
            }
        }
        [first, rest @ ..] => {
            for &r in rest {
                let rt = &model.routines[r];
                w.err(rt.file, rt.name, rt.line, "PROC main is declared more than once: expected one entry routine".into());
            }
            Some(*first)
        }
    };
    if let Some(e) = entry {
        if model.routines[e].has_params {
            let rt = &model.routines[e];
            w.err(rt.file, rt.name, rt.line, "the entry routine must not have parameters".into());
        } else {
            w.walk(e);
        }
    }
    w.out
}
