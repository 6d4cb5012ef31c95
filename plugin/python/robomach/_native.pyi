"""Typed stubs of the robomach extension module (Rust, pyo3). SI units: m, rad, N, s.

Array arguments take anything numpy converts to float64 (C-contiguous float64 arrays are used
without a copy). Batched methods accept one record or a batch with any leading shape, e.g.
joints ``(6,)`` or ``(N, 6)``, poses ``(4, 4)`` or ``(N, 4, 4)``, and return the same leading
shape. The loops run with the GIL released, in parallel (rayon; ``RAYON_NUM_THREADS``) for
batches of at least ``PARALLEL_MIN_POSES`` poses.
"""

from os import PathLike
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

#: Names of the 8 IK slots, in slot order: slot bit 0 = back (wrist centre behind axis 1),
#: bit 1 = elbow down, bit 2 = wrist flip (controller q5 > 0). ("front/up/noflip", ...)
IK_BRANCH_LABELS: Tuple[str, ...]

#: Batches of at least this many poses are spread over rayon's threads.
PARALLEL_MIN_POSES: int

class RobomachError(Exception):
    """Base of every robomach error.

    ``str(e)`` is exactly what the ``robomach`` CLI prints on stderr for the same error
    (``error: ...``, or the reader's own ``file:line:col: error: ...`` blocks).
    """

    #: File the error is in (None when the error has no file).
    file: Optional[str]
    #: 1-based line (None when unknown).
    line: Optional[int]
    #: 1-based column in characters (None when unknown).
    column: Optional[int]
    #: The bare message of the (first) error, without place.
    message: str
    #: For reader errors: every diagnostic, as dicts with keys file, line, column, severity
    #: ("error" / "warning"), message, line_text. Empty otherwise.
    diagnostics: Sequence[Dict[str, Any]]

class ModelError(RobomachError):
    """An invalid robot model (limits, stiffness, axes...), an unknown preset, or a robot the
    closed-form IK does not support."""

class InputFileError(RobomachError):
    """A user file (program, job, robot) that cannot be used as written."""

class UrdfError(InputFileError):
    """A URDF robot file that cannot be used (file, line, column of the offending element)."""

class JobError(InputFileError):
    """A job file that cannot be used (file, line, column from the TOML parser)."""

