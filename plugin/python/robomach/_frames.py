"""pandas views of robomach results (imported only by ``Simulation.to_pandas``)."""

import numpy as np


def _pandas():
    try:
        import pandas
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "Simulation.to_pandas() needs pandas, which is not installed: pip install pandas"
        ) from e
    return pandas


def simulation_frame(sim):
    """One row per point; the points CSV's columns, in SI units (m, rad, N) instead of mm/deg.

    Columns: index, operation, motion, line, cutting, status (names), x/y/z part [m],
    x/y/z base [m], q1..q6 [rad], configuration, wrist/elbow singularity [rad], shoulder
    singularity [m], Fx/Fy/Fz mean and peak [N], dx/dy/dz base/part mean/peak [m], |d| mean [m],
    |d| peak [m], SLE [m], wall-normal mean [m], and feed [m/s] when the job has one.
    """
    pd = _pandas()
    from ._native import STATUS_NAMES

    cols = {
        "index": sim.index,
        "operation": sim.operation,
        "motion": sim.motion,
        "line": sim.line,
        "cutting": sim.cutting,
        "status": pd.Categorical.from_codes(sim.status, categories=list(STATUS_NAMES)),
    }
    for name, a in (("part", sim.position_part), ("base", sim.position_base)):
        for k, ax in enumerate("xyz"):
            cols[f"{ax} {name} [m]"] = a[:, k]
    q = sim.joints
    for j in range(6):
        cols[f"q{j + 1} [rad]"] = q[:, j]
    cols["configuration"] = sim.configuration
    s = sim.singularity
    cols["wrist singularity [rad]"] = s[:, 0]
    cols["elbow singularity [rad]"] = s[:, 1]
    cols["shoulder singularity [m]"] = s[:, 2]
    for what, a in (("mean", sim.force_base_mean), ("peak", sim.force_base_peak)):
        for k, ax in enumerate("xyz"):
            cols[f"F{ax} {what} [N]"] = a[:, k]
    for frame, what, a in (
        ("base", "mean", sim.deviation_base_mean),
        ("base", "peak", sim.deviation_base_peak),
        ("part", "mean", sim.deviation_part_mean),
        ("part", "peak", sim.deviation_part_peak),
    ):
        for k, ax in enumerate("xyz"):
            cols[f"d{ax} {frame} {what} [m]"] = a[:, k]
    cols["|d| mean [m]"] = np.linalg.norm(sim.deviation_base_mean, axis=1)
    cols["|d| peak [m]"] = sim.peak_norm
    cols["SLE [m]"] = sim.sle
    cols["wall-normal mean [m]"] = sim.wall_normal_mean
    feed = sim.feed
    if feed is not None:
        cols["feed [m/s]"] = feed
    return pd.DataFrame(cols)
