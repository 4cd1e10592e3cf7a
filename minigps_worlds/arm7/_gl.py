"""Pick an offscreen OpenGL backend before MuJoCo is imported: EGL on Linux without a display."""
import os
import sys

if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "egl"
