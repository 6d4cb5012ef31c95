# RoboDK post processor: a vendor post of this Posts folder, planned by robomach.
#
# installer/install.sh --robodk-posts DIR copies this file into RoboDK's Posts folder. Select it
# as the robot's post (robot panel > Parameters > Select post processor) and name the vendor post
# it wraps: VENDOR_POST below (the module name of a post in this folder, e.g. "KUKA_KRC4"), or the
# ROBOMACH_VENDOR_POST environment variable. To wrap several vendors, copy this file under other
# names. The planner is "module:attribute" (ROBOMACH_PLANNER); the default is robomach's
# Digital-Model feed schedule (robomach.robodk_post:digital_model_speeds, with the robomach.toml beside
# the program, else the documented defaults); "robomach.robodk_post:keep_speeds_planner" writes
# exactly the vendor's own program.
#
# Every call RoboDK makes is recorded; at ProgSave the planner schedules the speeds and the calls
# are replayed to the vendor post (robomach.robodk_post documents the rules).
#
# RoboDK's Python must be able to import robomach and numpy: the installer writes the
# site-packages folder it installed them into below, or point RoboDK's Python (Tools > Options >
# Python) at the venv the installer made.

import importlib
import os
import sys

ROBOMACH_SITE_PACKAGES = r"@ROBOMACH_SITE_PACKAGES@"
VENDOR_POST = os.environ.get("ROBOMACH_VENDOR_POST", "KUKA_KRC4")
PLANNER = os.environ.get("ROBOMACH_PLANNER", "robomach.robodk_post:digital_model_speeds")

if not ROBOMACH_SITE_PACKAGES.startswith("@") and ROBOMACH_SITE_PACKAGES not in sys.path:
    sys.path.insert(0, ROBOMACH_SITE_PACKAGES)
_POSTS = os.path.dirname(os.path.abspath(__file__))
if _POSTS not in sys.path:
    sys.path.append(_POSTS)

from robomach.robodk_post import load_planner, optimizing_post  # noqa: E402

RobotPost = optimizing_post(importlib.import_module(VENDOR_POST).RobotPost, load_planner(PLANNER))


def test_post(folder=None):
    """A small program through the wrapped post (as RoboDK posts' own test_post): prints the
    program and where robomach was imported from."""
    import tempfile

    import robomach
    from robodk.robomath import rotx, transl

    folder = folder or tempfile.mkdtemp(prefix="robomach-post-")
    r = RobotPost("Robomach_Optimizing", "Yaskawa Motoman GP225", 6)
    r.ProgStart("RMTEST")
    r.setFrame(transl(1900, 0, 650), 1, "Table")
    r.setTool(transl(0, 0, 300), 1, "Tool")
    r.MoveJ(None, [0, 30, 0, 0, -60, 0])
    r.setSpeed(100)
    r.MoveL(transl(0, 0, 50) * rotx(3.141592653589793), [0, 31, 0, 0, -59, 0])
    r.MoveL(transl(0, 0, 0) * rotx(3.141592653589793), [0, 32, 0, 0, -58, 0])
    r.ProgFinish("RMTEST")
    r.ProgSave(folder, "RMTEST", False, False)
    print("robomach %s from %s" % (robomach.__version__, os.path.dirname(robomach.__file__)))
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name)) as f:
            print("--- %s\n%s" % (name, f.read()))


if __name__ == "__main__":
    test_post(sys.argv[1] if len(sys.argv) > 1 else None)
