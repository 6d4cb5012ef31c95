//! G-code reader: the motions and work offsets of the NC-mode interpreter (`interpret_nc`)
//! become the common motion model ([`Motion`], [`FrameDefinition`]).

use super::interpret::{self, Motion as GMotion, NcFrame, NcMotion, NcSink, Plane};
use crate::nc::{FrameDefinition, FrameId, Interpolation, Motion, SourceSpan, Target};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

#[derive(Default)]
pub(super) struct ParseSink {
    pub(super) motions: Vec<Motion>,
    pub(super) frames: Vec<FrameDefinition>,
}

impl NcSink for ParseSink {
    fn motion(&mut self, m: &NcMotion) {
        self.motions.push(to_motion(m));
    }

    fn frame(&mut self, f: &NcFrame) {
        self.frames.push(FrameDefinition {
            id: FrameId::Number(f.number),
            pose: Isometry3::from_parts(Translation3::from(f.offset), UnitQuaternion::identity()),
            span: SourceSpan { file: f.file, start: f.line_start, end: f.line_end, line: f.line_no },
        });
    }
}

pub(super) fn unit_axis(v: &Vector3<f64>) -> Unit<Vector3<f64>> {
    Unit::try_new(*v, 1e-12).unwrap_or(Vector3::z_axis())
}

/// Centre of a G-code arc in 3D (normal coordinate of the start).
pub(super) fn arc_centre(a: &interpret::Arc) -> Vector3<f64> {
    let (pa, pb, pn) = a.plane.axes();
    let mut c = Vector3::zeros();
    c[pa] = a.centre.0;
    c[pb] = a.centre.1;
    c[pn] = a.start[pn];
    c
}

/// Point of an arc at parameter `t` (angle fraction; radius and normal linear in it).
pub(super) fn arc_point(a: &interpret::Arc, t: f64) -> Vector3<f64> {
    let (pa, pb, pn) = a.plane.axes();
    let angle = a.angle_start + a.sweep * t;
    let r = a.radius_start + (a.radius_end - a.radius_start) * t;
    let mut p = Vector3::zeros();
    p[pa] = a.centre.0 + r * angle.cos();
    p[pb] = a.centre.1 + r * angle.sin();
    p[pn] = a.start[pn] + (a.end[pn] - a.start[pn]) * t;
    p
}

pub(super) fn plane_normal(plane: Plane) -> Vector3<f64> {
    let mut n = Vector3::zeros();
    n[plane.axes().2] = 1.0;
    n
}

pub(super) fn is_full_circle(a: &interpret::Arc) -> bool {
    a.sweep.abs() >= std::f64::consts::TAU - 1e-9
}

fn to_motion(m: &NcMotion) -> Motion {
    let axis = unit_axis(&m.axis_end);
    let interpolation = match (m.kind, &m.arc) {
        (GMotion::Rapid, _) => Interpolation::Rapid,
        (GMotion::Arc { .. }, Some(a)) => {
            let (_, _, pn) = a.plane.axes();
            if is_full_circle(a) || (a.end[pn] - a.start[pn]).abs() > 1e-12 {
                Interpolation::Helical { centre: arc_centre(a), axis: unit_axis(&plane_normal(a.plane)), sweep: a.sweep }
            } else {
                Interpolation::Circular { via: Box::new(Target::ToolAxis { position: arc_point(a, 0.5), axis }) }
            }
        }
        _ => Interpolation::Linear,
    };
    let feed_span = match m.kind {
        GMotion::Rapid => None,
        _ => m.f_in_force.map(|f| SourceSpan { file: f.file, start: f.start, end: f.end, line: f.line_no }),
    };
    let target_span = m.target_range.map(|(start, end)| SourceSpan { file: m.file, start, end, line: m.line_no });
    Motion {
        interpolation,
        target: Target::ToolAxis { position: m.end, axis },
        feed: m.feed,
        frame: FrameId::Number(m.frame),
        tool: m.tool.map(FrameId::Number),
        statement: SourceSpan { file: m.file, start: m.line_start, end: m.line_end, line: m.line_no },
        feed_span,
        target_span,
    }
}
