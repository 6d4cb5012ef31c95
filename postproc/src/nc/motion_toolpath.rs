//! From a program's motions to the Digital-Model's toolpath (part frame, SI).
//!
//! Frames: a target in `FrameId::Base` is in the robot base; a frame the program defines
//! (INFORM MFRAME, KRL $BASE, RAPID wobjdata, G-code G10) has its programmed pose; a frame the
//! program only names (a user frame taught in the controller) is the job's workpiece frame
//! (`T_b_wp`, Eq. 1). Joint targets are converted with the robot model (FK, Eq. 2). Circular
//! motions are linearized through start, via and end to the chord tolerance. Joint-interpolated
//! and rapid motions do not cut; linear, circular and spline motions cut at their TCP feed.
//!
//! Tool-axis targets (G-code, APT) are in the part frame. G-code work offsets: a target in
//! another offset than the first motion's (the part frame) is moved by `T_ref^-1 T_k` where the
//! program defines both offsets (`G10 L2`); offsets the program only names are the part frame
//! (like user frames above), and a motion between a defined and an undefined offset is an error
//! (their relation is not in the program). A G-code program starts at the origin of its work
//! frame with the tool axis +Z (the reader's convention, [`super::gcode_program`]): the toolpath
//! starts there with a rapid vertex (motion index 0, the first motion's line).
//!
//! Checks (errors at the motion's statement, [`RobotEnvelope`]): a joint target is taken as
//! written and must lie inside the robot's joint limits (it is never wrapped or solved again
//! onto another branch); the chord of a cutting motion (each straight piece of its
//! linearization) must stay inside the robot's reach and out of its base.

use super::{DialectKind, Feed, FrameId, Interpolation, Motion, NcProgram, Target};
use crate::diagnostics::{Diagnostic, Diagnostics};
use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use robomach::kinematics::Chain;
use robomach::robot::{Frame, Joints, Robot};
use robomach::toolpath::{MotionKind, PathVertex};

/// What the conversion needs from the cell.
#[derive(Debug, Clone, Copy)]
pub struct ToolpathContext<'a> {
    /// The robot whose joint limits and reach the motions are checked against (see the module
    /// doc); `None`: not checked, where no robot is given (`rewrite` without a job computes
    /// feeds with the demo cell, which says nothing about the user's robot).
    pub robot: Option<&'a Robot>,
    /// Forward kinematics of the robot.
    pub chain: &'a Chain,
    /// TCP on the flange.
    pub tcp: Frame,
    /// The job's workpiece frame in the robot base (Eq. 1).
    pub part_in_base: Frame,
}

/// A tool pose in the part frame.
#[derive(Debug, Clone, Copy)]
struct PartPose {
    p: Vector3<f64>,
    r: Matrix3<f64>,
    /// Whether the rotation about the tool axis is fixed by the program.
    full: bool,
}

fn frame_pose(program: &NcProgram, id: &FrameId, ctx: &ToolpathContext<'_>) -> Frame {
    match id {
        FrameId::Base => Frame::identity(),
        other => program.frames.iter().find(|f| &f.id == other).map_or(ctx.part_in_base, |f| Frame::from(&f.pose)),
    }
}

/// The map from a tool-axis target's work offset `frame` into the part frame (the work offset
/// `reference` of the first motion); `Err` names the offsets whose relation is unknown.
fn tool_axis_frame(program: &NcProgram, frame: &FrameId, reference: &FrameId) -> Result<Frame, String> {
    if frame == reference {
        return Ok(Frame::identity());
    }
    let pose = |id: &FrameId| program.frames.iter().find(|f| &f.id == id).map(|f| Frame::from(&f.pose));
    match (pose(frame), pose(reference)) {
        (Some(k), Some(r)) => Ok(r.inverse().compose(&k)),
        (None, None) => Ok(Frame::identity()),
        (k, _) => Err(format!(
            "motion in {} after motions in {}: the program defines (G10 L2) only {} of the two, so their relation is unknown; expected both offsets defined in the program or neither",
            offset_name(frame),
            offset_name(reference),
            offset_name(if k.is_some() { frame } else { reference })
        )),
    }
}

