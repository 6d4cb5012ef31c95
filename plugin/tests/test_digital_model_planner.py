"""robomach.plan_speeds and robodk_post.digital_model_planner: the Digital-Model feed schedule
of a recorded RoboDK program, replayed through a vendor post."""

import numpy as np
import pytest
from robodk.robomath import rotx, transl

import robomach
import vendor_post_for_tests as vendor
from robomach.robodk_post import digital_model_planner, load_planner, optimizing_post, pose_to_numpy

SPEED = vendor.SPEED_PREFIX
FRAME = transl(1900, 0, 650)  # level, where the default settings' table is
PROGRAMMED = 33.0  # mm/s


def target(x, y, z):
    """A tool pose [mm] in the frame: the tool z axis pointing down (as RoboDK's targets)."""
    return transl(x, y, z) * rotx(np.pi)


CUT_X = [-100.0, -50.0, 0.0, 50.0, 100.0]


def straight_cut(post):
    """A straight 200 mm cut along the frame's x axis, approached by a joint move."""
    post.ProgStart("CUT")
    post.setFrame(FRAME, 1, "Table")
    post.setTool(transl(0, 0, 300), 1, "R390 D16")
    post.setSpeedJoints(30)
    post.MoveJ(target(CUT_X[0], 0, 0), [0.0, 30.0, 0.0, 0.0, -60.0, 0.0])
    post.setSpeed(PROGRAMMED)
    for x in CUT_X[1:]:
        post.MoveL(target(x, 0, 0), [0.0, 30.0, 0.0, 0.0, -60.0, 0.0])
    post.ProgFinish("CUT")


def program(post_class, folder):
    folder.mkdir(parents=True, exist_ok=True)
    post = post_class("Vendor_Test", "Yaskawa Motoman GP225", 6)
    straight_cut(post)
    post.ProgSave(str(folder), "CUT", False, False)
    return post, open(post.PROG_FILES[0]).read().splitlines()


def speeds_at_moves(lines):
    speed, out = None, []
    for ln in lines:
        if ln.startswith(SPEED):
            speed = float(ln[len(SPEED):]) * 1000.0
        elif ln.startswith(("PTP", "LIN", "CIRC")):
            out.append(speed)
    return out


def direct(settings=None, program_dir=None, speeds=None):
    """plan_speeds called directly on the same path."""
    moves = [(pose_to_numpy(target(CUT_X[0], 0, 0)), 0.0, False)]
    for k, x in enumerate(CUT_X[1:]):
        moves.append((pose_to_numpy(target(x, 0, 0)), PROGRAMMED if speeds is None else speeds[k], True))
    return robomach.plan_speeds(moves, pose_to_numpy(FRAME), settings=settings, program_dir=program_dir)


def test_plan_speeds_directly():
    r = direct()
    assert r["speeds_mms"].shape == (5,) and np.isnan(r["speeds_mms"][0])
    assert np.all(r["speeds_mms"][1:] > 0)
    assert r["before"]["cutting_points"] > 0 and r["before"]["unreachable"] == 0
    assert r["after"]["above_tolerance"] <= r["before"]["above_tolerance"]
    assert r["tolerance_mm"] == pytest.approx(0.1)
    assert "built-in defaults" in r["settings"] and any("Settings:" in n for n in r["notes"])
    assert len(r["process_time_s"]) == 2 and r["process_time_s"][0] == pytest.approx(200 / PROGRAMMED, rel=0.02)
    with pytest.raises(ValueError, match="rigid"):
        robomach.plan_speeds([(np.eye(4), 1.0, True)] * 2, np.zeros((4, 4)))
    with pytest.raises(robomach.RobomachError, match="at least two"):
        robomach.plan_speeds([(np.eye(4), 1.0, True)], np.eye(4))


@pytest.mark.parametrize("tolerance_mm", [None, 0.2])
def test_wrapped_vendor_post_writes_the_vendor_program_with_the_schedule(tmp_path, tolerance_mm):
    """None: the documented defaults (0.1 mm: the straight cut runs at the tool's minimum feed);
    0.2 mm: a robomach.toml beside the program, the schedule slows down where the arm is soft."""
    folder = tmp_path / "wrapped"
    folder.mkdir()
    if tolerance_mm is not None:
        (folder / "robomach.toml").write_text(SETTINGS.format(tol=tolerance_mm))
    _, expected = program(vendor.RobotPost, tmp_path / "vendor")
    planner = digital_model_planner()
    post, got = program(optimizing_post(vendor.RobotPost, planner), folder)
    # the vendor's own program except the scheduled speed lines
    strip = lambda lines: [ln for ln in lines if not ln.startswith(SPEED)]  # noqa: E731
    assert strip(got) == strip(expected)
    assert speeds_at_moves(expected) == [None] + [PROGRAMMED] * 4
    plan = post.last_plan.speeds_mms
    assert plan[0] is None and all(v > 0 for v in plan[1:])
    # the speeds written are those of plan_speeds called directly (within the post's 0.01 mm/s
    # resolution): no higher than the schedule needs
    r = direct(program_dir=str(folder))
    np.testing.assert_allclose(plan[1:], r["speeds_mms"][1:], rtol=1e-12)
    written = speeds_at_moves(got)
    assert written[0] is None
    np.testing.assert_allclose(written[1:], r["speeds_mms"][1:], atol=0.006)
    assert np.all(np.array(written[1:]) <= r["speeds_mms"][1:] + 0.005)
    assert planner.last_result is not None and planner.last_result["after"] == r["after"]
    if tolerance_mm is None:
        # the programmed 33 mm/s is out of tolerance and the tool's minimum chip thickness keeps
        # the feed from crawling: the schedule is never faster than programmed nor worse
        assert r["after"]["max_deviation_mm"] <= r["before"]["max_deviation_mm"]
        assert all(v <= PROGRAMMED + 1e-9 for v in plan[1:])
    else:
        # in tolerance after the schedule (faster than programmed where it may), slower toward
        # the soft end of the cut
        assert not r["at_minimum_feed"].any()
        assert r["after"]["max_deviation_mm"] <= tolerance_mm * 1.01
        assert plan[4] < plan[1]
    # re-planned at the scheduled speeds the path is no worse than the schedule predicted
    again = direct(program_dir=str(folder), speeds=r["speeds_mms"][1:])
    assert again["before"]["above_tolerance"] <= r["after"]["above_tolerance"]


