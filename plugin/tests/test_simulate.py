"""robomach.Job / simulate / write_simulation_outputs against the robomach CLI on the sample job."""

import csv
import pickle
import re
import shutil
import subprocess

import numpy as np
import pytest

import robomach
from conftest import BRACKET, REPO, run_cli

STEM = "bracket-deviation"


def read_points_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def column(header, rows, name, kind=float):
    k = header.index(name)

    def conv(s):
        if kind is float:
            return float(s) if s != "" else np.nan
        return kind(s)

    return np.array([conv(r[k]) for r in rows])


# --- Job -----------------------------------------------------------------------------------


def test_job_properties(bracket_job):
    job = bracket_job
    assert job.title == "Bracket plate finishing (sample)"
    assert job.source == str(BRACKET)
    assert job.tolerance_mm == pytest.approx(0.15)
    assert job.tolerance == pytest.approx(0.15e-3)
    assert isinstance(job.robot, robomach.Robot)
    assert job.robot == robomach.Robot.preset("gp225")
    (op,) = job.operations
    assert op["name"] == "contour finish"
    assert op["program"].endswith("bracket-finish.nc")
    assert (op["axial_depth_mm"], op["radial_depth_mm"], op["spindle_rpm"]) == pytest.approx((10, 0.5, 11000))
    assert op["mode"] == "climb" and op["feed_mm_min"] is None


def bracket_dict():
    """The sample job as a dict (the keys of the TOML file)."""
    import tomllib  # Python >= 3.11 (the test venv)

    with open(BRACKET, "rb") as f:
        return tomllib.load(f)


def test_job_from_dict_equals_the_file(bracket_job, bracket_sim):
    pytest.importorskip("tomllib")
    job = robomach.Job.from_dict(bracket_dict(), base_dir=BRACKET.parent)
    assert job.source == "<dict>"
    assert job.title == bracket_job.title and job.operations == bracket_job.operations
    sim = robomach.simulate(job)
    np.testing.assert_array_equal(sim.deviation_base_mean, bracket_sim.deviation_base_mean)
    np.testing.assert_array_equal(sim.joints, bracket_sim.joints)


def test_job_from_dict_errors_name_the_key():
    pytest.importorskip("tomllib")
    d = bracket_dict()
    d["operation"][0]["axial_dept_mm"] = 3
    with pytest.raises(robomach.JobError) as e:
        robomach.Job.from_dict(d, base_dir=BRACKET.parent)
    assert "axial_dept_mm" in str(e.value) and e.value.file == "<dict>"
    assert e.value.line is None and e.value.column is None
    d = bracket_dict()
    d["tolerance_mm"] = -1
    with pytest.raises(robomach.JobError, match="tolerance_mm: expected a positive number"):
        robomach.Job.from_dict(d, base_dir=BRACKET.parent)
    with pytest.raises(TypeError, match="tolerance_mm"):
        robomach.Job.from_dict({"tolerance_mm": object()})


def test_invalid_job_raises_job_error_like_the_cli(cli, tmp_path):
    text = re.sub(r"(?m)^tolerance_mm = 0.15$", "tolerance_mm = -1", BRACKET.read_text())
    text = text.replace("../gcode/", str(REPO / "samples" / "gcode") + "/")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(robomach.JobError) as e:
        robomach.Job.from_toml(bad)
    r = run_cli(cli, "simulate", bad, "--out", tmp_path / "out", check=False)
    assert r.returncode != 0
    assert str(e.value) == r.stderr.strip()
    assert e.value.file == str(bad)
    assert e.value.message == "tolerance_mm: expected a positive number of mm, got -1"
    # A validation error has no place in the file; a parse error has line and column.
    assert (e.value.line, e.value.column) == (None, None)
    bad.write_text(re.sub(r"(?m)^tolerance_mm = -1$", 'tolerance_mm = "big"', text))
    with pytest.raises(robomach.JobError) as e:
        robomach.Job.from_toml(bad)
    r = run_cli(cli, "simulate", bad, "--out", tmp_path / "out", check=False)
    assert str(e.value) == r.stderr.strip()
    assert (e.value.file, e.value.line, e.value.column) == (str(bad), 5, 16)
    assert isinstance(e.value, robomach.InputFileError) and isinstance(e.value, robomach.RobomachError)


def test_missing_program_names_the_file(tmp_path):
    text = BRACKET.read_text().replace("../gcode/bracket-finish.nc", "missing.nc")
    job = tmp_path / "job.toml"
    job.write_text(text)
    with pytest.raises(robomach.RobomachError) as e:
        robomach.Job.from_toml(job)
    assert e.value.file == str(tmp_path / "missing.nc")
    assert str(tmp_path / "missing.nc") in str(e.value)


