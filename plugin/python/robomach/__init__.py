"""robomach: the Digital-Model of a machining robot, from Python.

The core is Rust (``robomach._native``); this package re-exports it and adds the CAM-chain
adapters (:mod:`robomach.robodk_post`) and batch runs on a Dask cluster (:mod:`robomach.batch`).
SI units throughout: m, rad, N, s (job files keep their mm, deg, mm/min; the RoboDK adapter and
:func:`plan_speeds` speak RoboDK's mm and deg).

- :class:`Robot`: kinematics, Jacobians, compliance, IK (vectorized over numpy batches);
- :func:`read_program` -> :class:`Program`: robot and NC programs of every dialect, rewritten
  offline (:meth:`Program.rewrite`, :meth:`Program.write`: ``robomach rewrite``);
- :func:`read_interchange`, :func:`write_interchange`: the Excel interchange workbook;
- :func:`stiffness_map`, :func:`modes`, :func:`frf`: ``robomach stiffness-map``, ``modes``,
  ``frf`` as arrays;
- :func:`plan_speeds`: the Digital-Model feed schedule of a recorded path (the RoboDK planner,
  :func:`robomach.robodk_post.digital_model_planner`).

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
    Program,
    Optimization,
    Robot,
    RobomachError,
    Simulation,
    UrdfError,
    __version__,
    frf,
    modes,
    plan_speeds,
    read_interchange,
    read_program,
    stiffness_map,
    write_interchange,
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
    "Program",
    "Optimization",
    "Robot",
    "RobomachError",
    "Simulation",
    "UrdfError",
    "__version__",
    "frf",
    "modes",
    "plan_speeds",
    "read_interchange",
    "read_program",
    "stiffness_map",
    "write_interchange",
    "optimize",
    "simulate",
    "write_optimize_outputs",
    "write_simulation_outputs",
]
