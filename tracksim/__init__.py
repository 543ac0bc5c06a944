"""tracksim: a 3D physics test bench for path-following controllers of tracked (skid-steer) UGVs.

See the README for the tour. The control laws and estimators live in the sibling package :mod:`tracksim_controllers`.
"""

import os

# MuJoCo and dm_control pick an OpenGL backend when first imported and probe for a display; tracksim renders
# only in `tracksim render` (tracksim.output.render picks an offscreen backend there), so it runs headless unless
# the user chose a backend.
os.environ.setdefault("MUJOCO_GL", "disable")