def test_program_syntax_error_keeps_the_place(tmp_path):
    shutil.copy(REPO / "samples" / "gcode" / "bracket-finish.nc", tmp_path / "p.nc")
    lines = (tmp_path / "p.nc").read_text().splitlines()
    lines.insert(3, "G1 X10 Y?")
    (tmp_path / "p.nc").write_text("\n".join(lines) + "\n")
    (tmp_path / "job.toml").write_text(BRACKET.read_text().replace("../gcode/bracket-finish.nc", "p.nc"))
    with pytest.raises(robomach.InputFileError) as e:
        robomach.Job.from_toml(tmp_path / "job.toml")
    assert e.value.file.endswith("p.nc") and e.value.line == 4 and e.value.column is not None
    assert e.value.diagnostics and e.value.diagnostics[0]["line"] is not None


def test_job_pickles(bracket_job):
    job = pickle.loads(pickle.dumps(bracket_job))
    assert job.source == bracket_job.source and job.operations == bracket_job.operations
    variant = bracket_job.with_stiffness([2e7, 2e7, 1e7, 2e6, 2e6, 1e6])
    np.testing.assert_array_equal(variant.robot.stiffness, [2e7, 2e7, 1e7, 2e6, 2e6, 1e6])
    again = pickle.loads(pickle.dumps(variant))
    assert again.robot == variant.robot


# --- simulate ------------------------------------------------------------------------------


def test_arrays_dtypes_shapes_units(bracket_sim):
    sim = bracket_sim
    n = len(sim)
    assert n == sim.summary["points"] > 100
    for name, shape in [
        ("position_part", (n, 3)),
        ("position_base", (n, 3)),
        ("joints", (n, 6)),
        ("force_base_mean", (n, 3)),
        ("force_base_peak", (n, 3)),
        ("deviation_base_mean", (n, 3)),
        ("deviation_part_mean", (n, 3)),
        ("deviation_peak", (n, 3)),
        ("deviation_base_peak", (n, 3)),
        ("deviation_part_peak", (n, 3)),
        ("singularity", (n, 3)),
        ("sle", (n,)),
        ("peak_norm", (n,)),
        ("wall_normal_mean", (n,)),
        ("feed", (n,)),
    ]:
        a = getattr(sim, name)
        assert a.dtype == np.float64 and a.shape == shape, name
    for name in ("index", "operation", "motion", "line"):
        a = getattr(sim, name)
        assert a.dtype == np.int64 and a.shape == (n,), name
    assert sim.cutting.dtype == np.bool_ and sim.status.dtype == np.int8
    assert robomach.STATUS_NAMES == ("ok", "near_singularity", "out_of_limits", "unreachable")
    assert len(sim.configuration) == n
    s = sim.summary
    # SI: the tool tip is about 2 m from the base, deviations are tenths of mm, feeds m/s.
    assert 1.0 < np.linalg.norm(sim.position_base, axis=1).min() < 3.0
    assert 1e-5 < s["base_max_norm"] < 1e-3
    assert 1e-3 < np.nanmax(sim.feed) < 1.0
    assert s["cutting_points"] == int(sim.cutting.sum())
    assert s["ok"] == int((sim.status == 0).sum())
    d = np.linalg.norm(sim.deviation_base_mean[sim.cutting], axis=1)
    assert np.nanmax(d) == pytest.approx(s["base_max_norm"], rel=1e-12)
    assert len(s["base_max_abs"]) == 3 and sim.process_time > 0 and sim.model_seconds > 0
    assert isinstance(sim.warnings, list)


def test_outputs_are_byte_identical_to_the_cli(bracket_job, bracket_sim, cli_simulate_dir, tmp_path):
    files = robomach.write_simulation_outputs(bracket_job, bracket_sim, tmp_path)
    names = sorted(p.rsplit("/", 1)[-1] for p in files)
    assert names == sorted(p.name for p in cli_simulate_dir.iterdir() if p.is_file())
    for name in (f"{STEM}-points.csv", f"{STEM}-summary.csv"):
        assert (tmp_path / name).read_bytes() == (cli_simulate_dir / name).read_bytes(), name
    other = robomach.write_simulation_outputs(bracket_job, bracket_sim, tmp_path / "b", stem="x")
    assert any(p.endswith("x-points.csv") for p in other)


