"""Typed stubs of the robomach extension module (Rust, pyo3). SI units: m, rad, N, s.

Array arguments take anything numpy converts to float64 (C-contiguous float64 arrays are used
without a copy). Batched methods accept one record or a batch with any leading shape, e.g.
joints ``(6,)`` or ``(N, 6)``, poses ``(4, 4)`` or ``(N, 4, 4)``, and return the same leading
shape. The loops run with the GIL released, in parallel (rayon; ``RAYON_NUM_THREADS``) for
batches of at least ``PARALLEL_MIN_POSES`` poses.
"""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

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