fn offset_name(id: &FrameId) -> String {
    match id {
        FrameId::Number(n @ 1..=6) => format!("work offset G{}", 53 + n),
        FrameId::Number(n) => format!("frame {n}"),
        FrameId::Name(s) => format!("frame {s}"),
        FrameId::Base => "the machine frame".to_string(),
    }
}

/// `tool_frame`: for tool-axis targets, the map from the motion's frame into the part frame
/// ([`tool_axis_frame`]).
fn target_in_part(program: &NcProgram, t: &Target, frame: &FrameId, tool_frame: &Frame, ctx: &ToolpathContext<'_>) -> PartPose {
    let to_part = ctx.part_in_base.inverse();
    match t {
        Target::Pose { pose, .. } => {
            let base = frame_pose(program, frame, ctx).compose(&Frame::from(pose));
            let f = to_part.compose(&base);
            PartPose { p: f.p, r: f.r, full: true }
        }
        Target::Joints(q) => {
            let f = to_part.compose(&ctx.chain.tool_pose(q, &ctx.tcp));
            PartPose { p: f.p, r: f.r, full: true }
        }
        Target::ToolAxis { position, axis } => {
            // Any frame with z = -axis; the rotation about the axis stays free.
            let z = -(tool_frame.r * axis.into_inner());
            let helper = if z.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            let x = (helper - z * z.dot(&helper)).normalize();
            PartPose { p: tool_frame.transform_point(position), r: Matrix3::from_columns(&[x, z.cross(&x), z]), full: false }
        }
    }
}

/// The frame a motion's target is written in, in the part frame (what [`motions_to_toolpath`]
/// maps the target through): the user / work-object frame of a pose target, the robot base of
/// a joint target, the work offset of a tool-axis target. `None` for an index past the end.
pub fn target_frame_in_part(program: &NcProgram, motion: usize, ctx: &ToolpathContext<'_>) -> Option<Frame> {
    let m = program.motions.get(motion)?;
    let to_part = ctx.part_in_base.inverse();
    Some(match &m.target {
        Target::Pose { .. } => to_part.compose(&frame_pose(program, &m.frame, ctx)),
        Target::Joints(_) => to_part,
        Target::ToolAxis { .. } => {
            let reference = program.motions.first().map_or(FrameId::Base, |m| m.frame.clone());
            tool_axis_frame(program, &m.frame, &reference).unwrap_or_else(|_| Frame::identity())
        }
    })
}

fn vertex(pose: &PartPose, feed: f64, kind: MotionKind, motion: usize, line: usize) -> PathVertex {
    let axis = Unit::new_normalize(-pose.r.column(2).into_owned());
    let tool_x = if pose.full { Some(Unit::new_normalize(pose.r.column(0).into_owned())) } else { None };
    PathVertex { position: pose.p, tool_axis: axis, tool_x, feed, kind, motion, line }
}

/// What the robot can reach and where its base is, for the checks of cutting chords (robot
/// base frame, from the kinematics at zero joint values):
/// - the base is the cylinder about axis 1 with the radius of axis 2's distance from axis 1, from
///   below up to the height of axis 2 (GP225: 325 mm, 650 mm): a tool point there is inside the
///   robot's own base and column;
/// - the reach is bounded by the distance from the circle axis 2 travels about axis 1: at most the
///   sum of the link lengths from axis 2 to the flange plus the tool (the triangle inequality over
///   the chain, so a point beyond it is out of reach for every joint value).
#[derive(Debug, Clone, Copy)]
pub struct RobotEnvelope {
    /// A point of axis 1 [m].
    axis_point: Vector3<f64>,
    /// Direction of axis 1 (unit, pointing up the column).
    axis: Vector3<f64>,
    /// Distance of axis 2 from axis 1 [m].
    shoulder_radius: f64,
    /// Height of axis 2 along axis 1 above `axis_point` [m].
    shoulder_height: f64,
    /// Upper bound of the distance of the TCP from axis 2 [m].
    reach: f64,
}

/// Longest step between the points of a chord the envelope checks [m].
const ENVELOPE_STEP: f64 = 0.02;

