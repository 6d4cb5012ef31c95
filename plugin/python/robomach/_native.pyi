"""Typed stubs of the robomach extension module (Rust, pyo3). SI units: m, rad, N, s.

Array arguments take anything numpy converts to float64 (C-contiguous float64 arrays are used
without a copy). Batched methods accept one record or a batch with any leading shape, e.g.
joints ``(6,)`` or ``(N, 6)``, poses ``(4, 4)`` or ``(N, 4, 4)``, and return the same leading
shape. The loops run with the GIL released, in parallel (rayon; ``RAYON_NUM_THREADS``) for
batches of at least ``PARALLEL_MIN_POSES`` poses.
"""

from os import PathLike
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: A file path: ``str`` or any ``os.PathLike`` (an object with ``__fspath__``, e.g. a job object).
StrPath = Union[str, "PathLike[str]"]
#: A 1-based inclusive range of motions or lines: ``"A-B"``, one number, or ``(first, last)``.
NumberRange = Union[str, int, Tuple[int, int]]

__version__: str

#: Names of the 8 IK slots, in slot order: slot bit 0 = back (wrist centre behind axis 1),
#: bit 1 = elbow down, bit 2 = wrist flip (controller q5 > 0). ("front/up/noflip", ...)
IK_BRANCH_LABELS: Tuple[str, ...]

#: Batches of at least this many poses are spread over rayon's threads.
PARALLEL_MIN_POSES: int

class RobomachError(Exception):
    """Base of every robomach error; raised itself for a failed step that is not about one input
    file (a pipeline stage, a writer, a rewrite that selects nothing).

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


# ---- programs (robomach rewrite) -------------------------------------------------------------

class Program:
    """A robot or NC program read from disk with the files it calls (``read_program``).

    The motion model of every dialect (INFORM, KRL, RAPID, Fanuc LS, ISO G-code, APT CLDATA):
    per motion its interpolation, target and programmed speed. Immutable: :meth:`rewrite`
    returns new texts, :meth:`write` writes them (``robomach rewrite``).
    """

    @property
    def dialect(self) -> str:
        """"Inform", "Krl", "Rapid", "FanucLs", "Gcode" or "AptCldata" (as the CLI prints it)."""
    @property
    def path(self) -> Path:
        """The main file as given to ``read_program``."""
    @property
    def files(self) -> List[Tuple[str, Optional[Path]]]:
        """The source files, main file first: ``(name, path)`` (``name`` as in diagnostics)."""
    @property
    def texts(self) -> List[str]:
        """The exact text of each source file (order of ``files``)."""
    @property
    def motion_count(self) -> int:
        """Number of motions M (called programs inlined in call order); also ``len(program)``."""
    @property
    def warnings(self) -> List[Dict[str, Any]]:
        """The reader's warnings, dicts like ``RobomachError.diagnostics``."""
    @property
    def kinds(self) -> NDArray[np.str_]:
        """(M,) interpolation: "rapid", "joint", "linear", "circular", "spline", "helical"."""
    @property
    def positions(self) -> NDArray[np.float64]:
        """(M, 3) tool-tip targets [m] in each motion's frame (user / work-object frame; the
        part frame for CAM exports); NaN rows for joint targets."""
    @property
    def tool_axes(self) -> NDArray[np.float64]:
        """(M, 3) unit tool axes (from the tip toward the spindle: minus the tool frame's z) in
        each motion's frame; NaN rows for joint targets."""
    @property
    def joints(self) -> NDArray[np.float64]:
        """(M, 6) joint targets [rad] (controller values); NaN rows for Cartesian targets."""
    @property
    def feeds(self) -> NDArray[np.float64]:
        """(M,) programmed TCP speeds [m/s]; NaN where the speed is not a TCP speed (rapid,
        joint-speed fraction, inverse time, duration)."""
    @property
    def lines(self) -> NDArray[np.int64]:
        """(M,) 1-based line of each motion's statement in its file."""
    @property
    def file_indices(self) -> NDArray[np.int64]:
        """(M,) index into ``files`` of each motion's statement."""
    def __len__(self) -> int: ...
    def rewrite(
        self,
        feed_scale: Optional[float] = None,
        feed_mm_min: Optional[float] = None,
        motions: Optional[NumberRange] = None,
        lines: Optional[NumberRange] = None,
        placement_mm: Optional[Tuple[float, float, float]] = None,
        rotation_deg: Optional[float] = None,
        max_lines_per_page: Optional[int] = None,
        job: Optional[StrPath] = None,
    ) -> List[Tuple[str, str]]:
        """Offline edits (``robomach rewrite``): ``(file name, text)`` for every file of the
        result (names without directory; new pages included).

        ``feed_scale`` multiplies, or ``feed_mm_min`` [mm/min] sets, the feed of the selected
        cutting motions (``motions``: 1-based execution order; ``lines``: lines of the main
        file). ``placement_mm`` (x, y, z) [mm] on the table and ``rotation_deg`` [deg] about its
        z axis re-place the workpiece (written as the dialect's frame; needs ``job``).
        ``max_lines_per_page`` pages the program. ``job``: a job file: robot, cell and
        ``[program]`` controller settings (the program is read again with them if it was read
        with others). Every other byte is kept. ValueError for options that do not go together,
        InputFileError / RobomachError as the CLI reports them.
        """
    def write(
        self,
        rewritten: Sequence[Tuple[str, str]],
        out: Optional[StrPath] = None,
        in_place: bool = False,
        force: bool = False,
    ) -> List[Tuple[Path, bool, Optional[Path]]]:
        """Write ``rewritten`` (from :meth:`rewrite`) with the CLI's policy, atomically.

        ``out``: a file (for a one-file result) or a directory (created if missing; files keep
        their names); never one of the program's own files. ``in_place=True``: over the
        originals, each backed up first (``<file>.bak``, ``.bak.1``, ...), only changed files;
        each keeps its mode and owner, and a read-only file is refused unless ``force=True``.
        Returns ``(path, changed, backup)`` per file written.
        """

