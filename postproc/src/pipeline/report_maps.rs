//! The report's stiffness maps (Eq. 15, `docs/model.md` section 6.1): on a grid around the
//! workpiece footprints of the plans, at up to three heights spanning the cutting points. The
//! HTML report ([`crate::outputs::html_report`]) draws them.

use crate::inputs::job::Job;
use crate::pipeline::optimize::Optimization;
use crate::pipeline::simulate::Simulation;
use robomach::cell::Cell;
use robomach::deviation::PointDeviation;
use robomach::stiffness_map::{MapGrid, MapModel, MapSettings, MapStatus, stiffness_map};

/// A footprint outline [m] with the plan it belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    /// Plan name.
    pub plan: String,
    /// Closed outline (x, y) [m].
    pub outline: Vec<[f64; 2]>,
}

/// One z-slice of the stiffness maps (Eq. 15).
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessSlice {
    /// Height in the table frame [m].
    pub z: f64,
    /// K_x, K_y, K_z (Eq. 15) and the principal (minimum eigen-) stiffness [N/m], row-major
    /// (row = y index, column = x index); NaN where no pose.
    pub k: [Vec<f64>; 4],
    /// Per Eq. 15 component, the cells whose value exceeds the largest principal stiffness
    /// (deflection along that axis near 0: no stiffness of the arm,
    /// [`robomach::stiffness_map::MapPoint::eq15_inflated`]).
    pub inflated: [Vec<bool>; 3],
}

/// Stiffness maps on a grid in the table frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessMaps {
    /// Grid x values [m] (table frame).
    pub x: Vec<f64>,
    /// Grid y values [m].
    pub y: Vec<f64>,
    /// Slices, bottom first.
    pub slices: Vec<StiffnessSlice>,
    /// Workpiece footprints in the table frame, one per plan.
    pub footprints: Vec<Footprint>,
    /// How the maps were computed (load, tool axis).
    pub note: String,
    /// Rotation about the tool axis the maps were computed with [rad] (shown in their titles).
    pub tool_spin: f64,
}

/// Grid cells along the longer side of the report's stiffness maps.
const MAP_CELLS: f64 = 24.0;
/// Margin of the stiffness-map box around the footprints [m].
const MAP_MARGIN: f64 = 0.15;
/// Least height between map slices [m].
const MIN_SLICE_GAP: f64 = 0.02;
/// Convex hull of points (Andrew's monotone chain), counter-clockwise, without repeated ends.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.iter().copied().filter(|q| q[0].is_finite() && q[1].is_finite()).collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// The same footprint in the table frame, and the cutting points' z range there [m].
fn footprint_table(points: &[PointDeviation], cell: &Cell) -> (Vec<[f64; 2]>, Option<(f64, f64)>) {
    let inv = cell.table.frame().inverse();
    let mut z: Option<(f64, f64)> = None;
    let mut pts = Vec::new();
    for p in points.iter().filter(|p| p.cutting) {
        let t = inv.transform_point(&p.position_base);
        if t.iter().all(|v| v.is_finite()) {
            pts.push([t.x, t.y]);
            z = Some(z.map_or((t.z, t.z), |(a, b)| (a.min(t.z), b.max(t.z))));
        }
    }
    (convex_hull(&pts), z)
}

