"""Choose a headless OpenGL backend before MuJoCo or dm_control is imported.

dm_control picks its rendering backend at import time and, with no ``MUJOCO_GL`` set and no
display, tries GLFW and prints an X11 error. When the user has not chosen a backend and there is no
display, use EGL (software rendering through Mesa works on CPU-only machines). An explicit
``MUJOCO_GL`` always wins.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
