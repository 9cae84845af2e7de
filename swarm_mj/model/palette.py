"""The UAV colour palette: one colour per UAV, shared by the model (world.py), the video overlays and
the plots, so that UAV3 is the same colour everywhere. NumPy only."""

from __future__ import annotations

import numpy as np

#: UAV colours, RGB in [0, 1]; UAV i (0-based) gets row i % len. No UAV shares a marker's colour
#: (tests/test_plots.py measures the CIELAB distances): no orange, olive or yellow (the goal is gold),
#: no pink (the virtual targets are magenta), no grey or brown (shadows, obstacles).
UAV_COLORS: np.ndarray = np.array(
    [
        [0.839, 0.153, 0.157],  # UAV1 (leader): red
        [0.122, 0.467, 0.706],  # UAV2: blue
        [0.173, 0.627, 0.173],  # UAV3: green
        [0.580, 0.404, 0.741],  # UAV4: purple
        [0.090, 0.745, 0.812],  # UAV5: cyan
        [0.102, 0.165, 0.424],  # navy
        [0.498, 0.788, 0.498],  # light green
        [0.502, 0.000, 0.000],  # maroon
        [0.337, 0.706, 0.914],  # sky blue
        [0.988, 0.553, 0.384],  # salmon
    ]
)

#: The markers' colours (video overlays, legend strip, plots): none of them is a UAV's.
GOAL_COLOR = np.array([1.0, 0.84, 0.0])  # gold
VT_COLOR = np.array([1.0, 0.0, 0.9])  # magenta
SHADOW_RGBA = np.array([0.12, 0.12, 0.14, 0.32])  # translucent dark grey: reads as a shadow, not a hole
OBSTACLE_RGB = np.array([0.612, 0.561, 0.502])  # the plots' obstacle face (#9c8f80)
CONTACT_COLOR = np.array([0.0, 0.0, 0.0])  # the contact markers in the plots: black crosses, white edged
MARKER_COLORS = {"goal": GOAL_COLOR, "virtual target": VT_COLOR, "shadow": SHADOW_RGBA[:3],
                 "obstacle": OBSTACLE_RGB, "contact": CONTACT_COLOR}
