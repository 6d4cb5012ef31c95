"""A vendor-style RoboDK post processor written for the tests (KRL-like text).

It follows RoboDK's post template: the API methods append program lines through ``addline``,
``addline`` starts a new page (``ProgFinish``/``ProgStart`` with ``new_page=True``) past
``MAX_LINES_X_PROG``, and ``ProgSave`` writes the program file(s) and prints ``SAVED: path``.
"""

from robodk import robomath


def pose_2_str(pose):
    x, y, z, r, p, w = robomath.pose_2_xyzrpw(pose)
    return "X %.3f,Y %.3f,Z %.3f,A %.3f,B %.3f,C %.3f" % (x, y, z, w, p, r)


def angles_2_str(angles):
    return "AXIS: " + ",".join("A%i %.5f" % (i + 1, a) for i, a in enumerate(angles))


class RobotPost(object):
    """Test vendor post."""

    PROG_EXT = "src"
    MAX_LINES_X_PROG = 10000
    PROG_NAME = "unknown"

    def __init__(self, robotpost=None, robotname=None, robot_axes=6, **kwargs):
        self.ROBOT_POST = robotpost
        self.ROBOT_NAME = robotname
        self.PROG = ""
        self.LOG = ""
        self.nAxes = robot_axes
        self.nLines = 0
        self.PROG_LIST = []
        self.PROG_FILES = []
        self.SAVED = []
        for k, v in kwargs.items():
            if k == "lines_x_prog":
                self.MAX_LINES_X_PROG = v

    def ProgStart(self, progname, new_page=False):
        if not new_page:
            self.PROG_NAME = progname
            self.addline("DEF %s ( )" % progname)
        else:
            self.addline("DEF %s%i ( )" % (self.PROG_NAME, len(self.PROG_LIST)))

    def ProgFinish(self, progname, new_page=False):
        self.PROG += "END\n"
        if new_page:
            self.PROG_LIST.append(self.PROG)
            self.PROG = ""
            self.nLines = 0

    def ProgSave(self, folder, progname, ask_user=False, show_result=False):
        pages = self.PROG_LIST + [self.PROG]
        for i, text in enumerate(pages):
            path = "%s/%s%s.%s" % (folder, progname, "" if i == 0 else str(i), self.PROG_EXT)
            with open(path, "w") as fid:
                fid.write(text)
            print("SAVED: %s\n" % path)
            self.PROG_FILES.append(path)
        self.SAVED.append((folder, progname, ask_user, show_result))

    def ProgSendRobot(self, robot_ip, remote_path, ftp_user, ftp_pass):
        self.addlog("send %s" % robot_ip)

    def MoveJ(self, pose, joints, conf_RLF=None):
        self.addline("PTP {" + angles_2_str(joints) + "}")

    def MoveL(self, pose, joints, conf_RLF=None):
        self.addline("LIN {" + pose_2_str(pose) + "} C_DIS")

    def MoveC(self, pose1, joints1, pose2, joints2, conf_RLF_1=None, conf_RLF_2=None):
        self.addline("CIRC {" + pose_2_str(pose1) + "},{" + pose_2_str(pose2) + "} C_DIS")

    def setFrame(self, pose, frame_id=None, frame_name=None):
        self.addline("$BASE = {FRAME: " + pose_2_str(pose) + "} ; %s" % frame_name)

    def setTool(self, pose, tool_id=None, tool_name=None):
        self.addline("$TOOL = {FRAME: " + pose_2_str(pose) + "} ; %s" % tool_name)

    def Pause(self, time_ms):
        self.addline("HALT" if time_ms <= 0 else "WAIT SEC %.3f" % (time_ms * 0.001))

    def setSpeed(self, speed_mms):
        self.addline("$VEL.CP = %.5f" % (speed_mms / 1000.0))

    def setAcceleration(self, accel_mmss):
        self.addline("$ACC.CP = %.5f" % (accel_mmss / 1000.0))

    def setSpeedJoints(self, speed_degs):
        self.addline("$VEL.ORI1 = %.5f" % speed_degs)

    def setAccelerationJoints(self, accel_degss):
        self.addline("$ACC.ORI1 = %.5f" % accel_degss)

    def setZoneData(self, zone_mm):
        self.addline("$APO.CDIS = %.3f" % zone_mm)

    def setDO(self, io_var, io_value):
        if not isinstance(io_var, str):
            io_var = "$OUT[%s]" % io_var
        if not isinstance(io_value, str):
            io_value = "TRUE" if io_value > 0 else "FALSE"
        self.addline("%s=%s" % (io_var, io_value))

    def waitDI(self, io_var, io_value, timeout_ms=-1):
        if not isinstance(io_var, str):
            io_var = "$IN[%s]" % io_var
        if not isinstance(io_value, str):
            io_value = "TRUE" if io_value > 0 else "FALSE"
        self.addline("WAIT FOR (%s==%s)%s" % (io_var, io_value, "" if timeout_ms < 0 else " ; %i ms" % timeout_ms))

    def RunCode(self, code, is_function_call=False):
        if is_function_call and not code.endswith(")"):
            code = code + "()"
        self.addline(code)

    def RunMessage(self, message, iscomment=False):
        self.addline(("; " if iscomment else "MSG ") + message)

    def addline(self, newline):
        if self.nLines > self.MAX_LINES_X_PROG:
            self.nLines = 0
            self.ProgFinish(self.PROG_NAME, True)
            self.ProgStart(self.PROG_NAME, True)
        self.PROG += newline + "\n"
        self.nLines += 1

    def addlog(self, newline):
        self.LOG += newline + "\n"


SPEED_PREFIX = "$VEL.CP = "
