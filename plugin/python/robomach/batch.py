"""Many robomach jobs on an existing Dask cluster (``dask.distributed``).

Nothing here schedules: every job is one task submitted to the client you pass, and the results
are gathered in the order of the jobs. Each worker loads its job itself (``Job.from_toml`` of a
path, or ``Job.from_dict`` of a dict), so only the small job descriptions travel to the workers
and only the results travel back (``Simulation`` objects are picklable).

A local run::

    from dask.distributed import Client, LocalCluster
    from robomach.batch import map_jobs, simulate_summary

    with LocalCluster(n_workers=4, threads_per_worker=1) as cluster, Client(cluster) as client:
        summaries = map_jobs(client, ["a.toml", "b.toml"])       # list of summary dicts

A real cluster: ``client = Client("tcp://scheduler:8786")``. The job files, the programs they
name (and ``base_dir`` of dict jobs) must be readable at the same paths on every worker (a shared
file system), and the workers need the same ``robomach`` wheel installed.

Each model run uses rayon's threads inside its worker process; with ``threads_per_worker=1`` and
one worker per core, set ``RAYON_NUM_THREADS=1`` in the workers' environment to avoid
oversubscription (results do not depend on it).
"""

from typing import Any, Callable, Dict, List, Mapping, Sequence, Union
import os

import numpy as np

from ._native import Job, Simulation, simulate

#: A job as a worker loads it: a job file path, or a dict with the keys of a job file.
JobSpec = Union[str, "os.PathLike[str]", Mapping[str, Any]]


def load_job(spec: JobSpec, base_dir: Union[str, "os.PathLike[str]"] = ".") -> Job:
    """The job of ``spec``: ``Job.from_toml(path)`` or ``Job.from_dict(d, base_dir)``."""
    if isinstance(spec, Mapping):
        return Job.from_dict(dict(spec), base_dir)
    return Job.from_toml(os.fspath(spec))


def simulate_full(spec: JobSpec, base_dir: Union[str, "os.PathLike[str]"] = ".") -> Simulation:
    """Task: load the job and return its whole ``Simulation`` (arrays in SI units)."""
    return simulate(load_job(spec, base_dir))


def simulate_summary(spec: JobSpec, base_dir: Union[str, "os.PathLike[str]"] = ".") -> Dict[str, Any]:
    """Task (the default): load the job, simulate, and return ``Simulation.summary`` (SI, m)
    with ``process_time`` [s] and ``warnings`` added."""
    sim = simulate(load_job(spec, base_dir))
    summary = dict(sim.summary)
    summary["process_time"] = sim.process_time
    summary["warnings"] = list(sim.warnings)
    return summary


def map_jobs(
    client: Any,
    jobs: Sequence[JobSpec],
    task: Callable[..., Any] = simulate_summary,
    *,
    base_dir: Union[str, "os.PathLike[str]"] = ".",
    **kw: Any,
) -> List[Any]:
    """Run ``task(job, base_dir=base_dir, **kw)`` for every job on the cluster of ``client`` (a
    ``dask.distributed.Client``) and return the results in job order.

    ``jobs``: job file paths or job dicts (loaded by the worker; the files must be visible to the
    workers). ``task``: a picklable function of a job spec, e.g. :func:`simulate_summary` (the
    default), :func:`simulate_full`, or your own. The first failing task's exception (a
    ``RobomachError`` for a bad job) is raised here.
    """
    futures = [client.submit(task, spec, base_dir=base_dir, pure=False, **kw) for spec in jobs]
    return client.gather(futures)


def _simulate_with_stiffness(spec: JobSpec, k: Sequence[float], base_dir: Union[str, "os.PathLike[str]"], full: bool) -> Any:
    sim = simulate(load_job(spec, base_dir).with_stiffness([float(v) for v in k]))
    if full:
        return sim
    summary = dict(sim.summary)
    summary["process_time"] = sim.process_time
    return summary


def stiffness_sweep(
    client: Any,
    job: JobSpec,
    stiffness_samples: Any,
    *,
    base_dir: Union[str, "os.PathLike[str]"] = ".",
    full: bool = False,
) -> List[Any]:
    """Monte Carlo over the joint stiffness: one simulation of ``job`` per row of
    ``stiffness_samples`` ((K, 6) array, N m/rad), each as if the job said
    ``[robot] stiffness = row`` (``Job.with_stiffness``). Returns K summary dicts (``full``:
    K ``Simulation`` objects), in sample order.

    E.g. 10 % scatter around the job's robot::

        k0 = robomach.Job.from_toml(path).robot.stiffness
        samples = k0 * np.random.default_rng(1).lognormal(0.0, 0.1, size=(200, 6))
        out = stiffness_sweep(client, path, samples)
        max_d = [s["base_max_norm"] for s in out]                # m
    """
    k = np.asarray(stiffness_samples, dtype=np.float64)
    if k.ndim != 2 or k.shape[1] != 6:
        raise ValueError(f"stiffness_samples: expected shape (K, 6), got {k.shape}")
    futures = [
        client.submit(_simulate_with_stiffness, job, row.tolist(), base_dir, full, pure=False) for row in k
    ]
    return client.gather(futures)


__all__ = ["JobSpec", "load_job", "map_jobs", "simulate_full", "simulate_summary", "stiffness_sweep"]

