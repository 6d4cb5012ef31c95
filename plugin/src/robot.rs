//! `robomach.Robot`: the core's 6R robot model (`robomach::robot::Robot`) with its compiled
//! kinematics (`Chain`) and closed-form IK solver, vectorized over numpy batches.

use crate::arrays::{batch_shape, float_array, output, zeros};
use crate::errors::{Failure, to_py_err};
use crate::kernels::{self, IK_BRANCHES};
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use robomach::inverse_kinematics::IkSolver;
use robomach::kinematics::Chain;
use robomach::robot::{Frame, Joints, NJ, Robot as CoreRobot, RobotError};
use std::path::PathBuf;

/// A float64 result array.
type F64Array<'py> = Bound<'py, PyArrayDyn<f64>>;
/// `Robot.ik`'s result: joints, validity mask, branch labels.
type IkResult<'py> = (F64Array<'py>, Bound<'py, PyArrayDyn<bool>>, Bound<'py, PyTuple>);

/// The robot presets, by name (one place: the table is `robomach_postproc::inputs::job::robot_preset`,
/// the job files' `robot.preset`).
fn preset(name: &str) -> Result<CoreRobot, RobotError> {
    robomach_postproc::inputs::job::robot_preset(name)
        .ok_or_else(|| RobotError(format!("unknown robot preset \"{name}\": expected \"gp225\"")))
}

/// A 6R robot: kinematic chain, joint limits, speeds and transmission stiffness (SI units:
/// m, rad, N m/rad). Immutable; safe to share between threads.
#[pyclass(frozen, module = "robomach._native", name = "Robot")]
#[derive(Debug)]
pub struct PyRobot {
    robot: CoreRobot,
    chain: Chain,
    /// The closed-form solver, or why this robot has none (raised by `ik`).
    ik: Result<IkSolver, RobotError>,
    stiffness: Joints,
}

impl PyRobot {
    /// The Python robot of a core model (a job's robot).
    pub fn from_core(robot: CoreRobot) -> Self {
        PyRobot::new(robot)
    }

    fn new(robot: CoreRobot) -> Self {
        PyRobot { chain: Chain::new(&robot), ik: IkSolver::new(&robot), stiffness: robot.stiffness(), robot }
    }

    /// The tool transform (flange -> TCP); identity for `None`.
    fn tool(tool: Option<&Bound<'_, PyAny>>) -> PyResult<Frame> {
        let Some(t) = tool.filter(|t| !t.is_none()) else { return Ok(Frame::identity()) };
        let a = float_array(t)?;
        if a.shape() != [4, 4] {
            return Err(PyValueError::new_err(format!("tool: expected a (4, 4) matrix, got shape {:?}", a.shape())));
        }
        kernels::read_pose(slice(&a)?).ok_or_else(|| {
            PyValueError::new_err("tool: not a rigid transform (rotation orthonormal with det +1, last row 0 0 0 1, within 1e-6)")
        })
    }

    /// Run a per-pose joint kernel writing `record`-shaped results (into `out` if given).
    fn joint_batch<'py, F>(
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
        record: &[usize],
        kernel: F,
    ) -> PyResult<F64Array<'py>>
    where
        F: Fn(&[f64], &mut [f64]) + Send + Sync,
    {
        let qa = float_array(q)?;
        let batch = batch_shape("q", qa.shape(), &[NJ])?;
        let out = output(py, "out", out, &batch, record)?;
        {
            let mut w = out.try_readwrite().map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
            let o = w.as_slice_mut().map_err(|e| PyValueError::new_err(e.to_string()))?;
            let i = slice(&qa)?;
            py.detach(|| kernel(i, o));
        }
        Ok(out)
    }
}

fn slice<'a>(a: &'a PyReadonlyArrayDyn<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))
}

fn to_json(robot: &CoreRobot) -> PyResult<String> {
    serde_json::to_string(robot).map_err(|e| PyValueError::new_err(format!("cannot serialize the robot: {e}")))
}

/// Rebuild a robot from [`PyRobot::to_json`] text (validated); the pickle constructor.
#[pyfunction]
pub fn _robot_from_json(py: Python<'_>, text: &str) -> PyResult<PyRobot> {
    let robot: CoreRobot =
        serde_json::from_str(text).map_err(|e| PyValueError::new_err(format!("not a robomach robot (JSON): {e}")))?;
    robot.validate().map_err(|e| to_py_err(py, e))?;
    Ok(PyRobot::new(robot))
}

#[pymethods]
impl PyRobot {
    /// A built-in robot by name ("gp225": the Yaskawa Motoman GP225 of the published
    /// Digital-Model). Raises ModelError for an unknown name.
    #[staticmethod]
    fn preset(py: Python<'_>, name: &str) -> PyResult<Self> {
        preset(name).map(PyRobot::new).map_err(|e| to_py_err(py, e))
    }