impl RobotEnvelope {
    /// The envelope of `chain` with the TCP `tcp` on the flange.
    pub fn new(chain: &Chain, tcp: &Frame) -> Self {
        let f = chain.frames(&Joints::zeros());
        let (o1, a1) = (f.joint[0].p, f.axis[0].normalize());
        let j2 = f.joint[1].p - o1;
        let shoulder_height = j2.dot(&a1);
        let shoulder_radius = (j2 - a1 * shoulder_height).norm();
        let mut reach = (1..5).map(|i| (f.joint[i + 1].p - f.joint[i].p).norm()).sum::<f64>();
        reach += (f.flange.p - f.joint[5].p).norm() + tcp.p.norm();
        // The axis points up the column: the shoulder above the base.
        let (axis, shoulder_height) = if shoulder_height < 0.0 { (-a1, -shoulder_height) } else { (a1, shoulder_height) };
        RobotEnvelope { axis_point: o1, axis, shoulder_radius, shoulder_height, reach }
    }

    /// Distance of `p` (robot base [m]) from the circle axis 2 travels about axis 1 [m].
    fn distance_from_shoulder(&self, p: &Vector3<f64>) -> f64 {
        let d = p - self.axis_point;
        let h = d.dot(&self.axis);
        let rho = (d - self.axis * h).norm();
        (rho - self.shoulder_radius).hypot(h - self.shoulder_height)
    }

    /// What is wrong with the TCP at `p` (robot base [m]), if anything; the reach is checked only
    /// with `check_reach`.
    fn problem(&self, p: &Vector3<f64>, check_reach: bool) -> Option<String> {
        let d = p - self.axis_point;
        let h = d.dot(&self.axis);
        let rho = (d - self.axis * h).norm();
        if rho < self.shoulder_radius && h < self.shoulder_height {
            return Some(format!(
                "passes through the robot base at ({:.1}, {:.1}, {:.1}) mm of the base frame ({:.0} mm from axis 1, below axis 2 at {:.0} mm): expected a path outside the robot",
                p.x * 1e3,
                p.y * 1e3,
                p.z * 1e3,
                rho * 1e3,
                self.shoulder_height * 1e3
            ));
        }
        let from_shoulder = (rho - self.shoulder_radius).hypot(h - self.shoulder_height);
        if check_reach && from_shoulder > self.reach {
            return Some(format!(
                "leaves the robot's reach at ({:.1}, {:.1}, {:.1}) mm of the base frame ({:.0} mm from axis 2, the arm and tool reach at most {:.0} mm): expected a path the robot can reach",
                p.x * 1e3,
                p.y * 1e3,
                p.z * 1e3,
                from_shoulder * 1e3,
                self.reach * 1e3
            ));
        }
        None
    }

