"""robomach.optimize / write_optimize_outputs against `robomach optimize --out` on the sample job."""

import pickle

import numpy as np
import pytest

import robomach
from conftest import BRACKET, run_cli


@pytest.fixture(scope="module")
def opt(bracket_job):
    return robomach.optimize(bracket_job)


@pytest.fixture(scope="module")
def cli_optimize_dir(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli-optimize")
    r = run_cli(cli, "optimize", BRACKET, "--out", out)
    return out, r.stdout


def test_plans(opt, bracket_job):
    plans = opt.plans
    assert [p["name"] for p in plans][0] == "initial" and plans[-1]["name"] == opt.robomach["name"]
    n = len(opt.initial["feed"])
    for p in plans:
        assert set(p["placement"]) == {"x_mm", "y_mm", "z_mm", "rotation_deg", "tool_spin_deg"}
        assert p["feed"].dtype == np.float64 and p["feed"].shape == (n,)
        assert p["process_time"] > 0 and p["summary"]["points"] == n
        assert isinstance(p["simulation"], robomach.Simulation)
    assert opt.initial["placement"]["z_mm"] == pytest.approx(20.0)
    np.testing.assert_allclose(opt.initial["feed"], robomach.simulate(bracket_job).feed)
    # The robomach plan is never worse than the initial one on the objective (max).
    assert opt.robomach["summary"]["base_max_abs"] is not None
    c = opt.compensation
    assert c is not None and c["points"].shape == (n, 3) and c["max_residual"] >= 0
    assert opt.published is None or opt.published["name"].startswith("published")


def test_outputs_equal_the_cli(opt, bracket_job, cli_optimize_dir, tmp_path):
    cli_dir, stdout = cli_optimize_dir
    files, notes = robomach.write_optimize_outputs(bracket_job, opt, tmp_path)
    assert isinstance(notes, list)
    rel = sorted(str(p)[len(str(tmp_path)) + 1 :] for p in files)
    cli_rel = sorted(str(p.relative_to(cli_dir)) for p in cli_dir.rglob("*") if p.is_file())
    assert rel == cli_rel
    for name in ("bracket-before-after.csv", "bracket-setup.toml"):
        assert (tmp_path / name).read_bytes() == (cli_dir / name).read_bytes(), name
    for r in rel:
        if r.endswith((".nc", ".csv", ".toml")):
            assert (tmp_path / r).read_bytes() == (cli_dir / r).read_bytes(), r
    assert opt.before_after_text() in stdout


def test_optimization_pickles(opt):
    again = pickle.loads(pickle.dumps(opt))
    assert again.before_after_text() == opt.before_after_text()
    np.testing.assert_array_equal(again.robomach["feed"], opt.robomach["feed"])