/// Eq. 15 stiffness maps around the footprints of `plans` (table frame), at up to three heights
/// spanning the cutting points (bottom, middle, top); the tool spin of the first plan's cell.
pub fn report_stiffness_maps(job: &Job, plans: &[(&str, &[PointDeviation], Cell)]) -> Option<StiffnessMaps> {
    let (_, _, cell0) = plans.first()?;
    let mut footprints = Vec::new();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (name, points, cell) in plans {
        let (outline, z) = footprint_table(points, cell);
        for q in &outline {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        if let Some((a, b)) = z {
            lo[2] = lo[2].min(a);
            hi[2] = hi[2].max(b);
        }
        footprints.push(Footprint { plan: name.to_string(), outline });
    }
    if !(lo.iter().chain(&hi).all(|v| v.is_finite())) {
        return None;
    }
    let side = (hi[0] - lo[0]).max(hi[1] - lo[1]) + 2.0 * MAP_MARGIN;
    // Spacing: a round number of millimetres giving about MAP_CELLS cells along the longer side.
    let spacing = ((side / MAP_CELLS) * 1e3).ceil().max(1.0) * 1e-3;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let half = |k: usize| ((hi[k] - lo[k]) / 2.0 + MAP_MARGIN).max(spacing);
    // One slice for thin parts, else bottom, middle and top.
    let heights: Vec<f64> =
        if hi[2] - lo[2] < MIN_SLICE_GAP * 2.0 { vec![(lo[2] + hi[2]) / 2.0] } else { vec![lo[2], (lo[2] + hi[2]) / 2.0, hi[2]] };
    let model = MapModel::new(&job.robot, cell0).ok()?;
    let settings =
        MapSettings { force: robomach::joint_compliance::EQ15_FORCE, limit_margin: job.path.limit_margin, home: job.path.home };
    let mut slices = Vec::new();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for z in heights {
        let grid = MapGrid {
            min: nalgebra::Vector3::new(centre[0] - half(0), centre[1] - half(1), z),
            max: nalgebra::Vector3::new(centre[0] + half(0), centre[1] + half(1), z),
            spacing,
        };
        grid.validate().ok()?;
        let [nx, ny, _] = grid.counts();
        xs = (0..nx).map(|i| grid.min.x + i as f64 * spacing).collect();
        ys = (0..ny).map(|j| grid.min.y + j as f64 * spacing).collect();
        let points = stiffness_map(&model, &grid, &settings, &|_, _| {});
        let k = std::array::from_fn(|c| {
            points
                .iter()
                .map(|p| match p.status {
                    MapStatus::Ok if c < 3 => p.stiffness[c],
                    MapStatus::Ok => p.principal_stiffness.x,
                    _ => f64::NAN,
                })
                .collect()
        });
        let inflated = std::array::from_fn(|c| points.iter().map(|p| p.eq15_inflated(c)).collect());
        slices.push(StiffnessSlice { z, k, inflated });
    }
    Some(StiffnessMaps {
        tool_spin: cell0.tool_spin,
        x: xs,
        y: ys,
        slices,
        footprints,
        note: format!(
            "Eq. 15: K_i = |F_i / d_i| for F = (-100, -100, 100) N, tool along -z of the robot base, tool spin {:.1} deg; {:.0} mm grid in the table frame, at the heights of the cutting points (one slice for parts under 40 mm high). Crossed-out cells: K_i above the largest principal stiffness, i.e. d_i near 0 under the combined load, not a stiff arm. The principal (minimum eigen-) stiffness is the stiffness of the weakest direction.",
            cell0.tool_spin.to_degrees(),
            spacing * 1e3
        ),
    })
}

/// The maps of a simulation's report (the job's cell, the points as programmed).
pub fn simulation_maps(job: &Job, sim: &Simulation) -> Option<StiffnessMaps> {
    report_stiffness_maps(job, &[("as programmed", &sim.points, job.cell)])
}

/// The maps of an optimization's report: the footprints of the initial, published (if any) and
/// robomach plans; the tool spin of the initial plan.
pub fn optimization_maps(job: &Job, o: &Optimization) -> Option<StiffnessMaps> {
    let named: Vec<(&str, &[PointDeviation], Cell)> =
        o.plans().iter().map(|p| (p.name.as_str(), p.simulation.points.as_slice(), p.cell)).collect();
    report_stiffness_maps(job, &named)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_points() {
        let mut pts = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5], [0.2, 0.7], [1.0, 0.5]];
        pts.extend([[0.0, 0.0], [f64::NAN, 3.0]]);
        let h = convex_hull(&pts);
        assert_eq!(h, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        // Counter-clockwise: positive shoelace area equal to 1.
        let area: f64 =
            (0..h.len()).map(|i| h[i][0] * h[(i + 1) % h.len()][1] - h[(i + 1) % h.len()][0] * h[i][1]).sum::<f64>() / 2.0;
        assert!((area - 1.0).abs() < 1e-12);
        // Points on a circle are all on the hull.
        let c: Vec<[f64; 2]> =
            (0..12).map(|k| (k as f64 * std::f64::consts::TAU / 12.0).sin_cos()).map(|(s, c)| [c, s]).collect();
        assert_eq!(convex_hull(&c).len(), 12);
        assert_eq!(convex_hull(&[[1.0, 2.0]]).len(), 1);
    }
}
