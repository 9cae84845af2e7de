"""The UAV colour palette: one colour per UAV, shared by the model (world.py), the video overlays and
the plots, so that UAV3 is the same colour everywhere. NumPy only."""

from __future__ import annotations

import numpy as np

#: UAV colours, RGB in [0, 1]; UAV i (0-based) gets row i % len. Matplotlib's tab10, reordered.
UAV_COLORS: np.ndarray = np.array(
    [
        [0.839, 0.153, 0.157],  # UAV1 (leader): red
        [0.122, 0.467, 0.706],  # UAV2: blue
        [0.173, 0.627, 0.173],  # UAV3: green
        [1.000, 0.498, 0.055],  # UAV4: orange
        [0.580, 0.404, 0.741],  # UAV5: purple
        [0.090, 0.745, 0.812],  # cyan
        [0.890, 0.467, 0.761],  # pink
        [0.549, 0.337, 0.294],  # brown
        [0.737, 0.741, 0.133],  # olive
        [0.498, 0.498, 0.498],  # grey
    ]
)