    /// What is wrong with the chord from `a` to `b` (robot base [m]): its points every
    /// [`ENVELOPE_STEP`] are checked against the base, and against the reach when the chord
    /// starts within it (a move that *leaves* the reach is a programming error; a path that lies
    /// out of reach as a whole, a table placed too far, is left to the feasibility accounting of
    /// the simulation: unreachable points, N/A, a non-zero exit).
    pub fn chord_problem(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Option<String> {
        let n = ((b - a).norm() / ENVELOPE_STEP).ceil().clamp(1.0, 1e5) as usize;
        let check_reach = self.distance_from_shoulder(a) <= self.reach;
        (0..=n).find_map(|k| self.problem(&a.lerp(b, k as f64 / n as f64), check_reach))
    }
}

/// The joint of `q` outside the robot's limits, as a message, if any.
fn joint_limit_problem(robot: &Robot, q: &Joints) -> Option<String> {
    robot.joints.iter().zip(q.iter()).enumerate().find_map(|(i, (j, &v))| {
        (!(v >= j.limits[0] && v <= j.limits[1])).then(|| {
            format!(
                "joint target: axis {} ({}) at {:.3} deg is outside the robot's limits [{:.1}, {:.1}] deg: expected the axis values within the limits as written (they are not solved again onto another branch)",
                i + 1,
                j.name,
                v.to_degrees(),
                j.limits[0].to_degrees(),
                j.limits[1].to_degrees()
            )
        })
    })
}

/// TCP feed [m/s] of a motion of `length` [m]; `None` = does not cut.
fn cutting_feed(m: &Motion, length: f64) -> Option<f64> {
    if matches!(m.interpolation, Interpolation::Rapid | Interpolation::Joint) {
        return None;
    }
    match m.feed {
        Feed::Tcp(v) if v > 0.0 => Some(v),
        Feed::InverseTime(f) if f > 0.0 => Some(length * f),
        Feed::Duration(t) if t > 0.0 => Some(length / t),
        _ => None,
    }
}

/// The TCP feed [m/s] of every cutting motion (by index) as [`motions_to_toolpath`] gives it,
/// without sampling the path: when every motion that may cut states a TCP speed. `None` when
/// a feed depends on the path length (inverse time, duration): then only the toolpath knows it.
/// The first motion of a program that does not start at a known point (all but G-code) is the
/// approach to the start and does not cut.
pub fn cutting_tcp_feeds(program: &NcProgram) -> Option<Vec<(usize, f64)>> {
    let mut out = Vec::new();
    let skip = usize::from(program.dialect != DialectKind::Gcode);
    for (i, m) in program.motions.iter().enumerate().skip(skip) {
        if matches!(m.interpolation, Interpolation::Rapid | Interpolation::Joint) {
            continue;
        }
        match m.feed {
            Feed::InverseTime(f) if f > 0.0 => return None,
            Feed::Duration(t) if t > 0.0 => return None,
            _ => {}
        }
        if let Some(v) = cutting_feed(m, 0.0) {
            out.push((i, v));
        }
    }
    Some(out)
}

/// Circle through three points: centre, radius, unit normal (right-handed a -> b -> c); `None`
/// when the points are (nearly) collinear.
fn circle_through(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<(Vector3<f64>, f64, Vector3<f64>)> {
    let (u, v) = (b - a, c - a);
    let n = u.cross(&v);
    let nn = n.norm_squared();
    if nn < 1e-24 {
        return None;
    }
    let centre = a + (v.cross(&n) * u.norm_squared() + n.cross(&u) * v.norm_squared()) / (2.0 * nn);
    Some((centre, (a - centre).norm(), n / nn.sqrt()))
}

/// The point at angle fraction `f` of the circular arc from `start` through `via` to `end`
/// (the motion model's reading of a circular motion); `None` for collinear points.
pub(crate) fn arc_point_through(start: &Vector3<f64>, via: &Vector3<f64>, end: &Vector3<f64>, f: f64) -> Option<Vector3<f64>> {
    let (centre, _, normal) = circle_through(start, via, end)?;
    let u = start - centre;
    let angle = |p: &Vector3<f64>| {
        let d = p - centre;
        d.dot(&normal.cross(&u)).atan2(d.dot(&u)).rem_euclid(std::f64::consts::TAU)
    };
    let sweep = angle(end);
    let sweep = if sweep < 1e-12 { std::f64::consts::TAU } else { sweep };
    Some(centre + Rotation3::from_axis_angle(&Unit::new_normalize(normal), sweep * f) * u)
}

/// An error diagnostic at a motion's statement.
fn motion_error(program: &NcProgram, m: &Motion, message: &str) -> Diagnostic {
    match program.files.get(m.statement.file) {
        Some(file) => {
            Diagnostic::at_offset(crate::diagnostics::Severity::Error, &file.name, &file.text, m.statement.start, message)
        }
        None => Diagnostic::error("<program>", m.statement.line, 0, "", message),
    }
}

/// Convert the motions of `program` into a toolpath polyline in the part frame.
pub fn motions_to_toolpath(
    program: &NcProgram,
    ctx: &ToolpathContext<'_>,
    chord_tolerance: f64,
) -> Result<Vec<PathVertex>, Diagnostics> {
    let mut out = Vec::with_capacity(program.motions.len() + 1);
    let mut errors = Vec::new();
    let mut previous: Option<PartPose> = None;
    let reference = program.motions.first().map_or(FrameId::Base, |m| m.frame.clone());
    let envelope = ctx.robot.map(|_| RobotEnvelope::new(ctx.chain, &ctx.tcp));
    if let (DialectKind::Gcode, Some(first)) = (program.dialect, program.motions.first()) {
        let origin = Target::ToolAxis { position: Vector3::zeros(), axis: Vector3::z_axis() };
        let start = target_in_part(program, &origin, &reference, &Frame::identity(), ctx);
        out.push(vertex(&start, 0.0, MotionKind::Rapid, 0, first.statement.line));
        previous = Some(start);
    }
    for (i, m) in program.motions.iter().enumerate() {
        if let (Target::Joints(q), Some(robot)) = (&m.target, ctx.robot)
            && let Some(e) = joint_limit_problem(robot, q)
        {
            errors.push(motion_error(program, m, &e));
        }
        let first_vertex = out.len();
        let tool_frame = match (&m.target, tool_axis_frame(program, &m.frame, &reference)) {
            (Target::ToolAxis { .. }, Err(e)) => {
                errors.push(motion_error(program, m, &e));
                continue;
            }
            (_, f) => f.unwrap_or_else(|_| Frame::identity()),
        };
        let end = target_in_part(program, &m.target, &m.frame, &tool_frame, ctx);
        let line = m.statement.line;
        let Some(start) = previous else {
            out.push(vertex(&end, 0.0, MotionKind::Rapid, i, line));
            previous = Some(end);
            continue;
        };
        match &m.interpolation {
            Interpolation::Circular { via } => {
                let mid = target_in_part(program, via, &m.frame, &tool_frame, ctx);
                let Some((centre, radius, normal)) = circle_through(&start.p, &mid.p, &end.p) else {
                    errors.push(motion_error(
                        program,
                        m,
                        "circular motion through three collinear points: expected a via point off the line from start to end",
                    ));
                    continue;
                };
                let angle_to = |p: &Vector3<f64>| {
                    let (x, y) = ((start.p - centre).normalize(), normal.cross(&(start.p - centre)).normalize());
                    let d = p - centre;
                    d.dot(&y).atan2(d.dot(&x)).rem_euclid(std::f64::consts::TAU)
                };
                let sweep = angle_to(&end.p);
                let sweep = if sweep < 1e-12 { std::f64::consts::TAU } else { sweep };
                let length = radius * sweep;
                let feed = cutting_feed(m, length);
                let max_step = 2.0 * (1.0 - (chord_tolerance / radius).min(1.0)).acos();
                let n = ((sweep / max_step.max(1e-6)).ceil() as usize).clamp(1, 100_000);
                let (qa, qb) = (rotation(&start.r), rotation(&end.r));
                for k in 1..=n {
                    let t = k as f64 / n as f64;
                    let pose = if k == n {
                        end
                    } else {
                        let rot = Rotation3::from_axis_angle(&Unit::new_normalize(normal), sweep * t);
                        let p = centre + rot * (start.p - centre);
                        let r = qa.slerp(&qb, t).to_rotation_matrix().into_inner();
                        PartPose { p, r, full: start.full && end.full }
                    };
                    out.push(vertex(
                        &pose,
                        feed.unwrap_or(0.0),
                        if feed.is_some() { MotionKind::Feed } else { MotionKind::Rapid },
                        i,
                        line,
                    ));
                }
            }
            Interpolation::Helical { centre, axis, sweep } => {
                // The centre and axis are in the motion's frame, mapped like its targets.
                let to = match &m.target {
                    Target::ToolAxis { .. } => tool_frame,
                    _ => ctx.part_in_base.inverse().compose(&frame_pose(program, &m.frame, ctx)),
                };
                let (c, a) = (to.transform_point(centre), to.r * axis.into_inner());
                let radial = |p: &Vector3<f64>| {
                    let d = p - c;
                    d - a * d.dot(&a)
                };
                let (us, ue) = (radial(&start.p), radial(&end.p));
                let (rs, re) = (us.norm(), ue.norm());
                let (hs, he) = ((start.p - c).dot(&a), (end.p - c).dot(&a));
                if !(rs > 1e-12 && re > 1e-12 && sweep.is_finite()) {
                    errors.push(motion_error(
                        program,
                        m,
                        "helical motion starting or ending on its axis: expected a non-zero radius",
                    ));
                    continue;
                }
                let length = (0.5 * (rs + re) * sweep).hypot(he - hs);
                let feed = cutting_feed(m, length);
                let max_step = 2.0 * (1.0 - (chord_tolerance / rs.max(re)).min(1.0)).acos();
                let n = ((sweep.abs() / max_step.max(1e-6)).ceil() as usize).clamp(1, 100_000);
                let (qa, qb) = (rotation(&start.r), rotation(&end.r));
                let u = us / rs;
                let unit_axis = Unit::new_normalize(a);
                for k in 1..=n {
                    let t = k as f64 / n as f64;
                    let pose = if k == n {
                        end
                    } else {
                        let rot = Rotation3::from_axis_angle(&unit_axis, sweep * t);
                        let p = c + a * (hs + (he - hs) * t) + rot * (u * (rs + (re - rs) * t));
                        let r = qa.slerp(&qb, t).to_rotation_matrix().into_inner();
                        PartPose { p, r, full: start.full && end.full }
                    };
                    let kind = if feed.is_some() { MotionKind::Feed } else { MotionKind::Rapid };
                    out.push(vertex(&pose, feed.unwrap_or(0.0), kind, i, line));
                }
            }
            _ => {
                let feed = cutting_feed(m, (end.p - start.p).norm());
                out.push(vertex(
                    &end,
                    feed.unwrap_or(0.0),
                    if feed.is_some() { MotionKind::Feed } else { MotionKind::Rapid },
                    i,
                    line,
                ));
            }
        }
        previous = Some(end);
        // The chords of a cutting motion: inside the reach, outside the base.
        if let Some(envelope) = envelope.as_ref().filter(|_| out.get(first_vertex).is_some_and(|v| v.kind == MotionKind::Feed)) {
            let base = |k: usize| ctx.part_in_base.transform_point(&out[k].position);
            let mut a = if first_vertex > 0 { base(first_vertex - 1) } else { base(first_vertex) };
            for k in first_vertex..out.len() {
                let b = base(k);
                if let Some(e) = envelope.chord_problem(&a, &b) {
                    errors.push(motion_error(program, m, &format!("cutting move {e}")));
                    break;
                }
                a = b;
            }
        }
    }
    if errors.is_empty() { Ok(out) } else { Err(Diagnostics(errors)) }
}

fn rotation(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::nc::{DialectKind, FrameDefinition, SourceFile, SourceSpan};
    use nalgebra::{Isometry3, Translation3};
    use robomach::robot::{Joints, Robot};

    fn span(line: usize) -> SourceSpan {
        SourceSpan { file: 0, start: 0, end: 1, line }
    }

    fn motion(interpolation: Interpolation, target: Target, frame: FrameId, feed: Feed) -> Motion {
        Motion { interpolation, target, feed, frame, tool: None, statement: span(1), feed_span: None, target_span: None }
    }

    fn program(motions: Vec<Motion>, frames: Vec<FrameDefinition>) -> NcProgram {
        NcProgram {
            dialect: DialectKind::Inform,
            files: vec![SourceFile { name: "p".into(), path: None, text: "x".into() }],
            motions,
            frames,
            warnings: vec![],
            encoding: Default::default(),
        }
    }

    #[test]
    fn joints_user_frames_and_base_targets_land_in_the_part_frame() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let part = Frame::from(&Isometry3::from_parts(
            Translation3::new(2.0, 0.1, 0.7),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
        ));
        let ctx = ToolpathContext { robot: Some(&robot), chain: &chain, tcp, part_in_base: part };
        let q = Joints::from_fn(|i, _| [0.1f64, 0.5, 0.0, 0.2, -1.0, 0.3][i]);
        let tool_base = chain.tool_pose(&q, &tcp);
        let uf = Isometry3::translation(1.5, 0.0, 0.5);
        let local = Isometry3::translation(0.1, 0.2, 0.0) * UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
        let p = program(
            vec![
                motion(Interpolation::Joint, Target::Joints(q), FrameId::Base, Feed::JointFraction(0.2)),
                motion(
                    Interpolation::Linear,
                    Target::Pose { pose: local, configuration: None },
                    FrameId::Number(1),
                    Feed::Tcp(0.02),
                ),
                motion(
                    Interpolation::Linear,
                    Target::Pose { pose: local, configuration: None },
                    FrameId::Number(2),
                    Feed::Tcp(0.02),
                ),
            ],
            vec![FrameDefinition { id: FrameId::Number(1), pose: uf, span: span(1) }],
        );
        let v = motions_to_toolpath(&p, &ctx, 1e-5).unwrap();
        assert_eq!(v.len(), 3);
        assert!((part.transform_point(&v[0].position) - tool_base.p).norm() < 1e-12);
        assert_eq!(v[0].kind, MotionKind::Rapid);
        // frame 1 is defined in the program, frame 2 only named: it is the job's part frame
        let expected1 = part.inverse().transform_point(&(uf * nalgebra::Point3::new(0.1, 0.2, 0.0)).coords);
        assert!((v[1].position - expected1).norm() < 1e-12);
        assert!((v[2].position - Vector3::new(0.1, 0.2, 0.0)).norm() < 1e-12);
        assert!((v[2].tool_axis.into_inner() - Vector3::z()).norm() < 1e-12, "tool z down = axis up");
        assert_eq!(v[2].kind, MotionKind::Feed);
        assert!((v[2].feed - 0.02).abs() < 1e-15);
        assert!(v[2].tool_x.is_some());
    }

    #[test]
    fn circular_motion_is_linearized_on_the_circle() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let ctx = ToolpathContext { robot: None, chain: &chain, tcp: Frame::identity(), part_in_base: Frame::identity() };
        let at = |x: f64, y: f64| Target::ToolAxis { position: Vector3::new(x, y, 0.0), axis: Vector3::z_axis() };
        let r = 0.05;
        let s2 = std::f64::consts::FRAC_1_SQRT_2;
        let p = program(
            vec![
                motion(Interpolation::Rapid, at(r, 0.0), FrameId::Base, Feed::Maximum),
                motion(Interpolation::Circular { via: Box::new(at(r * s2, r * s2)) }, at(0.0, r), FrameId::Base, Feed::Tcp(0.01)),
            ],
            vec![],
        );
        let tol = 1e-6;
        let v = motions_to_toolpath(&p, &ctx, tol).unwrap();
        assert!(v.len() > 10);
        for w in v.windows(2) {
            assert!((w[1].position.norm() - r).abs() < 1e-12, "on the circle");
            let mid = (w[0].position + w[1].position) / 2.0;
            assert!(r - mid.norm() <= tol * 1.0001, "sagitta within tolerance");
        }
        assert!((v.last().unwrap().position - Vector3::new(0.0, r, 0.0)).norm() < 1e-15);
        assert!(v[1].tool_x.is_none());
    }

