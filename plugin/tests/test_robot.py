"""robomach.Robot against independent oracles (data.md values, finite differences, FK of IK)."""

import pickle
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import robomach
from robomach import Robot

REPO = Path(__file__).resolve().parents[2]

# data.md: tool tip 0.300 m beyond the flange along flange z.
TOOL = np.eye(4)
TOOL[2, 3] = 0.300
Q_ORACLE = np.radians([0.0, 30.0, 0.0, 0.0, -60.0, 0.0])


@pytest.fixture(scope="module")
def robot():
    return Robot.preset("gp225")


def random_q(robot, n, seed=1):
    rng = np.random.default_rng(seed)
    lim = robot.limits
    return lim[:, 0] + (lim[:, 1] - lim[:, 0]) * rng.random((n, 6))


def skew_axis(m):
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


# --- oracles -------------------------------------------------------------------------------


def test_fk_oracle_tool_tip_and_axis(robot):
    t = robot.fk(Q_ORACLE, TOOL)
    assert t.shape == (4, 4) and t.dtype == np.float64
    np.testing.assert_allclose(t[:3, 3], [2.1109, 0.0, 0.7432], atol=1e-4)  # m
    np.testing.assert_allclose(t[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)  # tool axis
    np.testing.assert_allclose(t[3], [0, 0, 0, 1])


def test_compliance_oracle(robot):
    c = robot.compliance(Q_ORACLE, TOOL)
    assert c.shape == (6, 6)
    np.testing.assert_allclose(c, c.T, atol=1e-18)
    inv_diag = 1.0 / np.diag(c)[:3] / 1e3  # N/mm
    np.testing.assert_allclose(inv_diag, [707.6, 156.4, 428.0], rtol=4e-4)
    eig = np.sort(1.0 / np.linalg.eigvalsh(c[:3, :3])) / 1e3  # N/mm
    np.testing.assert_allclose(eig, [156.4, 395.3, 819.7], rtol=4e-4)


def test_compliance_is_j_kinv_jt(robot):
    q = random_q(robot, 5)
    j = robot.jacobian(q, TOOL)
    expected = j @ np.diag(1.0 / robot.stiffness) @ np.swapaxes(j, 1, 2)
    np.testing.assert_allclose(robot.compliance(q, TOOL), expected, rtol=1e-12, atol=1e-20)


def test_jacobian_matches_finite_differences(robot):
    tool = np.eye(4)
    tool[:3, 3] = [0.05, -0.02, 0.3]
    c, s = np.cos(0.4), np.sin(0.4)
    tool[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    h = 1e-6
    for q in random_q(robot, 4, seed=7):
        jac = robot.jacobian(q, tool)
        t0 = robot.fk(q, tool)
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            tp, tm = robot.fk(q + dq, tool), robot.fk(q - dq, tool)
            v = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
            w = skew_axis((tp[:3, :3] - tm[:3, :3]) / (2 * h) @ t0[:3, :3].T)
            np.testing.assert_allclose(jac[:3, i], v, atol=1e-7)  # linear rows first
            np.testing.assert_allclose(jac[3:, i], w, atol=1e-7)  # then angular


def test_fk_of_ik_is_the_pose_for_every_valid_branch(robot):
    q = random_q(robot, 300, seed=3)
    poses = robot.fk(q, TOOL)
    sols, valid, labels = robot.ik(poses, TOOL)
    assert sols.shape == (300, 8, 6) and valid.shape == (300, 8) and valid.dtype == np.bool_
    assert labels == robomach.IK_BRANCH_LABELS and len(set(labels)) == 8
    assert labels[0] == "front/up/noflip" and labels[7] == "back/down/flip"
    assert np.isnan(sols[~valid]).all() and np.isfinite(sols[valid]).all()
    n_valid = 0
    lim = robot.limits
    for k in range(len(q)):
        assert valid[k].any(), "the pose FK came from is reachable"
        found = False
        for b in np.flatnonzero(valid[k]):
            n_valid += 1
            qs = sols[k, b]
            assert ((qs >= lim[:, 0]) & (qs <= lim[:, 1])).all()
            np.testing.assert_allclose(robot.fk(qs, TOOL), poses[k], atol=1e-9)
            d = np.angle(np.exp(1j * (qs - q[k])))  # the same angles modulo 2 pi
            found |= bool(np.abs(d).max() < 1e-7)
        assert found, f"pose {k}: the original joints are one of the solutions"
    assert n_valid > 600


def test_ik_margin_and_unreachable(robot):
    far = np.eye(4)
    far[:3, 3] = [5.0, 0.0, 1.0]
    sols, valid, _ = robot.ik(far)
    assert sols.shape == (8, 6) and not valid.any() and np.isnan(sols).all()
    pose = robot.fk(Q_ORACLE, TOOL)
    _, v0, _ = robot.ik(pose, TOOL)
    _, v1, _ = robot.ik(pose, TOOL, margin=np.radians(5))
    assert v0.sum() >= v1.sum()


# --- shapes, dtypes, units -----------------------------------------------------------------


def test_shapes_and_dtypes(robot):
    assert robot.fk(np.zeros(6)).shape == (4, 4)
    assert robot.fk(np.zeros((3, 6))).shape == (3, 4, 4)
    assert robot.fk(np.zeros((2, 3, 6))).shape == (2, 3, 4, 4)
    assert robot.fk(np.zeros((0, 6))).shape == (0, 4, 4)
    assert robot.jacobian(np.zeros((5, 6))).shape == (5, 6, 6)
    p, j = robot.fk_jacobian(np.zeros((5, 6)), TOOL)
    assert p.shape == (5, 4, 4) and j.shape == (5, 6, 6)
    # lists, float32 and non-contiguous inputs are converted
    q = random_q(robot, 4)
    ref = robot.fk(q)
    np.testing.assert_array_equal(robot.fk(q.tolist()), ref)
    np.testing.assert_allclose(robot.fk(q.astype(np.float32)), ref, atol=1e-5)
    wide = np.zeros((4, 12))
    wide[:, ::2] = q
    np.testing.assert_array_equal(robot.fk(wide[:, ::2]), ref)
    for bad in (np.zeros(5), np.zeros((3, 7)), np.zeros(())):
        with pytest.raises(ValueError, match="expected shape"):
            robot.fk(bad)
    with pytest.raises(ValueError, match="tool"):
        robot.fk(np.zeros(6), np.zeros((4, 4)))
    with pytest.raises(ValueError, match=r"pose\[1\]"):
        robot.ik(np.stack([np.eye(4), 2 * np.eye(4)]))


def test_out_arrays_are_filled_in_place(robot):
    q = random_q(robot, 7)
    out = np.full((7, 4, 4), np.nan)
    assert robot.fk(q, TOOL, out=out) is out
    np.testing.assert_array_equal(out, robot.fk(q, TOOL))
    c = np.empty((7, 6, 6))
    assert robot.compliance(q, TOOL, out=c) is c
    p, j = np.empty((7, 4, 4)), np.empty((7, 6, 6))
    rp, rj = robot.fk_jacobian(q, TOOL, out=(p, j))
    assert rp is p and rj is j
    np.testing.assert_array_equal(j, robot.jacobian(q, TOOL, out=np.empty((7, 6, 6))))
    with pytest.raises(ValueError, match="out"):
        robot.fk(q, out=np.empty((6, 4, 4)))
    with pytest.raises(ValueError, match="out"):
        robot.fk(q, out=np.empty((7, 4, 4), order="F"))
    with pytest.raises(TypeError, match="out"):
        robot.fk(q, out=np.empty((7, 4, 4), dtype=np.float32))
    readonly = np.empty((7, 4, 4))
    readonly.flags.writeable = False
    with pytest.raises(ValueError, match="out"):
        robot.fk(q, out=readonly)


def test_fk_jacobian_equals_separate_calls(robot):
    q = random_q(robot, 50)
    p, j = robot.fk_jacobian(q, TOOL)
    np.testing.assert_array_equal(p, robot.fk(q, TOOL))
    np.testing.assert_array_equal(j, robot.jacobian(q, TOOL))


def test_parallel_batches_equal_pose_by_pose(robot):
    n = robomach.PARALLEL_MIN_POSES * 2 + 3
    q = random_q(robot, n, seed=11)
    big = robot.fk(q, TOOL)
    for k in (0, 1234, n - 1):
        np.testing.assert_array_equal(big[k], robot.fk(q[k], TOOL))
    sols, valid, _ = robot.ik(big, TOOL)
    s1, v1, _ = robot.ik(big[n - 1], TOOL)
    np.testing.assert_array_equal(valid[n - 1], v1)
    np.testing.assert_array_equal(sols[n - 1], s1)


def test_model_properties_in_si_units(robot):
    assert robot.name == "Yaskawa Motoman GP225"
    assert robot.joint_names == ("S", "L", "U", "R", "B", "T")
    np.testing.assert_allclose(robot.stiffness, [8.8525e5, 1.9915e6, 1.9944e6, 1.6663e5, 3.0243e5, 4.85e3])  # N m/rad
    assert robot.limits.shape == (6, 2)
    np.testing.assert_allclose(np.degrees(robot.limits[1]), [-60.0, 76.0])  # rad
    np.testing.assert_allclose(np.degrees(robot.max_speed[0]), 120.0)  # rad/s
    stiffer = robot.with_stiffness(2 * robot.stiffness)
    np.testing.assert_allclose(stiffer.compliance(Q_ORACLE, TOOL), robot.compliance(Q_ORACLE, TOOL) / 2, rtol=1e-12)


def test_from_urdf_equals_the_preset(robot):
    urdf = Robot.from_urdf(REPO / "samples" / "robots" / "gp225.urdf", robot.stiffness)
    q = random_q(robot, 20)
    np.testing.assert_allclose(urdf.fk(q), robot.fk(q), atol=1e-9)
    np.testing.assert_allclose(urdf.compliance(q, TOOL), robot.compliance(q, TOOL), rtol=1e-6, atol=1e-15)


# --- errors ----------------------------------------------------------------------------------


def test_unknown_preset_is_a_model_error():
    with pytest.raises(robomach.ModelError) as e:
        Robot.preset("kr16")
    assert isinstance(e.value, robomach.RobomachError)
    assert (e.value.file, e.value.line, e.value.column) == (None, None, None)
    assert str(e.value) == 'error: unknown robot preset "kr16": expected "gp225"'
    assert e.value.message == 'unknown robot preset "kr16": expected "gp225"'


def test_invalid_stiffness_is_a_model_error(robot):
    with pytest.raises(robomach.ModelError, match="stiffness must be > 0"):
        robot.with_stiffness([1, 1, 0, 1, 1, 1])


def test_urdf_error_has_file_line_column(tmp_path, robot):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="r">\n  <link name="a"/>\n  <joint name="j" type="revolute">\n  </joint>\n</robot>\n')
    with pytest.raises(robomach.UrdfError) as e:
        Robot.from_urdf(bad, robot.stiffness)
    err = e.value
    assert isinstance(err, robomach.InputFileError) and isinstance(err, robomach.RobomachError)
    assert err.file == str(bad) and err.line == 3 and err.column is not None
    assert str(err) == f"error: {bad}:{err.line}:{err.column}: {err.message}"
    with pytest.raises(robomach.UrdfError) as e:
        Robot.from_urdf(tmp_path / "missing.urdf", robot.stiffness)
    assert e.value.line is None and "cannot read" in str(e.value)


def test_diagnostics_map_to_input_file_error():
    err = robomach._native._diagnostics_error_for_tests(
        [
            ("part.nc", 3, 1, "G0 X0", "ignored word", False),
            ("part.nc", 12, 8, "G1 X10 Y?", "expected a number after 'Y'", True),
        ]
    )
    assert type(err) is robomach.InputFileError
    assert (err.file, err.line, err.column) == ("part.nc", 12, 8)
    assert err.message == "expected a number after 'Y'"
    # the text the CLI prints: the reader's blocks, then the count
    assert str(err).splitlines()[0] == "part.nc:3:1: warning: ignored word"
    assert "part.nc:12:8: error: expected a number after 'Y'\n   |\n12 | G1 X10 Y?\n   |        ^ expected" in str(err)
    assert str(err).endswith("1 error, 1 warning")
    assert [d["severity"] for d in err.diagnostics] == ["warning", "error"]
    assert err.diagnostics[1] == {
        "file": "part.nc",
        "line": 12,
        "column": 8,
        "severity": "error",
        "message": "expected a number after 'Y'",
        "line_text": "G1 X10 Y?",
    }
    with pytest.raises(robomach.RobomachError):
        raise err
    # the attributes exist on exceptions raised from Python too
    plain = robomach.RobomachError("x")
    assert (plain.file, plain.line, plain.column) == (None, None, None)


def test_exceptions_pickle_with_their_attributes():
    err = robomach._native._diagnostics_error_for_tests([("a.nc", 2, 3, "X", "bad", True)])
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is robomach.InputFileError
    assert (back.file, back.line, back.column, str(back)) == ("a.nc", 2, 3, str(err))


# --- pickling, threads -----------------------------------------------------------------------


def test_robot_pickle_round_trip(robot):
    back = pickle.loads(pickle.dumps(robot))
    assert back == robot and back is not robot and repr(back) == 'Robot("Yaskawa Motoman GP225")'
    q = random_q(robot, 10)
    np.testing.assert_array_equal(back.fk(q, TOOL), robot.fk(q, TOOL))
    stiffer = robot.with_stiffness(robot.stiffness * 3)
    assert pickle.loads(pickle.dumps(stiffer)) == stiffer != robot
    assert Robot.from_json(robot.to_json()) == robot
    with pytest.raises(ValueError):
        Robot.from_json("{}")


def test_gil_is_released_during_a_big_fk(robot):
    q = random_q(robot, 2_000_000, seed=5)
    t0 = time.perf_counter()
    robot.fk(q, TOOL)
    duration = time.perf_counter() - t0
    stamps = []
    done = threading.Event()

    def work():
        robot.fk(q, TOOL)
        done.set()

    th = threading.Thread(target=work)
    th.start()
    while not done.is_set():
        stamps.append(time.perf_counter())
        time.sleep(0.001)
    th.join()
    gaps = np.diff(stamps)
    assert len(stamps) > 5, "the main thread ran while fk was computing"
    assert gaps.max() < 0.5 * duration, f"longest stall {gaps.max():.3f} s of a {duration:.3f} s call"


def test_robot_travels_to_dask_workers(robot):
    from dask import distributed  # installed by `make test`

    q = random_q(robot, 64)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            futures = client.map(lambda part: robot.fk(part, TOOL), np.array_split(q, 4))
            parts = client.gather(futures)
    np.testing.assert_array_equal(np.concatenate(parts), robot.fk(q, TOOL))