SETTINGS = """title = "a tight tolerance"
material = "al7075-t6"
tolerance_mm = {tol}
[robot]
preset = "gp225"
[tool]
preset = "r390-016"
length_mm = 300
[table]
position_mm = [1900, 0, 650]
[path]
home_deg = [0, 30, 0, 0, -60, 0]
sample_spacing_mm = 2.0
[[operation]]
axial_depth_mm = 5
radial_depth_mm = 1
mode = "climb"
spindle_rpm = 11000
"""


def test_a_tighter_tolerance_in_the_settings_makes_the_speeds_drop(tmp_path):
    loose_dir, tight_dir = tmp_path / "loose", tmp_path / "tight"
    for d, tol in ((loose_dir, 0.2), (tight_dir, 0.005)):
        d.mkdir()
        (d / "robomach.toml").write_text(SETTINGS.format(tol=tol))
    post, _ = program(optimizing_post(vendor.RobotPost, digital_model_planner()), loose_dir)
    loose = np.array(post.last_plan.speeds_mms[1:])
    # robomach.toml beside the program: found by the planner without being named
    planner = digital_model_planner()
    post, _ = program(optimizing_post(vendor.RobotPost, planner), tight_dir)
    tight = np.array(post.last_plan.speeds_mms[1:])
    assert str(tight_dir / "robomach.toml") in planner.last_result["settings"]
    assert planner.last_result["tolerance_mm"] == pytest.approx(0.005)
    # (not below the programmed speed where the chip floor holds it: no crawling)
    assert np.all(tight > 0) and np.all(tight <= loose + 1e-9) and np.any(tight < loose)
    # the same file given explicitly, for a program written anywhere
    explicit = digital_model_planner(settings=tight_dir / "robomach.toml")
    post2, _ = program(optimizing_post(vendor.RobotPost, explicit), tmp_path / "elsewhere")
    np.testing.assert_allclose(post2.last_plan.speeds_mms[1:], tight)
    # a settings file with an error names the file
    (tight_dir / "robomach.toml").write_text(SETTINGS.format(tol=-1))
    with pytest.raises(robomach.JobError) as e:
        program(optimizing_post(vendor.RobotPost, digital_model_planner()), tight_dir)
    assert e.value.file == str(tight_dir / "robomach.toml")


def test_arcs_take_the_smaller_speed_of_their_two_points_and_joint_moves_keep_theirs(tmp_path):
    def with_arc(post):
        post.ProgStart("ARC")
        post.setFrame(FRAME, 1, "Table")
        post.setSpeed(PROGRAMMED)
        post.MoveJ(target(-100, 0, 0), [0.0, 30.0, 0.0, 0.0, -60.0, 0.0])
        post.MoveL(target(0, 0, 0), [0.0] * 6)
        post.MoveC(target(50, 50, 0), [0.0] * 6, target(0, 100, 0), [0.0] * 6)
        post.MoveL(target(-100, 100, 0), [0.0] * 6)
        post.ProgFinish("ARC")

    planner = digital_model_planner()
    post = optimizing_post(vendor.RobotPost, planner)("Vendor_Test", "robot")
    (tmp_path / "arc").mkdir()
    with_arc(post)
    post.ProgSave(str(tmp_path / "arc"), "ARC")
    plan = post.last_plan.speeds_mms
    assert plan[0] is None and all(v > 0 for v in plan[1:])
    r = planner.last_result["speeds_mms"]  # per recorded piece: MoveJ, MoveL, via, end, MoveL
    assert len(r) == 5
    assert plan[2] == pytest.approx(min(r[2], r[3])) and plan[1] == pytest.approx(r[1]) and plan[3] == pytest.approx(r[4])


def test_the_adapter_can_name_the_digital_model_planner(tmp_path):
    planner = load_planner("robomach.robodk_post:digital_model_speeds")
    post, _ = program(optimizing_post(vendor.RobotPost, planner), tmp_path / "named")
    np.testing.assert_allclose(post.last_plan.speeds_mms[1:], direct()["speeds_mms"][1:])