    #[test]
    fn helical_motion_is_linearized_on_the_helix() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let ctx = ToolpathContext { robot: None, chain: &chain, tcp: Frame::identity(), part_in_base: Frame::identity() };
        let at = |x: f64, y: f64, z: f64| Target::ToolAxis { position: Vector3::new(x, y, z), axis: Vector3::z_axis() };
        let r = 0.01;
        // One and a half clockwise turns are not allowed (|sweep| <= 2 pi): a full clockwise turn
        // down by 2 mm about the z axis, then a half turn counter-clockwise about -z (= clockwise).
        let tau = std::f64::consts::TAU;
        let p = program(
            vec![
                motion(Interpolation::Rapid, at(r, 0.0, 0.0), FrameId::Base, Feed::Maximum),
                motion(
                    Interpolation::Helical { centre: Vector3::zeros(), axis: Vector3::z_axis(), sweep: -tau },
                    at(r, 0.0, -0.002),
                    FrameId::Base,
                    Feed::Tcp(0.01),
                ),
                motion(
                    Interpolation::Helical {
                        centre: Vector3::new(0.0, 0.0, 5.0),
                        axis: -Vector3::z_axis(),
                        sweep: std::f64::consts::PI,
                    },
                    at(-r, 0.0, -0.002),
                    FrameId::Base,
                    Feed::InverseTime(2.0),
                ),
            ],
            vec![],
        );
        let tol = 1e-6;
        let v = motions_to_toolpath(&p, &ctx, tol).unwrap();
        let first: Vec<_> = v.iter().filter(|x| x.motion == 1).collect();
        assert!(first.len() > 50);
        let mut last_angle = 0.0;
        for (k, x) in first.iter().enumerate() {
            let q = x.position;
            assert!((q.xy().norm() - r).abs() < 1e-12, "on the cylinder");
            // clockwise: the unwrapped angle decreases, z is linear in it
            let mut angle = q.y.atan2(q.x);
            if angle > 1e-9 || k == first.len() - 1 {
                angle -= tau;
            }
            assert!(angle <= last_angle + 1e-12);
            assert!((q.z - 0.002 * angle / tau).abs() < 1e-12, "{q}");
            last_angle = angle;
        }
        assert_eq!(first.last().unwrap().position, Vector3::new(r, 0.0, -0.002));
        assert!((first[0].feed - 0.01).abs() < 1e-15);
        let second: Vec<_> = v.iter().filter(|x| x.motion == 2).collect();
        assert!(second.iter().all(|x| x.position.y <= 1e-15 && (x.position.z + 0.002).abs() < 1e-15));
        // Inverse time 2/s over a half circle of radius r.
        assert!((second[0].feed - 2.0 * r * std::f64::consts::PI).abs() < 1e-12);
    }

    fn gcode(text: &str) -> NcProgram {
        use crate::nc::NcDialect;
        let files = vec![SourceFile { name: "p.nc".into(), path: None, text: text.into() }];
        crate::nc::gcode_program::Gcode.parse(files, &crate::nc::NcOptions::default()).unwrap()
    }

    #[test]
    fn gcode_starts_at_the_work_origin_and_maps_work_offsets() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let ctx = ToolpathContext { robot: None, chain: &chain, tcp: Frame::identity(), part_in_base: Frame::identity() };
        // G54 and G55 both defined: a G55 target is moved by G55 - G54 into the G54 (part) frame.
        let p = gcode(
            "G21 G90 G94\nG10 L2 P1 X100 Y0 Z0\nG10 L2 P2 X130 Y-20 Z5\nG54 G0 X10 Y10 Z5\nG55 G1 X1 Y2 Z3 F600\nG2 X3 Y4 I2 J0\n",
        );
        let v = motions_to_toolpath(&p, &ctx, 1e-5).unwrap();
        assert_eq!(
            (v[0].position, v[0].motion, v[0].line, v[0].kind),
            (Vector3::zeros(), 0, 4, MotionKind::Rapid),
            "start at the origin"
        );
        assert!((v[0].tool_axis.into_inner() - Vector3::z()).norm() < 1e-15);
        assert!((v[1].position - Vector3::new(0.010, 0.010, 0.005)).norm() < 1e-15);
        let shift = Vector3::new(0.030, -0.020, 0.005);
        assert!((v[2].position - (Vector3::new(0.001, 0.002, 0.003) + shift)).norm() < 1e-15);
        assert!((v[2].feed - 0.01).abs() < 1e-15 && v[2].kind == MotionKind::Feed);
        // The arc (centre X3 Y2 in G55, radius 2) is on its circle after the shift too.
        let centre = Vector3::new(0.003, 0.002, 0.003) + shift;
        let arc: Vec<_> = v.iter().filter(|x| x.motion == 2).collect();
        assert!(arc.len() > 5);
        assert!(arc.iter().all(|x| ((x.position - centre).xy().norm() - 0.002).abs() < 1e-12));
        assert!((arc.last().unwrap().position - (Vector3::new(0.003, 0.004, 0.003) + shift)).norm() < 1e-15);
        // Offsets only named are the part frame; one defined and one not is an error at the motion.
        let p = gcode("G21 G90\nG54 G0 X10\nG55 G0 X20\n");
        let v = motions_to_toolpath(&p, &ctx, 1e-5).unwrap();
        assert!((v[2].position - Vector3::new(0.020, 0.0, 0.0)).norm() < 1e-15);
        let p = gcode("G21 G90\nG10 L2 P2 X5 Y0 Z0\nG54 G0 X10\nG55 G0 X20\n");
        let e = motions_to_toolpath(&p, &ctx, 1e-5).unwrap_err().to_string();
        assert!(e.contains("p.nc:4:") && e.contains("work offset G55") && e.contains("G54"), "{e}");
    }
}
