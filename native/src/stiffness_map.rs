//! Stiffness maps (`docs/model.md` section 6.1, Eq. 15): static analyses on a grid of tool
//! positions in a box above the rotary table, tool axis along robot z (tool pointing down), load
//! `F = (-100, -100, +100) N` in the robot base; per point `K_x = |F_x / dX|` etc. in N/m with
//! the exact deformed pose `FK(q + dtheta)`.
//!
//! The plain map ignores the redundancy (rotation about the tool axis fixed by the cell's
//! `tool_spin`); [`best_over_spin`] also searches that rotation for the stiffest posture.
//! Points are independent: the map is computed in parallel (rayon), allocation-free per point.
//!
//! Eq. 15 divides by the deflection along one axis under the combined load: where that component
//! `d_i` is near zero (the coupled compliance turns the deflection away from axis i) `K_i`
//! explodes although the arm is not stiff there. Every point therefore also carries the
//! principal stiffness: the smallest eigenvalue of the translational Cartesian stiffness
//! (`(J_v K^-1 J_v^T)^-1`, Eq. 10-11), the stiffness of the weakest direction, and flags each
//! `K_i` that exceeds the *largest* eigen-stiffness. For a load along axis i alone,
//! `K_i = 1 / C_ii <= lambda_max` (Rayleigh quotient), so a larger `K_i` is no stiffness the
//! arm has in any direction: it comes from `d_i ~ 0` under the combined load ([`MapPoint::eq15_inflated`]).

use crate::cell::Cell;
use crate::inverse_kinematics::{IkNearest, IkSolver};
use crate::joint_compliance::{compliance_map, joint_deflection};
use crate::robot::{Frame, Joints, Robot, RobotError};
use nalgebra::{Matrix3, Matrix6, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The grid: an axis-aligned box in the table frame `wb` (Eq. 1) and its spacing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapGrid {
    /// Lower corner in the table frame [m].
    pub min: Vector3<f64>,
    /// Upper corner in the table frame [m].
    pub max: Vector3<f64>,
    /// Grid spacing [m] (default 0.1).
    pub spacing: f64,
}

impl MapGrid {
    /// Number of grid lines along each axis (inclusive of both ends).
    pub fn counts(&self) -> [usize; 3] {
        std::array::from_fn(|i| {
            let span = (self.max[i] - self.min[i]).max(0.0);
            (span / self.spacing + 1e-9).floor() as usize + 1
        })
    }
    /// Total number of points.
    pub fn len(&self) -> usize {
        self.counts().iter().product()
    }
    /// Whether the grid has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Point `index` in the table frame, x fastest, then y, then z.
    pub fn point(&self, index: usize) -> Vector3<f64> {
        let [nx, ny, _] = self.counts();
        let (i, j, k) = (index % nx, (index / nx) % ny, index / (nx * ny));
        self.min + Vector3::new(i as f64, j as f64, k as f64) * self.spacing
    }
    /// Check the values are usable.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(format!("grid spacing must be > 0 m, got {}", self.spacing));
        }
        for i in 0..3 {
            if !(self.min[i].is_finite() && self.max[i].is_finite() && self.min[i] <= self.max[i]) {
                return Err(format!("grid box axis {i}: need finite min <= max, got {} .. {}", self.min[i], self.max[i]));
            }
        }
        let n = self.counts().iter().try_fold(1usize, |a, &b| a.checked_mul(b));
        match n {
            Some(n) if n <= 100_000_000 => Ok(()),
            _ => Err("grid has more than 100 million points: use a coarser spacing or a smaller box".into()),
        }
    }
}

/// Status of a map point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MapStatus {
    /// Stiffness computed.
    Ok,
    /// IK solutions exist, none inside the limits (margin included).
    OutOfLimits,
    /// No IK solution.
    Unreachable,
}

