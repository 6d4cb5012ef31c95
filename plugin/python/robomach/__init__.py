"""robomach: the Digital-Model of a machining robot, from Python.

The core is Rust (``robomach._native``); this package re-exports it and adds the CAM-chain
adapters (:mod:`robomach.robodk_post`) and batch runs on a Dask cluster (:mod:`robomach.batch`).
SI units throughout: m, rad, N, s (job files keep their mm, deg, mm/min; the RoboDK adapter
speaks RoboDK's mm and deg).

Jobs run through the same library functions as the ``robomach`` CLI::

    job = robomach.Job.from_toml("samples/jobs/bracket.toml")
    sim = robomach.simulate(job)                 # sim.deviation_base_mean: (N, 3) [m]
    robomach.write_simulation_outputs(job, sim, "out")   # = robomach simulate --out out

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
    STATUS_NAMES,
    InputFileError,
    Job,
    JobError,
    ModelError,
    Optimization,
    Robot,
    RobomachError,
    Simulation,
    UrdfError,
    __version__,
    optimize,
    simulate,
    write_optimize_outputs,
    write_simulation_outputs,
)

__all__ = [
    "IK_BRANCH_LABELS",
    "PARALLEL_MIN_POSES",
    "STATUS_NAMES",
    "InputFileError",
    "Job",
    "JobError",
    "ModelError",
    "Optimization",
    "Robot",
    "RobomachError",
    "Simulation",
    "UrdfError",
    "__version__",
    "optimize",
    "simulate",
    "write_optimize_outputs",
    "write_simulation_outputs",
]
