"""robomach: the Digital-Model of a machining robot, from Python.

The core is Rust (``robomach._native``); this package re-exports it and adds the CAM-chain
adapters (:mod:`robomach.robodk_post`). SI units throughout: m, rad, N, s (the RoboDK adapter
speaks RoboDK's mm and deg).

>>> import numpy as np, robomach
>>> robot = robomach.Robot.preset("gp225")
>>> tool = np.eye(4); tool[2, 3] = 0.300          # tool tip 300 mm beyond the flange
>>> q = np.radians([0, 30, 0, 0, -60, 0])
>>> robot.fk(q, tool)[:3, 3].round(4)             # tool tip [m] in the robot base
array([2.1109, 0.    , 0.7432])
"""

from ._native import (
    IK_BRANCH_LABELS,
    PARALLEL_MIN_POSES,
    InputFileError,
    JobError,
    ModelError,
    Robot,
    RobomachError,
    UrdfError,
    __version__,
)

__all__ = [
    "IK_BRANCH_LABELS",
    "PARALLEL_MIN_POSES",
    "InputFileError",
    "JobError",
    "ModelError",
    "Robot",
    "RobomachError",
    "UrdfError",
    "__version__",
]