    /// A robot from a URDF file (six revolute joints from `base_link` to `tip_link`).
    /// `stiffness` [N m/rad] is required (URDF has none); `damping` [N m s/rad] overrides the
    /// file's. Raises UrdfError with file, line and column.
    #[staticmethod]
    #[pyo3(signature = (path, stiffness, *, base_link=None, tip_link=None, damping=None))]
    fn from_urdf(
        py: Python<'_>,
        path: PathBuf,
        stiffness: [f64; NJ],
        base_link: Option<String>,
        tip_link: Option<String>,
        damping: Option<[f64; NJ]>,
    ) -> PyResult<Self> {
        let opts = robomach_postproc::inputs::urdf::UrdfOptions { base_link, tip_link, stiffness: Some(stiffness), damping };
        robomach_postproc::inputs::urdf::read_urdf_file(&path, &opts).map(PyRobot::new).map_err(|e| to_py_err(py, e))
    }

    /// A robot from the JSON text of `to_json()`.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        _robot_from_json(py, text)
    }

    /// The model as JSON (SI units; what pickling stores).
    fn to_json(&self) -> PyResult<String> {
        to_json(&self.robot)
    }

    /// A copy with other joint stiffnesses `k` [N m/rad] (6 values > 0).
    fn with_stiffness(&self, py: Python<'_>, k: [f64; NJ]) -> PyResult<Self> {
        self.robot.clone().with_stiffness(&k).map(PyRobot::new).map_err(|e| to_py_err(py, e))
    }

    /// Model name.
    #[getter]
    fn name(&self) -> &str {
        &self.robot.name
    }

    /// Joint names, base to wrist.
    #[getter]
    fn joint_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.robot.joints.iter().map(|j| j.name.as_str()))
    }

    /// Joint (transmission) stiffness `k` [N m/rad], shape (6,).
    #[getter]
    fn stiffness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.stiffness.as_slice())
    }

    /// Joint damping [N m s/rad], shape (6,).
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.robot.joints.iter().map(|j| j.damping))
    }

    /// Controller joint limits `[q_min, q_max]` [rad], shape (6, 2).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self.robot.joints.iter().map(|j| j.limits.to_vec()).collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Maximum joint speeds [rad/s], shape (6,).
    #[getter]
    fn max_speed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.robot.joints.iter().map(|j| j.max_speed))
    }

    /// Tool poses `T_base_tool(q) = T_base_flange(q) @ tool` (Eq. 2): `q` (6,) or (N, 6) joint
    /// values [rad]; `tool` the (4, 4) flange-to-TCP transform [m] (None: the flange). Returns
    /// (4, 4) or (N, 4, 4) homogeneous matrices, translation in m, in the robot base. `out`: an
    /// array of that shape to fill instead of a new one (every batched method takes it).
    #[pyo3(signature = (q, tool=None, *, out=None))]
    fn fk<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        tool: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<F64Array<'py>> {
        let tool = Self::tool(tool)?;
        let chain = &self.chain;
        Self::joint_batch(py, q, out, &[4, 4], |i, o| kernels::fk(chain, &tool, i, o))
    }

    /// Geometric Jacobians at the tool point, (6, 6) or (N, 6, 6), in the robot base frame:
    /// rows 0-2 map joint rates to the TCP linear velocity [m/s per rad/s], rows 3-5 to the
    /// angular velocity [rad/s per rad/s]; columns are the joints, derivatives with respect to
    /// the controller values (joint signs included).
    #[pyo3(signature = (q, tool=None, *, out=None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        tool: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<F64Array<'py>> {
        let tool = Self::tool(tool)?;
        let chain = &self.chain;
        Self::joint_batch(py, q, out, &[6, 6], |i, o| kernels::jacobian(chain, &tool, i, o))
    }

    /// `(fk(q, tool), jacobian(q, tool))` in one pass (one chain product per pose); `out` an
    /// optional `(poses, jacobians)` pair of arrays to fill.
    #[pyo3(signature = (q, tool=None, *, out=None))]
    fn fk_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        tool: Option<&Bound<'py, PyAny>>,
        out: Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    ) -> PyResult<(F64Array<'py>, F64Array<'py>)> {
        let tool = Self::tool(tool)?;
        let qa = float_array(q)?;
        let batch = batch_shape("q", qa.shape(), &[NJ])?;
        let (po, jo) = match &out {
            Some((p, j)) => (Some(p), Some(j)),
            None => (None, None),
        };
        let (poses, jacs) = (output(py, "out[0]", po, &batch, &[4, 4])?, output(py, "out[1]", jo, &batch, &[6, 6])?);
        {
            let borrow = |e: numpy::BorrowError| PyValueError::new_err(format!("out: {e}"));
            let (mut pw, mut jw) = (poses.try_readwrite().map_err(borrow)?, jacs.try_readwrite().map_err(borrow)?);
            let err = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
            let (p, j) = (pw.as_slice_mut().map_err(err)?, jw.as_slice_mut().map_err(err)?);
            let i = slice(&qa)?;
            let chain = &self.chain;
            py.detach(|| kernels::fk_jacobian(chain, &tool, i, p, j));
        }
        Ok((poses, jacs))
    }

    /// Cartesian compliance at the tool `C = J K^-1 J^T` (Eq. 10-11), (6, 6) or (N, 6, 6), in
    /// the robot base: maps a tool wrench `[F (N); M (N m)]` to the small displacement
    /// `[dx (m); dphi (rad)]`, so the blocks are in m/N, m/(N m), rad/N and rad/(N m).
    /// `1 / C[..., i, i]` for i < 3 are the axis stiffnesses [N/m].
    #[pyo3(signature = (q, tool=None, *, out=None))]
    fn compliance<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        tool: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<F64Array<'py>> {
        let tool = Self::tool(tool)?;
        let (chain, k) = (&self.chain, &self.stiffness);
        Self::joint_batch(py, q, out, &[6, 6], |i, o| kernels::compliance(chain, &tool, k, i, o))
    }

    /// All closed-form IK solutions of tool poses `pose` ((4, 4) or (N, 4, 4) [m], robot base)
    /// for `tool` (flange-to-TCP, None: the flange). Returns `(q, valid, labels)`: `q` (8, 6) or
    /// (N, 8, 6) joint values [rad] (each joint at its representative inside the limits nearest
    /// zero; NaN where `valid` is False), `valid` (8,) or (N, 8) bool (the branch has a solution
    /// inside the limits shrunk by `margin` [rad]), `labels` the 8 branch names
    /// ("front/up/noflip", ...) of the slots, the same for every pose. Raises ValueError for a
    /// matrix that is not a rigid transform, ModelError for a robot the solver does not support.
    #[pyo3(signature = (pose, tool=None, margin=0.0))]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
        tool: Option<&Bound<'py, PyAny>>,
        margin: f64,
    ) -> PyResult<IkResult<'py>> {
        let solver = self.ik.as_ref().map_err(|e| to_py_err(py, Failure::from(e.clone())))?;
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(PyValueError::new_err(format!("margin: expected a finite value >= 0 rad, got {margin}")));
        }
        let tool_inverse = Self::tool(tool)?.inverse();
        let pa = float_array(pose)?;
        let batch = batch_shape("pose", pa.shape(), &[4, 4])?;
        let q = zeros(py, &batch, &[IK_BRANCHES, NJ]);
        let mut dims = batch.clone();
        dims.push(IK_BRANCHES);
        let valid = PyArrayDyn::<bool>::zeros(py, dims, false);
        let result = {
            let (mut qw, mut vw) = (q.readwrite(), valid.readwrite());
            let qo = qw.as_slice_mut().map_err(|e| PyValueError::new_err(e.to_string()))?;
            let vo = vw.as_slice_mut().map_err(|e| PyValueError::new_err(e.to_string()))?;
            let p = slice(&pa)?;
            py.detach(|| kernels::ik(solver, &tool_inverse, margin, p, qo, vo))
        };
        if let Err(k) = result {
            return Err(PyValueError::new_err(format!(
                "pose[{k}]: not a rigid transform (rotation orthonormal with det +1, last row 0 0 0 1, within 1e-6)"
            )));
        }
        Ok((q, valid, branch_labels(py)?))
    }

    fn __repr__(&self) -> String {
        format!("Robot({:?})", self.robot.name)
    }

    fn __eq__(&self, other: PyRef<'_, Self>) -> bool {
        self.robot == other.robot
    }

    /// Pickle support: rebuilt from the JSON model by `robomach._native._robot_from_json`.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let f = py.import("robomach._native")?.getattr("_robot_from_json")?;
        Ok((f, (to_json(&self.robot)?,)))
    }
}

/// The labels of the 8 IK slots ("front/up/noflip", ...): slot bit 0 back, bit 1 elbow down,
/// bit 2 flip.
pub fn branch_labels(py: Python<'_>) -> PyResult<Bound<'_, PyTuple>> {
    PyTuple::new(py, (0..IK_BRANCHES).map(|b| kernels::branch_configuration(b).label()))
}
