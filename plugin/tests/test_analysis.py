"""robomach.stiffness_map / modes / frf: the numbers of `robomach stiffness-map`, `modes`, `frf`."""

import csv

import numpy as np
import pytest

import robomach
from conftest import SAMPLES


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def number(s):
    return float(s) if s != "" else np.nan


def test_modes_equal_the_cli_modes_csv(tmp_path, robomach_cli):
    robomach_cli("modes", "--out", tmp_path)
    head, rows = read_csv(tmp_path / "modes.csv")
    assert head[1] == "frequency [Hz]" and head[2] == "damping ratio [%]"
    m = robomach.modes()
    n = len(rows)
    assert m["frequencies_hz"].shape == (n,) and m["tool_shapes"].shape == (n, 3) and m["shapes"].shape == (n, n)
    np.testing.assert_allclose(m["frequencies_hz"], [number(r[1]) for r in rows], rtol=1e-9)
    np.testing.assert_allclose(100 * m["damping_ratios"], [number(r[2]) for r in rows], rtol=1e-9)
    np.testing.assert_allclose(1e3 * m["tool_shapes"], [[number(v) for v in r[4:7]] for r in rows], rtol=1e-9, atol=1e-12)
    assert len(m["coordinates"]) == n and m["description"][0].startswith("Yaskawa Motoman GP225 at q = [0,30,0,0,-60,0] deg")
    assert np.all(np.diff(m["frequencies_hz"]) >= 0) and m["frequencies_hz"][0] > 1.0


def test_modes_options_are_the_cli_options(tmp_path, robomach_cli):
    q = (10, 40, -10, 0, -45, 30)
    robomach_cli("modes", "--job", SAMPLES / "jobs/bracket.toml", "--q-deg", ",".join(map(str, q)),
                 "--drives", "computed-torque", "--bandwidth-hz", "15", "--out", tmp_path)
    _, rows = read_csv(tmp_path / "modes.csv")
    m = robomach.modes(SAMPLES / "jobs/bracket.toml", q_deg=q, drives="computed-torque", bandwidth_hz=15)
    np.testing.assert_allclose(m["frequencies_hz"], [number(r[1]) for r in rows], rtol=1e-9)
    assert len(rows) > 6  # motor coordinates
    with pytest.raises(robomach.RobomachError, match="outside the joint limits"):
        robomach.modes(q_deg=(0, 200, 0, 0, 0, 0))
    with pytest.raises(robomach.RobomachError, match="--drives"):
        robomach.modes(drives="brake")


def test_frf_equals_the_cli_frf_csv(tmp_path, robomach_cli):
    robomach_cli("frf", "--f-min-hz", "2", "--f-max-hz", "100", "--points", "50", "--log", "--out", tmp_path)
    _, rows = read_csv(tmp_path / "frf.csv")
    f, h = robomach.frf(f_min_hz=2, f_max_hz=100, points=50, log=True)
    assert f.shape == (50,) and h.shape == (50, 3, 3) and h.dtype == np.complex128
    np.testing.assert_allclose(f, [number(r[0]) for r in rows], rtol=1e-9)
    mag = np.array([[number(v) for v in r[1::2]] for r in rows]).reshape(50, 3, 3)
    np.testing.assert_allclose(1e6 * np.abs(h), mag, rtol=1e-8, atol=1e-15)
    # the receptance is symmetric (reciprocity)
    np.testing.assert_allclose(h, np.transpose(h, (0, 2, 1)), rtol=1e-6, atol=1e-15)
    with pytest.raises(robomach.RobomachError, match="frequency range"):
        robomach.frf(f_min_hz=10, f_max_hz=1)


def test_stiffness_map_equals_the_cli_csv(tmp_path, robomach_cli):
    robomach_cli("stiffness-map", "--spacing-mm", "250", "--out", tmp_path)
    head, rows = read_csv(tmp_path / "stiffness-map.csv")
    assert head[6] == "status" and head[7] == "K_x [N/mm]"
    s = robomach.stiffness_map(spacing_mm=250)
    p = len(rows)
    assert s["points"].shape == (p, 3) and s["stiffness"].shape == (p, 3) and s["status"].shape == (p,)
    assert s["q"].shape == (p, 6) and tuple(s["counts"]) == (5, 5, 3) and p == 75
    np.testing.assert_allclose(1e3 * s["points"], [[number(v) for v in r[0:3]] for r in rows], atol=5e-4)
    np.testing.assert_allclose(1e3 * s["points_base"], [[number(v) for v in r[3:6]] for r in rows], atol=5e-4)
    assert list(s["status"]) == [r[6] for r in rows]
    k_cli = np.array([[number(v) for v in r[7:10]] for r in rows])
    np.testing.assert_allclose(s["stiffness"] / 1e3, k_cli, rtol=0, atol=5e-4 + 1e-9 * np.nanmax(k_cli))
    assert np.array_equal(np.isnan(s["stiffness"]), np.isnan(k_cli))
    ok = s["status"] == "ok"
    assert ok.sum() > 10 and np.all(s["stiffness"][ok] > 0)


def test_stiffness_map_with_a_job_and_bad_boxes(robomach_cli):
    s = robomach.stiffness_map(SAMPLES / "jobs/bracket.toml", box_mm=(-100, 100, -100, 100, 0, 100), spacing_mm=100)
    assert tuple(s["counts"]) == (3, 3, 2) and s["seconds"] >= 0
    with pytest.raises(robomach.RobomachError, match="--spacing-mm"):
        robomach.stiffness_map(spacing_mm=0)