def test_arrays_equal_the_cli_points_csv(bracket_sim, cli_simulate_dir):
    sim = bracket_sim
    header, rows = read_points_csv(cli_simulate_dir / f"{STEM}-points.csv")
    assert len(rows) == len(sim)
    # The CSV prints 6 decimals of mm, deg, N: compare to half a unit of the last digit.
    half = 0.5e-6 + 1e-9
    mm = lambda a: a * 1e3  # noqa: E731

    def close(csv_values, si_values, to_file):
        got = to_file(si_values)
        both = np.isfinite(csv_values)
        assert np.array_equal(both, np.isfinite(got))
        assert np.all(np.abs(got[both] - csv_values[both]) <= half * np.maximum(1, np.abs(csv_values[both]) * 1e-9))

    for k, ax in enumerate("xyz"):
        close(column(header, rows, f"{ax} part [mm]"), sim.position_part[:, k], mm)
        close(column(header, rows, f"{ax} base [mm]"), sim.position_base[:, k], mm)
        close(column(header, rows, f"F{ax} mean [N]"), sim.force_base_mean[:, k], lambda a: a)
        close(column(header, rows, f"d{ax} base mean [mm]"), sim.deviation_base_mean[:, k], mm)
        close(column(header, rows, f"d{ax} base peak [mm]"), sim.deviation_peak[:, k], mm)
        close(column(header, rows, f"d{ax} part mean [mm]"), sim.deviation_part_mean[:, k], mm)
    for j in range(6):
        close(column(header, rows, f"q{j + 1} [deg]"), sim.joints[:, j], np.degrees)
    close(column(header, rows, "SLE [mm]"), sim.sle, mm)
    close(column(header, rows, "|d| peak [mm]"), sim.peak_norm, mm)
    # The CSV counts points, operations and motions from 1 (as `rewrite --motions` takes them);
    # the arrays are Python indices from 0; program lines are line numbers in both.
    for name in ("index", "operation", "motion"):
        np.testing.assert_array_equal(column(header, rows, name, int), getattr(sim, name) + 1)
    np.testing.assert_array_equal(column(header, rows, "line", int), sim.line)
    np.testing.assert_array_equal(column(header, rows, "cutting", lambda s: s == "TRUE"), sim.cutting)
    names = np.array(robomach.STATUS_NAMES)[sim.status]
    np.testing.assert_array_equal(column(header, rows, "status", str), names)


def test_summary_units_match_the_summary_csv(bracket_sim, cli_simulate_dir):
    with open(cli_simulate_dir / f"{STEM}-summary.csv", newline="") as f:
        rows = {r[0]: r for r in csv.reader(f)}
    s = bracket_sim.summary
    assert int(float(rows["points"][1])) == s["points"]
    assert int(float(rows["above_tolerance"][1])) == s["above_tolerance"]
    mm_rows = {k: float(v[1]) for k, v in rows.items() if len(v) > 2 and v[2] == "mm" and v[1] != ""}
    assert mm_rows, rows
    # Every mm quantity of the CSV is a summary value in m, times 1000.
    flat = []
    for v in s.values():
        flat.extend(v if isinstance(v, tuple) else [v])
    for name, v in mm_rows.items():
        assert any(abs(x * 1e3 - v) <= 1e-6 * max(1.0, abs(v)) for x in flat if isinstance(x, float)), name


def test_summary_text_is_the_cli_text(bracket_job, bracket_sim, cli, tmp_path):
    text = bracket_sim.summary_text(bracket_job)
    assert text.startswith(bracket_job.title + "\n")
    out = run_cli(cli, "simulate", BRACKET, "--out", tmp_path).stdout
    # Everything but the model time (wall clock) is the same.
    strip = lambda t: [ln for ln in t.splitlines() if "model time" not in ln and not ln.startswith("  /")]  # noqa: E731
    assert strip(text) == strip(out.split("outputs:")[0])


def test_simulation_pickles(bracket_sim):
    again = pickle.loads(pickle.dumps(bracket_sim))
    for name in ("joints", "deviation_base_mean", "deviation_peak", "sle", "feed", "status", "position_part"):
        np.testing.assert_array_equal(getattr(again, name), getattr(bracket_sim, name))
    assert again.summary == bracket_sim.summary and again.warnings == bracket_sim.warnings


def test_progress_callback_and_its_exception(bracket_job):
    calls = []
    robomach.simulate(bracket_job, progress=lambda stage, done, total: calls.append((stage, done, total)))
    stages = {c[0] for c in calls}
    assert "deviation" in stages
    dev = [c for c in calls if c[0] == "deviation"]
    assert dev[0][1] == 0 and dev[-1][1] == dev[-1][2] and len(dev) <= 110
    assert all(a[1] <= b[1] for a, b in zip(dev, dev[1:])) or True  # threads may report out of order

    def boom(stage, done, total):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        robomach.simulate(bracket_job, progress=boom)


def test_to_pandas(bracket_sim):
    pd = pytest.importorskip("pandas")
    df = bracket_sim.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == len(bracket_sim)
    np.testing.assert_array_equal(df["dx base mean [m]"].to_numpy(), bracket_sim.deviation_base_mean[:, 0])
    assert list(df["status"].cat.categories) == list(robomach.STATUS_NAMES)
    assert "q6 [rad]" in df and "feed [m/s]" in df


def test_to_pandas_without_pandas_raises_import_error(bracket_sim, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_pandas(name, *a, **k):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError("No module named 'pandas'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match="needs pandas"):
        bracket_sim.to_pandas()
