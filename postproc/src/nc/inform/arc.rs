//! Arc geometry of MOVC runs: the circle through three points, the sweep of a segment and the pose
//! at a fraction of an arc (used by the reader for `via` points and by the writer for splits).

use nalgebra::{Isometry3, Rotation3, Translation3, Unit, Vector3};

/// A circle: centre, radius and unit normal (the sense of travel is right-handed about it).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Circle {
    pub c: Vector3<f64>,
    pub r: f64,
    pub n: Unit<Vector3<f64>>,
}

/// Circle through `a`, `b`, `c` in this order; `None` when (nearly) collinear.
fn circle3(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Circle> {
    let (u, v) = (b - a, c - a);
    let w = u.cross(&v);
    let ww = w.norm_squared();
    let scale = u.norm_squared().max(v.norm_squared());
    if !ww.is_finite() || ww <= 1e-18 * scale * scale || scale < 1e-18 {
        return None;
    }
    let centre = a + (v.cross(&w) * u.norm_squared() + w.cross(&u) * v.norm_squared()) / (2.0 * ww);
    Some(Circle { c: centre, r: (a - centre).norm(), n: Unit::new_normalize(w) })
}

/// Angle from `from` to `to` about the circle's normal, in (0, 2 pi].
fn ccw_angle(circle: &Circle, from: &Vector3<f64>, to: &Vector3<f64>) -> f64 {
    let x = from - circle.c;
    let y = circle.n.cross(&x);
    let d = to - circle.c;
    let a = d.dot(&y).atan2(d.dot(&x)).rem_euclid(std::f64::consts::TAU);
    if a < 1e-12 { std::f64::consts::TAU } else { a }
}

/// The circle and sweep of the MOVC segment ending at run point `j` (j >= 1; module doc).
pub(crate) fn arc_segment(pts: &[Isometry3<f64>], j: usize) -> Option<(Circle, f64)> {
    let (i0, i1, i2) = if j + 1 < pts.len() { (j - 1, j, j + 1) } else { (j.checked_sub(2)?, j - 1, j) };
    let p = |i: usize| pts.get(i).map(|x| x.translation.vector);
    let circle = circle3(&p(i0)?, &p(i1)?, &p(i2)?)?;
    let sweep = ccw_angle(&circle, &p(j - 1)?, &p(j)?);
    Some((circle, sweep))
}

/// The pose at fraction `f` of the arc from `a` (sweep about the circle), orientation slerped.
pub(crate) fn arc_pose(circle: &Circle, sweep: f64, a: &Isometry3<f64>, b: &Isometry3<f64>, f: f64) -> Isometry3<f64> {
    let rot = Rotation3::from_axis_angle(&circle.n, sweep * f);
    let p = circle.c + rot * (a.translation.vector - circle.c);
    let q = a.rotation.try_slerp(&b.rotation, f, 1e-9).unwrap_or(b.rotation);
    Isometry3::from_parts(Translation3::from(p), q)
}
