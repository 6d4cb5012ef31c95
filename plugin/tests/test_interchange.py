"""robomach.read_interchange / write_interchange: the Excel interchange workbook."""

import re

import numpy as np
import pytest

import robomach
from conftest import SAMPLES


def table(n=25, seed=3):
    rng = np.random.default_rng(seed)
    time = np.cumsum(rng.uniform(0.001, 0.01, n))
    joints = rng.uniform(-1.5, 1.5, (n, 6))
    force = rng.uniform(-300, 300, (n, 3))
    return time, joints, force


def test_round_trip(tmp_path):
    time, joints, force = table()
    path = tmp_path / "process.xlsx"
    robomach.write_interchange(path, time, joints, force)
    t = robomach.read_interchange(path)
    assert set(t) == {"time", "joints", "force"}
    assert t["time"].shape == (25,) and t["joints"].shape == (25, 6) and t["force"].shape == (25, 3)
    np.testing.assert_allclose(t["time"], time, rtol=0, atol=1e-15)
    np.testing.assert_allclose(t["joints"], joints, rtol=1e-14, atol=1e-14)  # stored in degrees
    np.testing.assert_allclose(t["force"], force, rtol=0, atol=1e-12)


def test_joint_names(tmp_path):
    time, joints, force = table(5)
    path = tmp_path / "named.xlsx"
    names = ["base", "shoulder", "elbow", "wrist1", "wrist2", "wrist3"]
    robomach.write_interchange(str(path), time, joints, force, joint_names=names)
    # the headers are the names; six angle columns are the joints either way
    np.testing.assert_allclose(robomach.read_interchange(path)["joints"], joints, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(robomach.read_interchange(path, joint_names=names)["joints"], joints, rtol=1e-14, atol=1e-14)
    with pytest.raises(ValueError, match="6 names"):
        robomach.write_interchange(path, time, joints, force, joint_names=["a"])


def test_bad_data_and_bad_files(tmp_path):
    time, joints, force = table(5)
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        robomach.write_interchange(tmp_path / "x.xlsx", time, joints[:, :5], force)
    with pytest.raises(ValueError, match="time decreases"):
        robomach.write_interchange(tmp_path / "x.xlsx", time[::-1], joints, force)
    assert not (tmp_path / "x.xlsx").exists()
    (tmp_path / "not.xlsx").write_text("hello")
    with pytest.raises(robomach.InputFileError, match="cannot open the workbook") as e:
        robomach.read_interchange(tmp_path / "not.xlsx")
    assert e.value.file == str(tmp_path / "not.xlsx")


def test_reads_the_cli_export(tmp_path, robomach_cli):
    out = tmp_path / "bracket-interchange.xlsx"
    r = robomach_cli("export-excel", "samples/gcode/bracket-finish.nc", "--job", "samples/jobs/bracket.toml", "-o", out)
    rows, seconds = re.search(r": (\d+) rows over ([0-9.]+) s", r.stdout).groups()
    t = robomach.read_interchange(out)
    assert len(t["time"]) == int(rows) > 10
    assert t["time"][-1] == pytest.approx(float(seconds), abs=5e-4)
    assert np.all(np.diff(t["time"]) >= 0)
    # joint angles of the GP225 inside its limits, cutting forces present
    limits = robomach.Robot.preset("gp225").limits
    assert np.all((t["joints"] >= limits[:, 0] - 1e-9) & (t["joints"] <= limits[:, 1] + 1e-9))
    assert np.abs(t["force"]).max() > 1.0
    # written again by the binding and read back: the same rows
    again = tmp_path / "again.xlsx"
    robomach.write_interchange(again, t["time"], t["joints"], t["force"])
    t2 = robomach.read_interchange(again)
    for k in t:
        np.testing.assert_allclose(t2[k], t[k], rtol=1e-14, atol=1e-12)
    assert (SAMPLES / "jobs/bracket.toml").exists()