def read_program(path: StrPath, options: Union[None, StrPath, Mapping[str, Any]] = None) -> Program:
    """Read the program at ``path`` (dialect by extension: .JBI, .src, .mod/.modx/.prg, .LS,
    .nc/.ngc/.tap/..., .cl/.cls/.apt; called files are read beside it).

    ``options``: the controller settings the text does not say: None (the documented
    defaults), a job file (its ``[program]`` settings), or a dict of the job file's
    ``[program]`` keys (``inform_speed_unit`` "mm/s"/"cm/min", ``inform_pulses_per_degree``
    (6 numbers), ``fanuc_frame_register``, ``g93`` "per-minute"/"per-second",
    ``default_units`` "mm"/"inch") plus ``chord_tolerance_mm`` [mm]. A syntax error raises
    InputFileError with ``file``, ``line``, ``column`` (``str(e)``: the CLI's message).
    """

# ---- Excel interchange -----------------------------------------------------------------------

def read_interchange(path: StrPath, joint_names: Optional[Sequence[str]] = None) -> Dict[str, NDArray[np.float64]]:
    """Read an Excel interchange workbook (sheet ``process``): ``{"time": (N,) [s], "joints":
    (N, 6) [rad], "force": (N, 3) [N]}`` (the cutting force on the tool, robot base).
    ``joint_names`` are recognised as joint headers besides the defaults (S..T, q1.., A1..,
    J1..). InputFileError naming the sheet and cell (e.g. ``process!C7``)."""

def write_interchange(
    path: StrPath, time: ArrayLike, joints: ArrayLike, force: ArrayLike, joint_names: Optional[Sequence[str]] = None
) -> None:
    """Write an Excel interchange workbook (atomically): ``time`` (N,) [s] non-decreasing,
    ``joints`` (N, 6) [rad] (written in degrees), ``force`` (N, 3) [N]; headers ``time [s]``,
    ``<name> [deg]`` for ``joint_names`` (default S, L, U, R, B, T), ``Fx [N]``... ValueError for
    bad data."""

# ---- stiffness, modes, FRF -------------------------------------------------------------------

def stiffness_map(
    job_path: Optional[StrPath] = None,
    box_mm: Tuple[float, float, float, float, float, float] = (-500, 500, -500, 500, 0, 500),
    spacing_mm: float = 100,
    best_spin: Optional[int] = None,
) -> Dict[str, Any]:
    """The Eq. 15 stiffness map (``robomach stiffness-map``) of the box ``(xmin, xmax, ymin,
    ymax, zmin, zmax)`` [mm] in the table frame every ``spacing_mm`` [mm]; robot, cell and path
    settings of the job file ``job_path`` (default: the GP225 demo cell); ``best_spin``: the
    best of that many rotations about the tool axis per point.

    Returns ``points`` (P, 3) [m] table frame (x fastest, then y, then z), ``points_base``
    (P, 3) [m] robot base, ``stiffness`` (P, 3) [N/m] (K_x, K_y, K_z; NaN unless ok),
    ``status`` (P,) str ("ok", "out_of_limits", "unreachable"), ``q`` (P, 6) [rad], ``spin``
    (P,) [rad], ``counts`` (nx, ny, nz), ``seconds``. Runs with the GIL released.
    """