/// One map point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapPoint {
    /// Tool tip in the table frame [m].
    pub position_table: Vector3<f64>,
    /// Tool tip in the robot base [m].
    pub position_base: Vector3<f64>,
    /// Status.
    pub status: MapStatus,
    /// Joint values [rad] (NaN unless Ok).
    pub q: Joints,
    /// Eq. 15 stiffnesses `K_x, K_y, K_z` [N/m] (NaN unless Ok).
    pub stiffness: Vector3<f64>,
    /// Principal stiffnesses (eigenvalues of the translational Cartesian stiffness), ascending
    /// [N/m] (NaN unless Ok); `[0]` is the stiffness of the weakest direction.
    pub principal_stiffness: Vector3<f64>,
    /// Rotation about the tool axis used [rad].
    pub spin: f64,
}

impl MapPoint {
    /// Whether Eq. 15's `K_i` (i = 0, 1, 2 for x, y, z) exceeds the largest principal stiffness:
    /// the deflection along axis i is near zero under the combined load, so the value is no
    /// stiffness of the arm (module doc). False unless Ok.
    pub fn eq15_inflated(&self, axis: usize) -> bool {
        self.status == MapStatus::Ok && self.stiffness[axis] > self.principal_stiffness[2]
    }
    /// Whether any of the three Eq. 15 values is inflated.
    pub fn any_eq15_inflated(&self) -> bool {
        (0..3).any(|i| self.eq15_inflated(i))
    }
}

/// Settings of a map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapSettings {
    /// Load in the robot base [N] (Eq. 15: (-100, -100, 100)).
    pub force: Vector3<f64>,
    /// Margin inside the joint limits [rad].
    pub limit_margin: f64,
    /// Reference posture: among the IK solutions the one nearest it is used [rad].
    pub home: Joints,
}

/// The immutable part of a map computation.
#[derive(Debug, Clone)]
pub struct MapModel {
    ik: IkSolver,
    stiffness: Joints,
    tcp: Frame,
    tcp_inverse: Frame,
    table: Frame,
    spin: f64,
}

impl MapModel {
    /// Build for a robot in a cell (the table frame and TCP come from the cell).
    pub fn new(robot: &Robot, cell: &Cell) -> Result<Self, RobotError> {
        let tcp = cell.tcp_frame();
        Ok(MapModel {
            ik: IkSolver::new(robot)?,
            stiffness: robot.stiffness(),
            tcp,
            tcp_inverse: tcp.inverse(),
            table: cell.table.frame(),
            spin: cell.tool_spin,
        })
    }

    /// Tool frame pointing down (tool z = -base z) at `p_base`, rotated by `spin` about the axis
    /// from base x.
    fn tool_down(p_base: &Vector3<f64>, spin: f64) -> Frame {
        let (s, c) = spin.sin_cos();
        let z = Vector3::new(0.0, 0.0, -1.0);
        // spin about the tool z (= -base z): x = Rz_tool(spin) * base x
        let x = Vector3::new(c, -s, 0.0);
        Frame { r: Matrix3::from_columns(&[x, z.cross(&x), z]), p: *p_base }
    }

    /// Eq. 15 at one tool position (base frame) and spin.
    fn analyse(&self, p_base: &Vector3<f64>, spin: f64, settings: &MapSettings) -> Analysis {
        let nan3 = Vector3::repeat(f64::NAN);
        let flange = Self::tool_down(p_base, spin).compose(&self.tcp_inverse);
        let sol = match self.ik.nearest_solution(&flange, &settings.home, settings.limit_margin) {
            IkNearest::Found(sol) => sol,
            other => {
                let status = if other == IkNearest::OutOfLimits { MapStatus::OutOfLimits } else { MapStatus::Unreachable };
                return (status, Joints::repeat(f64::NAN), nan3, nan3);
            }
        };
        let mut jac = Matrix6::zeros();
        let pose = self.ik.chain().tool_jacobian(&sol.q, &self.tcp, &mut jac);
        let map = compliance_map(&jac, &self.stiffness);
        let dq = joint_deflection(&map, &settings.force);
        let d = self.ik.chain().tool_pose(&(sol.q + dq), &self.tcp).p - pose.p;
        // Translational compliance J_v K^-1 J_v^T: its eigenvalues inverted are the principal
        // stiffnesses (ascending stiffness = descending compliance).
        let ct: Matrix3<f64> = jac.fixed_view::<3, 6>(0, 0) * map.fixed_view::<6, 3>(0, 0);
        let c = ct.symmetric_eigenvalues();
        let mut principal = c.map(|c| 1.0 / c);
        principal.as_mut_slice().sort_by(f64::total_cmp);
        (MapStatus::Ok, sol.q, Vector3::from_fn(|i, _| (settings.force[i] / d[i]).abs()), principal)
    }
}

