"""RoboDK adapter: turns any RoboDK post processor into an optimizing one.

A RoboDK post processor is a Python class ``RobotPost`` whose methods RoboDK calls in program
order (``ProgStart``, ``setFrame``, ``setTool``, ``setSpeed``, ``MoveJ``, ``MoveL``, ``MoveC``,
..., ``ProgFinish``) and finally ``ProgSave(folder, progname, ask_user, show_result)``, which
writes the program files. :func:`optimizing_post` wraps such a vendor class:

1. every call of the RoboDK post API (:data:`RECORDED_METHODS`) is recorded, in order, with its
   arguments; nothing reaches the vendor post before ``ProgSave``;
2. at ``ProgSave`` the *planner* is called once on the recorded moves (:class:`Move`: poses as
   4x4 numpy arrays in mm, joints in deg, the speed, frame and tool in force) and returns a
   :class:`Plan`: one speed [mm/s] per move (``None`` keeps the program's own) and optionally a
   new pose of the reference frame (the re-placed workpiece);
3. the calls are replayed to the vendor post in the original order. A ``setSpeed`` is sent only
   where the scheduled speed changes: a recorded ``setSpeed`` is replaced in place by the
   schedule of the move that follows it (dropped if that changes nothing), and a ``setSpeed`` is
   inserted before a move whose scheduled speed differs from the one last sent. With a new frame
   every ``setFrame`` is sent with the new pose (one is inserted before the first move if the
   program had none). Everything else is sent unchanged;
4. the vendor's own ``ProgSave`` runs with the original arguments.

So with a planner that keeps every speed (:func:`keep_speeds_planner`) the vendor writes exactly
the program it writes unwrapped.

:func:`digital_model_planner` is robomach's planner: the Digital-Model feed schedule of the
recorded path (:func:`robomach.plan_speeds`, the schedule ``robomach cam`` writes), with the
cell, tool, material and tolerance of a ``robomach.toml``. Any callable with the :class:`Planner`
signature works too; :func:`scale_speeds_planner_for_tests` is a trivial planner for tests only.

Units: RoboDK's (mm, deg, mm/s, deg/s, mm/s^2, ms).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Callable, Dict, List, Optional, Protocol, Sequence, Tuple, Union

import numpy as np

__all__ = [
    "RECORDED_METHODS",
    "Call",
    "Move",
    "Plan",
    "Planner",
    "ProgramInfo",
    "optimizing_post",
    "keep_speeds_planner",
    "digital_model_planner",
    "digital_model_speeds",
    "DigitalModelPlanner",
    "scale_speeds_planner_for_tests",
    "pose_to_numpy",
    "numpy_to_pose",
    "load_planner",
    "extract_moves",
    "replay_calls",
]

#: The RoboDK post API methods that are recorded and replayed (those the vendor class has).
#: Signatures as in RoboDK's post template: ``ProgStart(progname, new_page=False)``,
#: ``ProgFinish(progname, new_page=False)``, ``ProgSave(folder, progname, ask_user=False,
#: show_result=False)``, ``MoveJ(pose, joints, conf_RLF=None)``, ``MoveL(pose, joints,
#: conf_RLF=None)``, ``MoveC(pose1, joints1, pose2, joints2, conf_RLF_1=None, conf_RLF_2=None)``,
#: ``setFrame(pose, frame_id=None, frame_name=None)``, ``setTool(pose, tool_id=None,
#: tool_name=None)``, ``Pause(time_ms)``, ``setSpeed(speed_mms)``, ``setAcceleration(accel_mmss)``,
#: ``setSpeedJoints(speed_degs)``, ``setAccelerationJoints(accel_degss)``,
#: ``setZoneData(zone_mm)``, ``setDO(io_var, io_value)``, ``waitDI(io_var, io_value,
#: timeout_ms=-1)``, ``RunCode(code, is_function_call=False)``, ``RunMessage(message,
#: iscomment=False)``, ``addline(newline)``, ``addlog(newline)``. ``ProgSendRobot`` (after
#: ``ProgSave``) and anything else go straight to the vendor post.
RECORDED_METHODS: Tuple[str, ...] = (
    "ProgStart",
    "ProgFinish",
    "MoveJ",
    "MoveL",
    "MoveC",
    "setFrame",
    "setTool",
    "Pause",
    "setSpeed",
    "setAcceleration",
    "setSpeedJoints",
    "setAccelerationJoints",
    "setZoneData",
    "setDO",
    "setAO",
    "waitDI",
    "RunCode",
    "RunMessage",
    "addline",
    "addlog",
)

_MOVES = ("MoveJ", "MoveL", "MoveC")


@dataclasses.dataclass(frozen=True)
class Call:
    """One recorded call of the post API: method name and arguments as RoboDK passed them."""

    name: str
    args: Tuple[Any, ...]
    kwargs: Dict[str, Any]


@dataclasses.dataclass(frozen=True)
class Move:
    """One recorded motion with the program state in force when it was called.

    Poses are 4x4 homogeneous matrices in mm as numpy float64 arrays (``None`` where RoboDK
    passed none, e.g. a joint move without a Cartesian target), in the active reference frame;
    joints are the robot's joint values in deg (RoboDK passes external axes after the six).
    """

    #: Position among the moves (0-based); the index into :attr:`Plan.speeds_mms`.
    index: int
    #: Position in the recorded call list.
    call_index: int
    #: ``"MoveJ"``, ``"MoveL"`` or ``"MoveC"``.
    kind: str
    #: Target pose [mm] (for ``MoveC`` the end point ``pose2``).
    pose: Optional[np.ndarray]
    #: Target joints [deg] (for ``MoveC`` the end point ``joints2``).
    joints: Optional[np.ndarray]
    #: ``MoveC`` only: the intermediate point ``pose1`` [mm] and ``joints1`` [deg].
    via_pose: Optional[np.ndarray]
    via_joints: Optional[np.ndarray]
    #: RoboDK's configuration flags ``[rear, lower arm, flip]`` of the target, if given.
    conf_rlf: Optional[Tuple[float, ...]]
    #: Linear speed in force [mm/s] (last ``setSpeed``), ``None`` before any.
    speed_mms: Optional[float]
    #: Joint speed in force [deg/s] (last ``setSpeedJoints``), ``None`` before any.
    speed_joints_degs: Optional[float]
    #: Linear acceleration in force [mm/s^2], ``None`` before any.
    acceleration_mmss: Optional[float]
    #: Zone (blending radius) in force [mm], ``None`` before any.
    zone_mm: Optional[float]
    #: Reference frame in force: pose [mm] in the robot base, id, name (``None`` before any).
    frame: Optional[np.ndarray]
    frame_id: Any
    frame_name: Optional[str]
    #: Tool in force: flange-to-TCP pose [mm], id, name (``None`` before any).
    tool: Optional[np.ndarray]
    tool_id: Any
    tool_name: Optional[str]
    #: Program the move belongs to (last ``ProgStart`` name).
    program: Optional[str]


@dataclasses.dataclass(frozen=True)
class ProgramInfo:
    """What the planner is told about the program besides its moves."""

    #: ``progname`` and ``folder`` of the ``ProgSave`` call.
    name: str
    folder: str
    #: Names passed to ``ProgStart`` (main program first), in call order.
    programs: Tuple[str, ...]
    #: The post's ``ROBOT_NAME`` / ``ROBOT_POST`` attributes if it has them.
    robot_name: Optional[str]
    post_name: str
    #: Every recorded call, in order (for planners that need more than the moves).
    calls: Tuple[Call, ...]


@dataclasses.dataclass(frozen=True)
class Plan:
    """A planner's answer.

    ``speeds_mms[k]`` is the linear speed [mm/s] move ``k`` is to run at, or ``None`` to keep the
    program's own speed (the usual answer for joint moves). ``frame`` is a new 4x4 pose [mm] of
    the reference frame in the robot base (the re-placed workpiece), or ``None`` to keep it.
    """

    speeds_mms: Sequence[Optional[float]]
    frame: Optional[np.ndarray] = None


class Planner(Protocol):
    """The planner callable: ``planner(moves, program) -> Plan``.

    ``moves`` are the recorded motions in program order, ``program`` the :class:`ProgramInfo`.
    It returns a :class:`Plan`, or just the sequence of per-move speeds [mm/s] (``None`` entries
    keep the program's speed); its length must equal ``len(moves)``. It must not call the post.
    """

    def __call__(self, moves: Sequence[Move], program: ProgramInfo) -> Union[Plan, Sequence[Optional[float]]]: ...


def pose_to_numpy(pose: Any) -> Optional[np.ndarray]:
    """A RoboDK ``Mat`` (or anything 4x4 array-like) as a (4, 4) float64 array [mm]; ``None`` stays ``None``."""
    if pose is None:
        return None
    rows = getattr(pose, "rows", pose)  # robodk.robomath.Mat keeps its rows in .rows
    a = np.array(rows, dtype=np.float64)
    if a.shape != (4, 4):
        raise ValueError(f"expected a 4x4 pose, got shape {a.shape}")
    return a


def numpy_to_pose(a: np.ndarray) -> Any:
    """A (4, 4) array [mm] as a RoboDK ``robodk.robomath.Mat`` (what vendor posts expect)."""
    from robodk import robomath  # imported here: robomach works without robodk installed

    a = np.asarray(a, dtype=np.float64)
    if a.shape != (4, 4):
        raise ValueError(f"expected a 4x4 pose, got shape {a.shape}")
    return robomath.Mat(a.tolist())


def _joints(j: Any) -> Optional[np.ndarray]:
    if j is None:
        return None
    rows = getattr(j, "rows", None)  # RoboDK may pass joints as a 1-column Mat
    if rows is not None:
        return np.array(rows, dtype=np.float64).reshape(-1)
    return np.array(list(j), dtype=np.float64).reshape(-1)


def _bound_args(name: str, args: Tuple[Any, ...], kwargs: Dict[str, Any], params: Sequence[str]) -> List[Any]:
    """Positional view of a recorded call: ``params`` filled from args, then kwargs, else None."""
    out: List[Any] = []
    for i, p in enumerate(params):
        if i < len(args):
            out.append(args[i])
        else:
            out.append(kwargs.get(p))
    return out


def _conf(c: Any) -> Optional[Tuple[float, ...]]:
    if c is None:
        return None
    rows = getattr(c, "rows", None)
    values = np.array(rows if rows is not None else list(c), dtype=np.float64).reshape(-1)
    return tuple(float(v) for v in values)


def extract_moves(calls: Sequence[Call]) -> List[Move]:
    """The moves of a recorded call list with the state in force at each."""
    state: Dict[str, Any] = dict(
        speed_mms=None,
        speed_joints_degs=None,
        acceleration_mmss=None,
        zone_mm=None,
        frame=None,
        frame_id=None,
        frame_name=None,
        tool=None,
        tool_id=None,
        tool_name=None,
        program=None,
    )
    moves: List[Move] = []
    for ci, c in enumerate(calls):
        n = c.name
        if n == "setSpeed":
            state["speed_mms"] = float(_bound_args(n, c.args, c.kwargs, ["speed_mms"])[0])
        elif n == "setSpeedJoints":
            state["speed_joints_degs"] = float(_bound_args(n, c.args, c.kwargs, ["speed_degs"])[0])
        elif n == "setAcceleration":
            state["acceleration_mmss"] = float(_bound_args(n, c.args, c.kwargs, ["accel_mmss"])[0])
        elif n == "setZoneData":
            state["zone_mm"] = float(_bound_args(n, c.args, c.kwargs, ["zone_mm"])[0])
        elif n == "setFrame":
            pose, fid, fname = _bound_args(n, c.args, c.kwargs, ["pose", "frame_id", "frame_name"])
            state.update(frame=pose_to_numpy(pose), frame_id=fid, frame_name=fname)
        elif n == "setTool":
            pose, tid, tname = _bound_args(n, c.args, c.kwargs, ["pose", "tool_id", "tool_name"])
            state.update(tool=pose_to_numpy(pose), tool_id=tid, tool_name=tname)
        elif n == "ProgStart":
            progname, new_page = _bound_args(n, c.args, c.kwargs, ["progname", "new_page"])
            if not new_page:
                state["program"] = progname
        elif n in ("MoveJ", "MoveL"):
            pose, joints, conf = _bound_args(n, c.args, c.kwargs, ["pose", "joints", "conf_RLF"])
            moves.append(
                Move(
                    index=len(moves),
                    call_index=ci,
                    kind=n,
                    pose=pose_to_numpy(pose),
                    joints=_joints(joints),
                    via_pose=None,
                    via_joints=None,
                    conf_rlf=_conf(conf),
                    **state,
                )
            )
        elif n == "MoveC":
            p1, j1, p2, j2, _c1, c2 = _bound_args(
                n, c.args, c.kwargs, ["pose1", "joints1", "pose2", "joints2", "conf_RLF_1", "conf_RLF_2"]
            )
            moves.append(
                Move(
                    index=len(moves),
                    call_index=ci,
                    kind=n,
                    pose=pose_to_numpy(p2),
                    joints=_joints(j2),
                    via_pose=pose_to_numpy(p1),
                    via_joints=_joints(j1),
                    conf_rlf=_conf(c2),
                    **state,
                )
            )
    return moves


def _normalize_plan(result: Any, n_moves: int) -> Plan:
    plan = result if isinstance(result, Plan) else Plan(speeds_mms=list(result))
    speeds = list(plan.speeds_mms)
    if len(speeds) != n_moves:
        raise ValueError(f"the planner returned {len(speeds)} speeds for {n_moves} moves")
    for k, v in enumerate(speeds):
        if v is not None and not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v) and v > 0):
            raise ValueError(f"the planner's speed for move {k} must be a finite number > 0 mm/s or None, got {v!r}")
    frame = None if plan.frame is None else pose_to_numpy(plan.frame)
    return Plan(speeds_mms=[None if v is None else float(v) for v in speeds], frame=frame)


def _same_speed(a: Optional[float], b: Optional[float]) -> bool:
    if a is None or b is None:
        return a is b
    return abs(a - b) <= 1e-12 * max(abs(a), abs(b))


def replay_calls(calls: Sequence[Call], moves: Sequence[Move], plan: Plan) -> List[Call]:
    """The call list sent to the vendor post (see the module documentation for the rules)."""
    move_at = {m.call_index: m for m in moves}
    # The move each call is followed by (for a recorded setSpeed: whose schedule it carries).
    next_move: List[Optional[Move]] = [None] * len(calls)
    upcoming: Optional[Move] = None
    for ci in range(len(calls) - 1, -1, -1):
        if ci in move_at:
            upcoming = move_at[ci]
        next_move[ci] = upcoming
    new_frame = None if plan.frame is None else numpy_to_pose(plan.frame)
    has_set_frame = any(c.name == "setFrame" for c in calls)
    out: List[Call] = []
    program_speed: Optional[float] = None  # the speed the original program has in force
    sent: Optional[float] = None  # the speed last sent to the vendor post
    frame_inserted = False
    for ci, c in enumerate(calls):
        if c.name == "setSpeed":
            program_speed = float(_bound_args(c.name, c.args, c.kwargs, ["speed_mms"])[0])
            m = next_move[ci]
            scheduled = None if m is None else plan.speeds_mms[m.index]
            if scheduled is None:
                out.append(c)  # the program's own line, unchanged
                sent = program_speed
            elif not _same_speed(scheduled, sent):
                out.append(Call("setSpeed", (scheduled,), {}))
                sent = scheduled
            continue
        if c.name == "setFrame" and new_frame is not None:
            _, fid, fname = _bound_args(c.name, c.args, c.kwargs, ["pose", "frame_id", "frame_name"])
            out.append(Call("setFrame", (new_frame, fid, fname), {}))
            continue
        if ci in move_at:
            m = move_at[ci]
            if new_frame is not None and not has_set_frame and not frame_inserted:
                out.append(Call("setFrame", (new_frame, None, "robomach"), {}))
                frame_inserted = True
            target = plan.speeds_mms[m.index]
            if target is None:
                target = program_speed
            if target is not None and not _same_speed(target, sent):
                out.append(Call("setSpeed", (target,), {}))
                sent = target
        out.append(c)
    return out


def keep_speeds_planner(moves: Sequence[Move], program: ProgramInfo) -> Plan:
    """A planner that changes nothing (the wrapped post writes what the vendor post writes)."""
    return Plan(speeds_mms=[None] * len(moves))


class DigitalModelPlanner:
    """robomach's planner (a :class:`Planner`): the Digital-Model feed schedule of the recorded path.

    The moves with a Cartesian target go to :func:`robomach.plan_speeds` in program order, their
    poses in the reference frame in force (all of them must share one; no ``setFrame``: the
    robot base): ``MoveL`` as one cutting move, ``MoveC`` as two cutting moves (its via point,
    then its end point, both at the speed in force) whose smaller scheduled speed is the
    ``MoveC``'s (a controller runs one speed per arc), ``MoveJ`` as a non-cutting move (a
    ``MoveJ`` without a pose is left out). The reference frame becomes the cell's table, so the
    path is where RoboDK has it; robot, tool, material, cutting conditions and tolerance come
    from ``settings`` (a ``robomach.toml``), else the ``robomach.toml`` in the program folder
    (``ProgSave``'s ``folder``) or the folder above, else robomach's documented defaults (the
    GP225 demo cell, an R390 D16 tool in Al 7075-T6). The RoboDK tool (``setTool``) is not
    used: the settings' tool is the one cutting.

    Returns a :class:`Plan` with the scheduled speed [mm/s] of every ``MoveL`` / ``MoveC`` and
    ``None`` for the joint moves. ``last_result`` keeps the full answer of the last call (the
    per-move speeds, the deviation summaries before and after, the process times; see
    :func:`robomach.plan_speeds`). A program with fewer than two Cartesian moves or no cutting
    move is left as it is.
    """

    def __init__(self, settings: Union[None, str, "os.PathLike[str]"] = None) -> None:
        #: The settings file given (None: looked up beside the program, else the defaults).
        self.settings = None if settings is None else os.fspath(settings)
        #: The dict :func:`robomach.plan_speeds` returned at the last call (None before any).
        self.last_result: Optional[Dict[str, Any]] = None

    def __call__(self, moves: Sequence[Move], program: ProgramInfo) -> Plan:
        from ._native import plan_speeds  # the extension module (not needed by the recorder)

        frames = [m.frame for m in moves if m.pose is not None or m.via_pose is not None]
        frame = next((f for f in frames if f is not None), None)
        frame = np.eye(4) if frame is None else frame
        for f in frames:
            if not np.array_equal(np.eye(4) if f is None else f, frame):
                raise ValueError("digital_model_planner: the moves are in different reference frames: expected one")
        entries: List[Tuple[np.ndarray, float, bool]] = []
        owner: List[int] = []  # the move each entry belongs to
        for m in moves:
            if m.pose is None:
                continue
            cutting = m.kind in ("MoveL", "MoveC")
            if cutting and m.speed_mms is None:
                raise ValueError(f"digital_model_planner: move {m.index} ({m.kind}) comes before any setSpeed: expected a speed")
            speed = float(m.speed_mms) if cutting and m.speed_mms is not None else 0.0
            if m.kind == "MoveC" and m.via_pose is not None:
                entries.append((m.via_pose, speed, True))
                owner.append(m.index)
            entries.append((m.pose, speed, cutting))
            owner.append(m.index)
        if len(entries) < 2 or not any(c for _, _, c in entries):
            self.last_result = None
            return Plan(speeds_mms=[None] * len(moves))
        result = plan_speeds(entries, frame, settings=self.settings, program_dir=program.folder or None)
        self.last_result = result
        speeds: List[Optional[float]] = [None] * len(moves)
        for k, v in zip(owner, result["speeds_mms"]):
            if moves[k].kind == "MoveJ" or not math.isfinite(v):
                continue
            speeds[k] = float(v) if speeds[k] is None else min(speeds[k], float(v))
        return Plan(speeds_mms=speeds)


def digital_model_planner(settings: Union[None, str, "os.PathLike[str]"] = None) -> DigitalModelPlanner:
    """robomach's Digital-Model planner for :func:`optimizing_post` (see :class:`DigitalModelPlanner`).

    ``settings``: a ``robomach.toml`` (default: the one beside the program, else the defaults).
    """
    return DigitalModelPlanner(settings)


def digital_model_speeds(moves: Sequence[Move], program: ProgramInfo) -> Plan:
    """:func:`digital_model_planner` with the settings looked up beside the program, as a plain
    :class:`Planner` function (what ``load_planner`` and the RoboDK adapter's
    ``ROBOMACH_PLANNER=robomach.robodk_post:digital_model_speeds`` name)."""
    return DigitalModelPlanner()(moves, program)


def scale_speeds_planner_for_tests(factor: float) -> Planner:
    """FOR TESTS ONLY, not a process plan: every linear/circular move at ``factor`` times the
    program's speed in force (joint moves and moves before any ``setSpeed`` keep theirs)."""

    def planner(moves: Sequence[Move], program: ProgramInfo) -> Plan:
        return Plan(
            speeds_mms=[
                None if (m.kind == "MoveJ" or m.speed_mms is None) else m.speed_mms * factor for m in moves
            ]
        )

    return planner


def _recorder(name: str) -> Callable[..., Any]:
    def method(self: Any, *args: Any, **kwargs: Any) -> Any:
        if getattr(self, "_robomach_replaying", True):
            # Replay (or a call made by the vendor post itself): straight to the vendor.
            return getattr(super(self._robomach_class, self), name)(*args, **kwargs)
        self._robomach_calls.append(Call(name, tuple(args), dict(kwargs)))
        return None

    method.__name__ = name
    method.__qualname__ = name
    method.__doc__ = f"Recorded; sent to the vendor post's {name} at ProgSave (robomach)."
    return method


def optimizing_post(vendor_post: type, planner: Planner = keep_speeds_planner, *, name: Optional[str] = None) -> type:
    """A subclass of the RoboDK post class ``vendor_post`` whose program is planned before it is written.

    The returned class takes the vendor's constructor arguments. Calls of
    :data:`RECORDED_METHODS` are recorded until ``ProgSave``, which calls
    ``planner(moves, program)`` once, replays the calls to the vendor post with the scheduled
    speeds (see the module documentation) and then runs the vendor's ``ProgSave``. The recorded
    calls, moves and plan stay available as ``recorded_calls``, ``recorded_moves`` and
    ``last_plan`` after ``ProgSave``.
    """
    if not isinstance(vendor_post, type):
        raise TypeError("optimizing_post expects the vendor's RobotPost class")
    if not callable(getattr(vendor_post, "ProgSave", None)):
        raise TypeError(f"{vendor_post.__name__} has no ProgSave method: not a RoboDK post class")

    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        self._robomach_calls = []
        self._robomach_replaying = False
        self.recorded_calls = ()
        self.recorded_moves = ()
        self.last_plan = None
        vendor_post.__init__(self, *args, **kwargs)

    def ProgSave(self: Any, folder: str, progname: str, ask_user: bool = False, show_result: bool = False) -> Any:
        calls = tuple(self._robomach_calls)
        moves = extract_moves(calls)
        info = ProgramInfo(
            name=progname,
            folder=folder,
            programs=tuple(
                _bound_args(c.name, c.args, c.kwargs, ["progname", "new_page"])[0]
                for c in calls
                if c.name == "ProgStart" and not _bound_args(c.name, c.args, c.kwargs, ["progname", "new_page"])[1]
            ),
            robot_name=getattr(self, "ROBOT_NAME", None) or None,
            post_name=vendor_post.__name__ if getattr(self, "ROBOT_POST", None) in (None, "") else str(self.ROBOT_POST),
            calls=calls,
        )
        plan = _normalize_plan(planner(moves, info), len(moves))
        replay = replay_calls(calls, moves, plan)
        self.recorded_calls, self.recorded_moves, self.last_plan = calls, tuple(moves), plan
        self._robomach_calls = []
        self._robomach_replaying = True
        try:
            for c in replay:
                getattr(vendor_post, c.name)(self, *c.args, **c.kwargs)
            return vendor_post.ProgSave(self, folder, progname, ask_user, show_result)
        finally:
            self._robomach_replaying = False

    def ProgSendRobot(self: Any, *args: Any, **kwargs: Any) -> Any:
        # after ProgSave: straight to the vendor, its own addline/addlog calls included
        self._robomach_replaying = True
        try:
            return vendor_post.ProgSendRobot(self, *args, **kwargs)
        finally:
            self._robomach_replaying = False

    ns: Dict[str, Any] = {
        "__init__": __init__,
        "ProgSave": ProgSave,
        "__doc__": f"{vendor_post.__name__} with robomach's speed planning (see robomach.robodk_post).",
        "__module__": getattr(vendor_post, "__module__", __name__),
    }
    if callable(getattr(vendor_post, "ProgSendRobot", None)):
        ns["ProgSendRobot"] = ProgSendRobot
    for m in RECORDED_METHODS:
        if callable(getattr(vendor_post, m, None)):
            ns[m] = _recorder(m)
    cls = type(name or vendor_post.__name__, (vendor_post,), ns)
    cls._robomach_class = cls
    return cls


def load_planner(spec: str) -> Planner:
    """The planner named ``"module:attribute"`` (e.g. ``"robomach.robodk_post:keep_speeds_planner"``);
    how the RoboDK stub post picks its planner (``ROBOMACH_PLANNER``)."""
    import importlib

    module, sep, attr = spec.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"planner: expected \"module:attribute\", got {spec!r}")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    if not callable(obj):
        raise TypeError(f"planner {spec!r} is not callable")
    return obj