def modes(
    job_path: Optional[StrPath] = None,
    q_deg: Sequence[float] = (0, 30, 0, 0, -60, 0),
    links: Optional[str] = None,
    drives: Optional[str] = None,
    bandwidth_hz: Optional[float] = None,
    link_modes: Optional[int] = None,
) -> Dict[str, Any]:
    """Natural frequencies and mode shapes (Eq. 7, ``robomach modes``) at the controller joint
    values ``q_deg`` [deg].

    The model: robot, tool and ``[dynamics]`` of the job file ``job_path`` (default: the GP225
    preset, tool 300 mm), with ``links`` ("rigid" / "flexible"), ``drives`` ("brakes" /
    "computed-torque"), ``bandwidth_hz`` [Hz] and ``link_modes`` replacing its keys. Returns
    ``frequencies_hz`` (n,) [Hz], ``damping_ratios`` (n,) [-], ``tool_shapes`` (n, 3) [m per
    unit modal amplitude] (robot base), ``compliance_share`` (n,) [-] (share of the static tool
    compliance), ``shapes`` (n, n) (mass-normalised columns), ``coordinates`` (n names),
    ``description`` (lines). GIL released.
    """

def frf(
    job_path: Optional[StrPath] = None,
    q_deg: Sequence[float] = (0, 30, 0, 0, -60, 0),
    links: Optional[str] = None,
    drives: Optional[str] = None,
    bandwidth_hz: Optional[float] = None,
    link_modes: Optional[int] = None,
    f_min_hz: float = 1.0,
    f_max_hz: float = 200.0,
    points: int = 400,
    log: bool = False,
) -> Tuple[NDArray[np.float64], NDArray[np.complex128]]:
    """The 3x3 tool-point receptance (``robomach frf``) of the model of :func:`modes` at
    ``points`` frequencies from ``f_min_hz`` to ``f_max_hz`` [Hz] (logarithmic with ``log``).
    Returns ``(f, H)``: ``f`` (F,) [Hz], ``H`` (F, 3, 3) complex [m/N], ``H[k, i, j]`` the
    displacement along base axis i per unit force along base axis j. GIL released."""

# ---- the RoboDK planner ----------------------------------------------------------------------

def plan_speeds(
    moves: Sequence[Tuple[ArrayLike, float, bool]],
    frame_mm: ArrayLike,
    settings: Optional[StrPath] = None,
    program_dir: Optional[StrPath] = None,
) -> Dict[str, Any]:
    """The Digital-Model feed schedule of a path given move by move (RoboDK units).

    ``moves``: ``(pose, speed_mms, cutting)`` per move in program order: ``pose`` the (4, 4)
    tool pose [mm] in the reference frame (z from the spindle toward the tip, as RoboDK's
    targets; x fixes the spin), ``speed_mms`` the programmed speed [mm/s] (ignored unless
    cutting), ``cutting`` True for linear / circular moves. ``frame_mm``: the (4, 4) pose [mm]
    of the reference frame in the robot base; it becomes the cell's table (the workpiece at its
    origin). Robot, tool, material, cutting conditions and tolerance: ``settings`` (a
    robomach.toml), else ``robomach.toml`` in ``program_dir`` or one folder up, else the
    documented defaults (as ``robomach cam``).

    Returns ``speeds_mms`` (M,) [mm/s] (each cutting move at the smallest scheduled feed of its
    points; NaN for non-cutting moves), ``at_minimum_feed`` (M,) bool (the tool's minimum feed
    binds), ``before`` / ``after`` (deviation summaries with the programmed / scheduled speeds:
    ``points``, ``cutting_points``, ``ok``, ``near_singularity``, ``out_of_limits``,
    ``unreachable``, ``above_tolerance``, ``max_deviation_mm``, ``mean_deviation_mm``,
    ``max_abs_base_mm``, ``max_abs_part_mm``, ``sle_max_abs_mm``), ``process_time_s``
    (programmed, scheduled) [s], ``tolerance_mm``, ``settings`` (where they came from),
    ``notes``. GIL released.
    """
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

    def title(self) -> str: ...
    def source(self) -> str:
        """The job file path ("<dict>" for a dict job)."""
    def tolerance_mm(self) -> float:
        """Deviation tolerance [mm] (as written)."""
    def tolerance(self) -> float:
        """Deviation tolerance [m]."""
    def output_dir(self) -> str:
        """The job's ``[output] directory`` (what the CLI writes into without ``--out``)."""
    def robot(self) -> Robot:
        """The robot model (stiffness overrides applied)."""
    def notes(self) -> List[str]: ...
    def operations(self) -> List[Dict[str, Any]]:
        """Dicts: name, program (path), axial_depth_mm, radial_depth_mm, mode ("climb" /
        "conventional"), spindle_rpm, feed_mm_min (None: the program's feeds)."""
    def __reduce__(self) -> Tuple[Any, Tuple[Any, ...]]: ...

