"""fwbc: force-aware whole-body compensation for VLA loco-manipulation (see README)."""

import os as _os

# MuJoCo renders offscreen: without a display, EGL (Mesa on a CPU) is the backend that works
# headless; set before anything imports mujoco. A user's own MUJOCO_GL always wins.
if "MUJOCO_GL" not in _os.environ and not (_os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")):
    _os.environ["MUJOCO_GL"] = "egl"
