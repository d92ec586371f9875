#!/usr/bin/env python3
"""Expected canonical moves of the LinuxCNC-compared fixtures, from LinuxCNC itself.

For every `NAME.ngc` in this directory, runs LinuxCNC's standalone interpreter

    rs274 -t TOOLS.tbl -v FRESH.var -g NAME.ngc      (HOME=a fresh directory)

and writes `NAME.expected`: its canonical calls as machine-coordinate moves in
mm (offsets, units and tool lengths applied), in the normalised form that
`tests/fixtures.rs` (`linuxcnc_fixtures_match_linuxcnc`) renders kerf's moves
in. `NAME.tbl`, if present, is the fixture's tool table in kerf's form (LinuxCNC
syntax, mm); rs274's tool table is in inches, so it is converted.

    python3 crates/kerf-gcode/tests/linuxcnc/oracle.py [NAME ...]

Needs LinuxCNC's rs274 (`apt-get install linuxcnc-uspace`). CI does not: the
`.expected` files are committed; rerun this after changing a fixture and review
the diff. The header of each file names the LinuxCNC version that wrote it.
"""

import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
MM_PER_INCH = 25.4
CALL = re.compile(r"^\s*\d+ N\.\.\.\.\. ([A-Z_0-9]+)\((.*)\)\s*$")


def linuxcnc_version():
    try:
        out = subprocess.run(
            ["dpkg-query", "-W", "-f=${Version}", "linuxcnc-uspace"],
            capture_output=True,
            text=True,
            check=False,
        )
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def inch_table(text):
    """kerf's tool table (mm) as rs274's (inches)."""
    out = []
    for raw in text.splitlines():
        words, _, comment = raw.partition(";")
        conv = []
        for w in words.split():
            letter, value = w[0].upper(), w[1:]
            if letter in "XYZD":
                conv.append("%s%.6f" % (letter, float(value) / MM_PER_INCH))
            else:
                conv.append(w)
        if conv:
            out.append(" ".join(conv) + (" ;" + comment if comment else ""))
    return "\n".join(out) + "\n"


def num(v):
    r = round(v, 4) + 0.0
    return ("%.4f" % r).rstrip("0").rstrip(".") if r != int(r) else "%d" % r