class Simulation:
    """The quasi-static prediction at every toolpath point (all operations in order), SI units.

    Arrays are new numpy arrays on each access: N rows, float64 unless noted. NaN marks values
    that do not exist at a point (joints where unreachable, deviations where no IK solution
    inside the limits, SLE where the tool does not cut). Picklable (the whole result, NaN kept).

    def index(self) -> NDArray[np.int64]:
        """Point index in the toolpath, (N,)."""
    def operation(self) -> NDArray[np.int64]:
        """Operation index (0-based, job order), (N,)."""
    def motion(self) -> NDArray[np.int64]:
        """Source motion index, (N,)."""
    def line(self) -> NDArray[np.int64]:
        """Source program line (1-based), (N,)."""
    def cutting(self) -> NDArray[np.bool_]:
        """Whether the tool cuts at the point, (N,)."""
    def status(self) -> NDArray[np.int8]:
        """Status codes, (N,): index into ``STATUS_NAMES`` (0 ok, 1 near_singularity,
        2 out_of_limits, 3 unreachable)."""
    def position_part(self) -> NDArray[np.float64]:
        """Nominal tool tip in the workpiece frame [m], (N, 3)."""
    def position_base(self) -> NDArray[np.float64]:
        """Nominal tool tip in the robot base [m], (N, 3)."""
        """Controller joint values [rad], (N, 6); NaN where unreachable."""
    def configuration(self) -> List[str]:
        """IK branch per point ("front/up/noflip", ...; "" where unreachable)."""
    def singularity(self) -> NDArray[np.float64]:
        """Singularity proximity: wrist [rad], elbow [rad], shoulder [m], (N, 3)."""
    def force_base_mean(self) -> NDArray[np.float64]:
        """Period-mean cutting force on the tool in the robot base [N], (N, 3)."""
    def force_base_peak(self) -> NDArray[np.float64]:
        """Per-axis signed peak cutting force over a tooth period [N], (N, 3)."""
    def deviation_base_mean(self) -> NDArray[np.float64]:
        """Period-mean tool-tip deviation in the robot base [m], (N, 3)."""
    def deviation_base_peak(self) -> NDArray[np.float64]:
        """Per-axis signed peak deviation over a tooth period, robot base [m], (N, 3)."""
    def deviation_peak(self) -> NDArray[np.float64]:
        """Same as ``deviation_base_peak`` [m], (N, 3)."""
    def deviation_part_mean(self) -> NDArray[np.float64]:
        """Period-mean deviation in the workpiece frame [m], (N, 3)."""
    def deviation_part_peak(self) -> NDArray[np.float64]:
        """Per-axis signed peak deviation in the workpiece frame [m], (N, 3)."""
    def peak_norm(self) -> NDArray[np.float64]:
        """Largest deviation magnitude over the tooth period [m], (N,)."""
    def sle(self) -> NDArray[np.float64]:
        """Surface location error normal to the feed [m] (positive = overcut), (N,)."""
    def wall_normal_mean(self) -> NDArray[np.float64]:
        """Period-mean deviation along the wall normal [m] (positive = overcut), (N,)."""
    def feed(self) -> Optional[NDArray[np.float64]]:
        """Programmed feed [m/s], (N,); None when the job has Excel-interchange operations."""
    def summary(self) -> Dict[str, Any]:
        """The max/mean table in SI (m): int counts points, cutting_points, ok,
        near_singularity, out_of_limits, unreachable, above_tolerance; (x, y, z) tuples
        base_max_abs, base_mean_abs, part_max_abs, part_mean_abs (max over points of the peak,
        mean of the period mean); floats base_max_norm, base_mean_norm, part_max_norm,
        part_mean_norm (period-mean magnitude), sle_max_abs, sle_mean_abs."""
    def warnings(self) -> List[str]: ...
    def model_seconds(self) -> float:
        """Wall-clock seconds of the model stages (the CLI's "model time")."""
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

    def initial(self) -> Dict[str, Any]: ...
    def published(self) -> Optional[Dict[str, Any]]:
        """Eq. 16 + maps placement, Eq. 17 schedule; None when no feasible placement."""
    def robomach(self) -> Dict[str, Any]:
        """Model-based placement, linear-force schedule."""
    def plans(self) -> List[Dict[str, Any]]:
        """initial, published (if any), robomach."""
    def compensation(self) -> Optional[Dict[str, Any]]:
        """iterations, converged, max_residual [m], points (N, 3) commanded positions [m, part
        frame]; None when ``[optimize] compensate = false``."""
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