class Robot:
    """A 6R robot: kinematic chain, joint limits, speeds and transmission stiffness.

    Immutable and thread-safe; picklable (the model travels as JSON). Joint values are the
    controller's [rad]; poses are 4x4 homogeneous matrices [m] in the robot base; ``tool`` is
    the flange-to-TCP transform [m] (None: the flange itself, ROS ``tool0``).
    """

    @staticmethod
    def preset(name: str) -> "Robot":
        """A built-in robot: ``"gp225"`` (Yaskawa Motoman GP225 with the joint stiffness of the
        published Digital-Model). Raises ModelError for an unknown name."""

    @staticmethod
    def from_urdf(
        path: Union[str, "PathLike[str]"],
        stiffness: Sequence[float],
        *,
        base_link: Optional[str] = None,
        tip_link: Optional[str] = None,
        damping: Optional[Sequence[float]] = None,
    ) -> "Robot":
        """A robot from a URDF file: the six revolute joints from ``base_link`` (default: the
        root) to ``tip_link`` (default: ``tool0``, else the end of the longest chain).
        ``stiffness`` [N m/rad] is required (URDF has none); ``damping`` [N m s/rad] overrides
        the file's. Raises UrdfError (with file, line, column)."""

    @staticmethod
    def from_json(text: str) -> "Robot":
        """A robot from ``to_json()`` text (validated; ModelError if invalid)."""

    def to_json(self) -> str:
        """The model as JSON (SI units)."""

    def with_stiffness(self, k: Sequence[float]) -> "Robot":
        """A copy with the joint stiffnesses ``k`` [N m/rad] (6 values > 0)."""

    @property
    def name(self) -> str:
        """Model name, e.g. "Yaskawa Motoman GP225"."""

    @property
    def joint_names(self) -> Tuple[str, ...]:
        """Joint names, base to wrist."""

    @property
    def stiffness(self) -> NDArray[np.float64]:
        """Joint (transmission) stiffness ``k`` [N m/rad], shape (6,)."""

    @property
    def damping(self) -> NDArray[np.float64]:
        """Joint damping [N m s/rad], shape (6,)."""

    @property
    def limits(self) -> NDArray[np.float64]:
        """Controller joint limits ``[q_min, q_max]`` [rad], shape (6, 2)."""

    @property
    def max_speed(self) -> NDArray[np.float64]:
        """Maximum joint speeds [rad/s], shape (6,)."""

    def fk(
        self, q: ArrayLike, tool: Optional[ArrayLike] = None, *, out: Optional[NDArray[np.float64]] = None
    ) -> NDArray[np.float64]:
        """Tool poses ``T_base_tool(q) = T_base_flange(q) @ tool`` (Eq. 2).

        ``q``: (6,) or (N, 6) joint values [rad]. Returns (4, 4) or (N, 4, 4) homogeneous
        matrices (translation [m]) in the robot base. ``out``: a C-contiguous float64 array of
        exactly that shape to fill (and return) instead of allocating one.
        """

    def jacobian(
        self, q: ArrayLike, tool: Optional[ArrayLike] = None, *, out: Optional[NDArray[np.float64]] = None
    ) -> NDArray[np.float64]:
        """Geometric Jacobians at the tool point, (6, 6) or (N, 6, 6), in the robot base frame.

        Rows 0-2: TCP linear velocity [m/s per rad/s]; rows 3-5: angular velocity [rad/s per
        rad/s] (linear first, then angular). Column i: ``[w_i x (p_tool - p_i); w_i]``, the
        derivative with respect to controller value i (joint signs included). ``out`` as in fk.
        """

    def fk_jacobian(
        self,
        q: ArrayLike,
        tool: Optional[ArrayLike] = None,
        *,
        out: Optional[Tuple[NDArray[np.float64], NDArray[np.float64]]] = None,
    ) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(fk(q, tool), jacobian(q, tool))`` in one pass (one chain product per pose);
        ``out`` an optional ``(poses, jacobians)`` pair to fill."""

    def compliance(
        self, q: ArrayLike, tool: Optional[ArrayLike] = None, *, out: Optional[NDArray[np.float64]] = None
    ) -> NDArray[np.float64]:
        """Cartesian compliance at the tool ``C = J K^-1 J^T`` (Eq. 10-11), (6, 6) or (N, 6, 6).

        Maps a tool wrench ``[F [N]; M [N m]]`` in the robot base to the small displacement
        ``[dx [m]; dphi [rad]]``: blocks in m/N, m/(N m), rad/N, rad/(N m). ``1 / C[..., i, i]``
        (i < 3) are the axis stiffnesses [N/m]; the eigenvalues of ``C[..., :3, :3]`` inverted
        the principal stiffnesses. ``out`` as in fk.
        """

    def ik(
        self, pose: ArrayLike, tool: Optional[ArrayLike] = None, margin: float = 0.0
    ) -> Tuple[NDArray[np.float64], NDArray[np.bool_], Tuple[str, ...]]:
        """All closed-form IK solutions (ortho-parallel shoulder, spherical wrist).

        ``pose``: (4, 4) or (N, 4, 4) tool poses [m] in the robot base. Returns
        ``(q, valid, labels)``: ``q`` (8, 6) or (N, 8, 6) joint values [rad], each joint at its
        representative inside the limits nearest zero, NaN where ``valid`` is False; ``valid``
        (8,) or (N, 8): the branch has a solution inside the limits shrunk by ``margin`` [rad];
        ``labels`` = ``IK_BRANCH_LABELS``, the branch of each slot. ValueError for a matrix that
        is not a rigid transform (1e-6), ModelError for a robot without a closed-form solver.
        """

    def __eq__(self, other: object) -> bool: ...
    def __reduce__(self) -> Tuple[Any, Tuple[str]]: ...

def _robot_from_json(text: str) -> Robot:
    """The pickle constructor of Robot."""

def _diagnostics_error_for_tests(entries: List[Tuple[str, int, int, str, str, bool]]) -> RobomachError:
    """Tests only: the exception reader diagnostics ``(file, line, column, line_text, message,
    is_error)`` map to (returned, not raised)."""

# --- jobs, simulation, optimization (the functions the robomach CLI calls) -----------------

#: Point status names; ``Simulation.status`` holds the index into this tuple.
STATUS_NAMES: Tuple[str, ...]

_PathLike = Union[str, "PathLike[str]"]
_Progress = Callable[[str, int, int], Any]

class Job:
    """A job file read and validated (SI inside; the file's mm, deg, mm/min converted), with
    every program it names read once. Immutable. Picklable: a file job is re-loaded from its
    path when unpickled (the job file and its programs must be readable at the same paths
    there), a dict job or a ``with_stiffness`` variant from its TOML text (its programs
    likewise)."""

    @staticmethod
    def from_toml(path: _PathLike) -> "Job":
        """Read a job file and its programs (what ``robomach simulate JOB`` reads). Raises
        JobError (file, line, column; str(e) is the CLI's message), InputFileError for a
        program (the reader's file, line, column and diagnostics) or a missing file."""

    @staticmethod
    def from_dict(d: Mapping[str, Any], base_dir: _PathLike = ".") -> "Job":
        """A job from a dict with the keys of a job file (``{"tolerance_mm": 0.1, "operation":
        [{"program": "part.nc", "axial_depth_mm": 10, ...}]}``; None values are left out),
        relative paths against ``base_dir``. Same errors as the file; ``source`` and
        ``JobError.file`` are ``"<dict>"``, line and column None (the message names the key)."""

    def with_stiffness(self, k: Sequence[float]) -> "Job":
        """A copy with the joint stiffnesses ``k`` [N m/rad] (6 values), as if the job said
        ``[robot] stiffness = k``; the programs are not read again."""

    @property
    def title(self) -> str: ...
    @property
    def source(self) -> str:
        """The job file path ("<dict>" for a dict job)."""
    @property
    def tolerance_mm(self) -> float:
        """Deviation tolerance [mm] (as written)."""
    @property
    def tolerance(self) -> float:
        """Deviation tolerance [m]."""
    @property
    def output_dir(self) -> str:
        """The job's ``[output] directory`` (what the CLI writes into without ``--out``)."""
    @property
    def robot(self) -> Robot:
        """The robot model (stiffness overrides applied)."""
    @property
    def notes(self) -> List[str]: ...
    @property
    def operations(self) -> List[Dict[str, Any]]:
        """Dicts: name, program (path), axial_depth_mm, radial_depth_mm, mode ("climb" /
        "conventional"), spindle_rpm, feed_mm_min (None: the program's feeds)."""
    def __reduce__(self) -> Tuple[Any, Tuple[Any, ...]]: ...

class Simulation:
    """The quasi-static prediction at every toolpath point (all operations in order), SI units.

    Arrays are new numpy arrays on each access: N rows, float64 unless noted. NaN marks values
    that do not exist at a point (joints where unreachable, deviations where no IK solution
    inside the limits, SLE where the tool does not cut). Picklable (the whole result, NaN kept).
    """

    def __len__(self) -> int: ...
    @property
    def index(self) -> NDArray[np.int64]:
        """Point index in the toolpath, (N,)."""
    @property
    def operation(self) -> NDArray[np.int64]:
        """Operation index (0-based, job order), (N,)."""
    @property
    def motion(self) -> NDArray[np.int64]:
        """Source motion index, (N,)."""
    @property
    def line(self) -> NDArray[np.int64]:
        """Source program line (1-based), (N,)."""
    @property
    def cutting(self) -> NDArray[np.bool_]:
        """Whether the tool cuts at the point, (N,)."""
    @property
    def status(self) -> NDArray[np.int8]:
        """Status codes, (N,): index into ``STATUS_NAMES`` (0 ok, 1 near_singularity,
        2 out_of_limits, 3 unreachable)."""
    @property
    def position_part(self) -> NDArray[np.float64]:
        """Nominal tool tip in the workpiece frame [m], (N, 3)."""
    @property
    def position_base(self) -> NDArray[np.float64]:
        """Nominal tool tip in the robot base [m], (N, 3)."""
    @property
    def joints(self) -> NDArray[np.float64]:
        """Controller joint values [rad], (N, 6); NaN where unreachable."""
    @property
    def configuration(self) -> List[str]:
        """IK branch per point ("front/up/noflip", ...; "" where unreachable)."""
    @property
    def singularity(self) -> NDArray[np.float64]:
        """Singularity proximity: wrist [rad], elbow [rad], shoulder [m], (N, 3)."""
    @property
    def force_base_mean(self) -> NDArray[np.float64]:
        """Period-mean cutting force on the tool in the robot base [N], (N, 3)."""
    @property
    def force_base_peak(self) -> NDArray[np.float64]:
        """Per-axis signed peak cutting force over a tooth period [N], (N, 3)."""
    @property
    def deviation_base_mean(self) -> NDArray[np.float64]:
        """Period-mean tool-tip deviation in the robot base [m], (N, 3)."""
    @property
    def deviation_base_peak(self) -> NDArray[np.float64]:
        """Per-axis signed peak deviation over a tooth period, robot base [m], (N, 3)."""
    @property
    def deviation_peak(self) -> NDArray[np.float64]:
        """Same as ``deviation_base_peak`` [m], (N, 3)."""
    @property
    def deviation_part_mean(self) -> NDArray[np.float64]:
        """Period-mean deviation in the workpiece frame [m], (N, 3)."""
    @property
    def deviation_part_peak(self) -> NDArray[np.float64]:
        """Per-axis signed peak deviation in the workpiece frame [m], (N, 3)."""
    @property
    def peak_norm(self) -> NDArray[np.float64]:
        """Largest deviation magnitude over the tooth period [m], (N,)."""
    @property
    def sle(self) -> NDArray[np.float64]:
        """Surface location error normal to the feed [m] (positive = overcut), (N,)."""
    @property
    def wall_normal_mean(self) -> NDArray[np.float64]:
        """Period-mean deviation along the wall normal [m] (positive = overcut), (N,)."""
    @property
    def feed(self) -> Optional[NDArray[np.float64]]:
        """Programmed feed [m/s], (N,); None when the job has Excel-interchange operations."""
    @property
    def summary(self) -> Dict[str, Any]:
        """The max/mean table in SI (m): int counts points, cutting_points, ok,
        near_singularity, out_of_limits, unreachable, above_tolerance; (x, y, z) tuples
        base_max_abs, base_mean_abs, part_max_abs, part_mean_abs (max over points of the peak,
        mean of the period mean); floats base_max_norm, base_mean_norm, part_max_norm,
        part_mean_norm (period-mean magnitude), sle_max_abs, sle_mean_abs."""
    @property
    def warnings(self) -> List[str]: ...
    @property
    def model_seconds(self) -> float:
        """Wall-clock seconds of the model stages (the CLI's "model time")."""
    @property
    def process_time(self) -> Optional[float]:
        """Machining time of the feed moves [s] (None as ``feed``)."""
    def summary_text(self, job: Job) -> str:
        """The text ``robomach simulate`` prints for this run (without the outputs list)."""
    def to_pandas(self) -> Any:
        """A pandas DataFrame, one row per point, the points CSV's columns in SI units
        ("dx base mean [m]", "q1 [rad]", ...). ImportError when pandas is not installed."""
    def __reduce__(self) -> Tuple[Any, Tuple[bytes]]: ...

class Optimization:
    """The result of ``optimize``: plans initial, published (or None) and robomach.

    A plan is a dict: name, placement {x_mm, y_mm, z_mm, rotation_deg, tool_spin_deg} (the
    job file's units), feed (N,) [m/s], summary (as ``Simulation.summary``, against the upper
    tolerance, m), process_time [s], simulation (a ``Simulation``). Picklable."""

    @property
    def initial(self) -> Dict[str, Any]: ...
    @property
    def published(self) -> Optional[Dict[str, Any]]:
        """Eq. 16 + maps placement, Eq. 17 schedule; None when no feasible placement."""
    @property
    def robomach(self) -> Dict[str, Any]:
        """Model-based placement, linear-force schedule."""
    @property
    def plans(self) -> List[Dict[str, Any]]:
        """initial, published (if any), robomach."""
    @property
    def compensation(self) -> Optional[Dict[str, Any]]:
        """iterations, converged, max_residual [m], points (N, 3) commanded positions [m, part
        frame]; None when ``[optimize] compensate = false``."""
    @property
    def notes(self) -> List[str]: ...
    def before_after_text(self) -> str:
        """The before/after table ``robomach optimize`` prints."""
    def __reduce__(self) -> Tuple[Any, Tuple[bytes]]: ...

def simulate(job: Job, progress: Optional[_Progress] = None) -> Simulation:
    """The quasi-static Digital-Model along every operation of ``job`` (the GIL released).

    ``progress(stage, done, total)`` is called about every 1 % of a stage (from the worker
    threads, with the GIL); an exception it raises does not stop the run and is raised after
    it. RobomachError when a stage fails."""

def write_simulation_outputs(job: Job, sim: Simulation, directory: _PathLike, stem: Optional[str] = None) -> List[str]:
    """Write what ``robomach simulate JOB --out directory`` writes (workbook, points and
    summary CSV, HTML report, as the job's ``[output]`` asks), files named ``stem``
    (default ``<job file stem>-deviation``); returns the paths."""

def optimize(job: Job, progress: Optional[_Progress] = None) -> Optimization:
    """Re-place the workpiece, schedule the feed (published Eq. 16/17 and robomach's way) and
    compensate the deflection (``robomach optimize``), the GIL released; ``progress`` as in
    ``simulate``."""

def write_optimize_outputs(
    job: Job, opt: Optimization, directory: _PathLike, stem: Optional[str] = None
) -> Tuple[List[str], List[str]]:
    """Write what ``robomach optimize JOB --out directory`` writes (before/after table, setup,
    scheduled and compensated programs, interchange, workbook, report), files named ``stem``
    (default: the job file's stem). Returns ``(paths, notes)``."""

def _job_from_text(text: str, source: _PathLike, base_dir: _PathLike) -> Job: ...
def _simulation_from_bytes(b: bytes) -> Simulation: ...
def _optimization_from_bytes(b: bytes) -> Optimization: ...