class Machine:
    """Turns rs274's canonical calls into kerf's normalised lines."""

    def __init__(self):
        self.unit = 1.0  # mm per program unit
        self.g5x = [0.0] * 6
        self.g92 = [0.0] * 6
        self.tlo = [0.0] * 6
        self.feed = 0.0  # as programmed, in the canon's current units
        self.per_rev = False
        self.speed = 0.0
        self.turning = None  # None, "cw", "ccw"
        self.mist = False
        self.flood = False
        self.plane = "XY"
        self.lines = []
        self.last_pos = "X0 Y0 Z0 A0 B0 C0"
        self.speed_line = False

    def emit(self, line):
        # Consecutive coolant changes of one block collapse into the last.
        if line.startswith("coolant") and self.lines and self.lines[-1].startswith("coolant"):
            self.lines[-1] = line
            return
        # A move to where the tool is does nothing (LinuxCNC emits one for a
        # bare G0; kerf does not).
        if line.startswith(("rapid ", "feed ")):
            pos = " ".join(line.split()[1:7])
            if pos == self.last_pos:
                return
        if line.startswith(("rapid ", "feed ", "probe ", "arc ")):
            words = line.split()
            k = 3 if line.startswith("arc ") else 1
            self.last_pos = " ".join(words[k : k + 6])
        self.lines.append(line)

    def feed_mm_min(self):
        f = self.feed * self.unit
        return f * self.speed if self.per_rev else f

    def machine(self, prog):
        out = []
        for i, v in enumerate(prog[:6]):
            u = self.unit if i < 3 else 1.0
            out.append(v * u + self.g5x[i] + self.g92[i] + self.tlo[i])
        return out

    def pos(self, prog):
        m = self.machine(prog)
        return "X%s Y%s Z%s A%s B%s C%s" % tuple(num(v) for v in m)

    def offsets(self, args):
        vals = [float(a) for a in args]
        return [v * (self.unit if i < 3 else 1.0) for i, v in enumerate(vals[:6])]

    def call(self, name, args):
        a = [x.strip() for x in args.split(",")] if args.strip() else []
        after_speed, self.speed_line = self.speed_line, False
        if name == "USE_LENGTH_UNITS":
            self.unit = MM_PER_INCH if "INCHES" in args else 1.0
        elif name == "SET_G5X_OFFSET":
            self.g5x = self.offsets(a[1:7])
        elif name == "SET_G92_OFFSET":
            self.g92 = self.offsets(a[0:6])
        elif name == "USE_TOOL_LENGTH_OFFSET":
            v = [float(x) for x in args.replace(",", " ").split()]
            self.tlo = [v[i] * (self.unit if i < 3 else 1.0) for i in range(6)]
        elif name == "SET_FEED_RATE":
            self.feed = float(a[0])
        elif name == "SET_FEED_MODE":
            self.per_rev = a[1] == "1"
        elif name == "SELECT_PLANE":
            self.plane = {"CANON_PLANE_XY": "XY", "CANON_PLANE_XZ": "ZX", "CANON_PLANE_YZ": "YZ"}[
                a[0]
            ]
        elif name == "STRAIGHT_TRAVERSE":
            self.emit("rapid " + self.pos([float(x) for x in a]))
        elif name == "STRAIGHT_FEED":
            self.emit("feed %s F%s" % (self.pos([float(x) for x in a]), num(self.feed_mm_min())))
        elif name == "STRAIGHT_PROBE":
            self.emit("probe %s F%s" % (self.pos([float(x) for x in a]), num(self.feed_mm_min())))
        elif name == "ARC_FEED":
            e1, e2, c1, c2, turn, e3 = (float(x) for x in a[:6])
            abc = [float(x) for x in a[6:9]]
            idx = {"XY": (0, 1, 2), "ZX": (2, 0, 1), "YZ": (1, 2, 0)}[self.plane]
            prog = [0.0] * 6
            prog[idx[0]], prog[idx[1]], prog[idx[2]] = e1, e2, e3
            prog[3:6] = abc
            centre = [0.0] * 6
            centre[idx[0]], centre[idx[1]] = c1, c2
            cm = self.machine(centre)
            self.emit(
                "arc %s %d %s centre %s %s F%s"
                % (
                    self.plane,
                    int(turn),
                    self.pos(prog),
                    num(cm[idx[0]]),
                    num(cm[idx[1]]),
                    num(self.feed_mm_min()),
                )
            )
        elif name == "DWELL":
            self.emit("dwell %s" % num(float(a[0])))
        elif name == "SET_SPINDLE_SPEED":
            self.speed = float(a[1])
            if self.turning:
                self.emit("spindle %s %s" % (self.turning, num(self.speed)))
                self.speed_line = True
                return
        elif name in ("START_SPINDLE_CLOCKWISE", "START_SPINDLE_COUNTERCLOCKWISE"):
            self.turning = "cw" if name == "START_SPINDLE_CLOCKWISE" else "ccw"
            if after_speed and self.lines and self.lines[-1].startswith("spindle"):
                # S and M3/M4 of one block: kerf emits the new state once.
                self.lines.pop()
            self.emit("spindle %s %s" % (self.turning, num(self.speed)))
        elif name == "STOP_SPINDLE_TURNING":
            if self.turning:
                self.turning = None
                self.emit("spindle off")
        elif name in ("MIST_ON", "MIST_OFF", "FLOOD_ON", "FLOOD_OFF"):
            mist, flood = self.mist, self.flood
            if name.startswith("MIST"):
                mist = name == "MIST_ON"
            else:
                flood = name == "FLOOD_ON"
            if (mist, flood) != (self.mist, self.flood):
                self.mist, self.flood = mist, flood
                self.emit("coolant %d %d" % (mist, flood))
        elif name == "CHANGE_TOOL":
            self.emit("tool %s" % a[0])
        elif name == "PROGRAM_STOP":
            self.emit("stop")
        elif name == "OPTIONAL_PROGRAM_STOP":
            self.emit("optional stop")
        elif name == "PROGRAM_END":
            self.emit("end")
        elif name in (
            "SET_MOTION_OUTPUT_BIT",
            "CLEAR_MOTION_OUTPUT_BIT",
            "SET_AUX_OUTPUT_BIT",
            "CLEAR_AUX_OUTPUT_BIT",
        ):
            on = 1 if name.startswith("SET") else 0
            where = "motion" if "MOTION" in name else "aux"
            self.emit("dout %s %d %s" % (a[0], on, where))
        elif name in ("SET_MOTION_OUTPUT_VALUE", "SET_AUX_OUTPUT_VALUE"):
            where = "motion" if "MOTION" in name else "aux"
            self.emit("aout %s %s %s" % (a[0], num(float(a[1])), where))
        # Everything else (comments, modes, tool selection, offsets already
        # applied, probe on/off, feed reference) does not move the machine.


def run(name):
    src = os.path.join(HERE, name + ".ngc")
    with tempfile.TemporaryDirectory() as tmp:
        tbl = os.path.join(tmp, "tools.tbl")
        kerf_tbl = os.path.join(HERE, name + ".tbl")
        text = open(kerf_tbl).read() if os.path.exists(kerf_tbl) else ""
        with open(tbl, "w") as f:
            f.write(inch_table(text))
        var = os.path.join(tmp, "fresh.var")
        open(var, "w").close()
        home = os.path.join(tmp, "home")
        os.mkdir(home)
        env = dict(os.environ, HOME=home)
        out = subprocess.run(
            ["rs274", "-t", tbl, "-v", var, "-g", src],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
            check=False,
        )
    m = Machine()
    source = [l.rstrip("\r\n") for l in open(src, encoding="utf-8", errors="replace")]
    error = None
    for line in (out.stdout + out.stderr).splitlines():
        c = CALL.match(line)
        if c:
            m.call(c.group(1), c.group(2))
        elif line.strip() and line.strip() != "executing" and error is None:
            error = line.strip()
        elif error is not None and line.strip() and not line.startswith(" "):
            # rs274 prints the message, then the offending block.
            text = line.strip()
            if any(s.strip() == text for s in source) and not error.startswith("at:"):
                error = "%s | at: %s" % (error, text)
    body = m.lines
    if error is not None:
        at = error.partition(" | at: ")[2]
        body = body + ["error at: %s" % at if at else "error"]
    header = "; written by oracle.py from LinuxCNC %s's rs274 (do not edit)\n" % linuxcnc_version()
    with open(os.path.join(HERE, name + ".expected"), "w") as f:
        f.write(header + "\n".join(body) + "\n")
    return error


def main():
    names = sys.argv[1:] or sorted(
        f[:-4] for f in os.listdir(HERE) if f.endswith(".ngc")
    )
    for name in names:
        error = run(name)
        print("%s: %s" % (name, "error: " + error if error else "ok"))


if __name__ == "__main__":
    main()
