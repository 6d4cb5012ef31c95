"""robomach.batch on a local Dask cluster (2 worker processes): the same results as serial runs."""

import numpy as np
import pytest

import robomach
from conftest import BRACKET

distributed = pytest.importorskip("dask.distributed")

from robomach.batch import map_jobs, simulate_full, simulate_summary, stiffness_sweep  # noqa: E402


def variant_dict():
    """A variant of the sample job (another depth of cut and tolerance) as a dict."""
    import tomllib

    with open(BRACKET, "rb") as f:
        d = tomllib.load(f)
    d["tolerance_mm"] = 0.05
    d["operation"][0]["radial_depth_mm"] = 1.0
    return d


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as c:
        yield c


def test_map_jobs_equals_serial(client, bracket_sim):
    pytest.importorskip("tomllib")
    jobs = [str(BRACKET), variant_dict()]
    full = map_jobs(client, jobs, task=simulate_full, base_dir=BRACKET.parent)
    serial = [bracket_sim, robomach.simulate(robomach.Job.from_dict(variant_dict(), BRACKET.parent))]
    assert len(full) == 2
    for got, want in zip(full, serial):
        assert isinstance(got, robomach.Simulation)
        for name in ("joints", "deviation_base_mean", "deviation_peak", "force_base_mean", "sle", "feed", "status"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
        assert got.summary == want.summary
    assert full[0].summary != full[1].summary
    summaries = map_jobs(client, jobs, base_dir=BRACKET.parent)
    assert summaries[0]["base_max_norm"] == serial[0].summary["base_max_norm"]
    assert summaries[1]["above_tolerance"] == serial[1].summary["above_tolerance"]
    assert summaries == [simulate_summary(j, BRACKET.parent) for j in jobs]


def test_stiffness_sweep_equals_serial(client, bracket_job):
    k0 = bracket_job.robot.stiffness
    samples = k0 * np.array([[1.0] * 6, [0.5] * 6, [2.0, 1, 1, 1, 1, 0.8]])
    out = stiffness_sweep(client, str(BRACKET), samples)
    assert len(out) == 3
    serial = [robomach.simulate(bracket_job.with_stiffness(k)).summary for k in samples]
    for got, want in zip(out, serial):
        got = dict(got)
        got.pop("process_time")
        assert got == want
    # Softer joints deviate more.
    assert out[1]["base_max_norm"] > out[0]["base_max_norm"]
    with pytest.raises(ValueError, match="shape"):
        stiffness_sweep(client, str(BRACKET), np.ones(6))


def test_errors_travel_back(client, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("tolerance_mm = -1\n")
    with pytest.raises(robomach.RobomachError):
        map_jobs(client, [str(bad)])