/// Status, joints, Eq. 15 stiffnesses and principal stiffnesses of one analysed point.
type Analysis = (MapStatus, Joints, Vector3<f64>, Vector3<f64>);

/// The plain Eq. 15 map over `grid` (tool spin from the cell). `progress(done, total)` is called
/// after each chunk from worker threads.
pub fn stiffness_map(
    model: &MapModel,
    grid: &MapGrid,
    settings: &MapSettings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<MapPoint> {
    map_with(model, grid, progress, |p_base| (model.analyse(p_base, model.spin, settings), model.spin))
}

/// The map with the best rotation about the tool axis at every point: `spins` evenly spaced
/// rotations over a full turn are tried, the best (largest `min(K_x, K_y, K_z)`) is refined by
/// golden-section search on its neighbourhood.
pub fn best_over_spin(
    model: &MapModel,
    grid: &MapGrid,
    settings: &MapSettings,
    spins: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<MapPoint> {
    let spins = spins.max(1);
    let step = std::f64::consts::TAU / spins as f64;
    map_with(model, grid, progress, |p_base| {
        let score = |k: &Vector3<f64>| if k.x.is_finite() { k.min() } else { f64::NEG_INFINITY };
        let nan3 = Vector3::repeat(f64::NAN);
        let mut best: (Analysis, f64) = ((MapStatus::Unreachable, Joints::repeat(f64::NAN), nan3, nan3), 0.0);
        let mut any_limits = false;
        for s in 0..spins {
            let spin = s as f64 * step;
            let r = model.analyse(p_base, spin, settings);
            any_limits |= r.0 == MapStatus::OutOfLimits;
            if r.0 == MapStatus::Ok && (best.0.0 != MapStatus::Ok || score(&r.2) > score(&best.0.2)) {
                best = (r, spin);
            }
        }
        if best.0.0 != MapStatus::Ok {
            best.0.0 = if any_limits { MapStatus::OutOfLimits } else { MapStatus::Unreachable };
            return best;
        }
        // Golden-section refinement of the spin within one step either side.
        let f = |spin: f64| {
            let r = model.analyse(p_base, spin, settings);
            (score(&r.2), r)
        };
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut a, mut b) = (best.1 - step, best.1 + step);
        let mut c = b - g * (b - a);
        let mut d = a + g * (b - a);
        let (mut fc, mut rc) = f(c);
        let (mut fd, mut rd) = f(d);
        for _ in 0..12 {
            if fc > fd {
                b = d;
                (d, fd, rd) = (c, fc, rc);
                c = b - g * (b - a);
                (fc, rc) = f(c);
            } else {
                a = c;
                (c, fc, rc) = (d, fd, rd);
                d = a + g * (b - a);
                (fd, rd) = f(d);
            }
        }
        let (fx, rx, sx) = if fc > fd { (fc, rc, c) } else { (fd, rd, d) };
        if rx.0 == MapStatus::Ok && fx > score(&best.0.2) {
            best = (rx, sx.rem_euclid(std::f64::consts::TAU));
        }
        best
    })
}

fn map_with(
    model: &MapModel,
    grid: &MapGrid,
    progress: &(dyn Fn(usize, usize) + Sync),
    point: impl Fn(&Vector3<f64>) -> (Analysis, f64) + Sync,
) -> Vec<MapPoint> {
    const CHUNK: usize = 4096;
    let total = grid.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut out = vec![
        MapPoint {
            position_table: Vector3::zeros(),
            position_base: Vector3::zeros(),
            status: MapStatus::Unreachable,
            q: Joints::zeros(),
            stiffness: Vector3::zeros(),
            principal_stiffness: Vector3::zeros(),
            spin: 0.0,
        };
        total
    ];
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
        for (j, mp) in chunk.iter_mut().enumerate() {
            let pt = grid.point(c * CHUNK + j);
            let p_base = model.table.transform_point(&pt);
            let ((status, q, stiffness, principal_stiffness), spin) = point(&p_base);
            *mp = MapPoint { position_table: pt, position_base: p_base, status, q, stiffness, principal_stiffness, spin };
        }
        let n = done.fetch_add(chunk.len(), std::sync::atomic::Ordering::Relaxed) + chunk.len();
        progress(n, total);
    });
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::cell::{Placement, RotaryTable, tcp_along_flange_z};
    use crate::joint_compliance::{EQ15_FORCE, static_stiffness};
    use crate::kinematics::Chain;

    fn settings() -> MapSettings {
        MapSettings {
            force: EQ15_FORCE,
            limit_margin: 0.0,
            home: Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians()),
        }
    }

    fn cell_at(p: Vector3<f64>) -> Cell {
        Cell {
            table: RotaryTable::level_at(p.x, p.y, p.z),
            placement: Placement::default(),
            tcp: tcp_along_flange_z(0.3),
            tool_spin: 0.0,
        }
    }

    #[test]
    fn grid_counts_and_points() {
        let g = MapGrid { min: Vector3::new(-0.1, -0.1, 0.0), max: Vector3::new(0.1, 0.1, 0.3), spacing: 0.1 };
        assert_eq!(g.counts(), [3, 3, 4]);
        assert_eq!(g.len(), 36);
        assert!((g.point(0) - g.min).norm() < 1e-15);
        assert!((g.point(35) - g.max).norm() < 1e-12);
        assert!((g.point(4) - Vector3::new(0.0, 0.0, 0.0)).norm() < 1e-15);
        assert!(MapGrid { spacing: 0.0, ..g }.validate().is_err());
    }

    #[test]
    fn map_reproduces_the_data_md_oracle_at_its_pose() {
        // Put the table at the oracle tool tip: the grid point at the table origin is the oracle
        // pose (tool down, flange x = base x as at q = (0,30,0,0,-60,0)).
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let q0 = settings().home;
        let tip = chain.tool_pose(&q0, &Frame::from(&tcp_along_flange_z(0.3))).p;
        let cell = cell_at(tip);
        let model = MapModel::new(&robot, &cell).unwrap();
        let grid = MapGrid { min: Vector3::zeros(), max: Vector3::zeros(), spacing: 0.1 };
        let m = stiffness_map(&model, &grid, &settings(), &|_, _| {});
        assert_eq!(m[0].status, MapStatus::Ok);
        assert!((m[0].q - q0).norm() < 1e-9, "{:?}", m[0].q);
        let k = m[0].stiffness / 1e3;
        // `docs/data.md`: K_x = 1054, K_y = 156.4, K_z = 534 N/mm
        assert!((k.x - 1054.0).abs() < 1.0 && (k.y - 156.4).abs() < 0.1 && (k.z - 534.0).abs() < 0.6, "{k:?}");
        let s = static_stiffness(&chain, &q0, &Frame::from(&tcp_along_flange_z(0.3)), &robot.stiffness(), &EQ15_FORCE);
        assert!((m[0].stiffness - s.axis_stiffness).norm() < 1e-6 * s.axis_stiffness.norm());
        // Principal stiffnesses, `docs/data.md` section 2: 156.4 / 395.3 / 819.7 N/mm. Eq. 15's
        // K_x = 1054 N/mm exceeds the largest (819.7): d_x is shrunk by the coupled compliance
        // under the combined load, so it is flagged; K_y and K_z are not.
        let e = m[0].principal_stiffness / 1e3;
        assert!((e.x - 156.4).abs() < 0.1 && (e.y - 395.3).abs() < 0.1 && (e.z - 819.7).abs() < 0.1, "{e:?}");
        assert!(m[0].eq15_inflated(0) && !m[0].eq15_inflated(1) && !m[0].eq15_inflated(2));
    }

    /// Where the combined load turns the deflection off an axis (d_i -> 0), Eq. 15's K_i grows
    /// without bound while the principal stiffnesses stay put: every such value is flagged. The
    /// load is chosen so that d_y = 0 exactly (F = C^-1 d with d = (1, 0, 1) mm).
    #[test]
    fn eq15_values_from_a_vanishing_deflection_component_are_flagged() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let q0 = settings().home;
        let tcp = Frame::from(&tcp_along_flange_z(0.3));
        let model = MapModel::new(&robot, &cell_at(chain.tool_pose(&q0, &tcp).p)).unwrap();
        let grid = MapGrid { min: Vector3::zeros(), max: Vector3::zeros(), spacing: 0.1 };
        // The compliance at the pose the map solves there (tool pointing down: not q0 itself).
        let plain = stiffness_map(&model, &grid, &settings(), &|_, _| {});
        assert_eq!(plain[0].status, MapStatus::Ok);
        let c = static_stiffness(&chain, &plain[0].q, &tcp, &robot.stiffness(), &EQ15_FORCE)
            .compliance
            .fixed_view::<3, 3>(0, 0)
            .into_owned();
        let f = c.try_inverse().unwrap() * Vector3::new(1e-3, 0.0, 1e-3);
        let m = stiffness_map(&model, &grid, &MapSettings { force: f, ..settings() }, &|_, _| {});
        // What is left of d_y (the exact deformed pose, FK(q + dq), is not linear in the load)
        // makes K_y exceed every stiffness the arm has: above lambda_max.
        assert!(m[0].stiffness.y > m[0].principal_stiffness.z, "{:?} {:?}", m[0].stiffness, m[0].principal_stiffness);
        assert!(m[0].eq15_inflated(1) && m[0].any_eq15_inflated());
        // The principal stiffnesses do not depend on the load.
        assert!((m[0].principal_stiffness - plain[0].principal_stiffness).norm() < 1e-9 * plain[0].principal_stiffness.norm());
        // Not computed (unreachable): not flagged, principal NaN.
        let far = MapModel::new(&robot, &cell_at(Vector3::new(5.0, 0.0, 0.65))).unwrap();
        let u = stiffness_map(&far, &grid, &settings(), &|_, _| {});
        assert!(u[0].status != MapStatus::Ok && u[0].principal_stiffness.x.is_nan() && !u[0].any_eq15_inflated());
    }

    #[test]
    fn unreachable_points_are_marked_and_best_spin_is_at_least_as_stiff() {
        let robot = Robot::gp225();
        let cell = cell_at(Vector3::new(1.8, 0.0, 0.6));
        let model = MapModel::new(&robot, &cell).unwrap();
        let grid = MapGrid { min: Vector3::new(-0.2, -0.2, 0.0), max: Vector3::new(1.4, 0.2, 0.2), spacing: 0.2 };
        let plain = stiffness_map(&model, &grid, &settings(), &|_, _| {});
        assert_eq!(plain.len(), grid.len());
        assert!(plain.iter().any(|p| p.status == MapStatus::Unreachable), "x = 3.2 m is out of reach");
        assert!(plain.iter().any(|p| p.status == MapStatus::Ok));
        let best = best_over_spin(&model, &grid, &settings(), 12, &|_, _| {});
        for (a, b) in plain.iter().zip(&best) {
            if a.status == MapStatus::Ok {
                assert_eq!(b.status, MapStatus::Ok);
                assert!(b.stiffness.min() >= a.stiffness.min() * (1.0 - 1e-12), "{:?} vs {:?}", b.stiffness, a.stiffness);
            }
        }
    }
}
