"""The candidate courses of the paper's Fig. 3 (the Table 3 simulation study): the paper shows the course only as a
picture with "large curvatures" and left and right turns, so several readings are kept, each a function returning a
fresh :class:`tracksim.core.paths.Course` (``tracksim.studies.reproduce`` chooses among them; the scenario path shape
``figure3`` names them).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from tracksim.core.paths import Arc, Course, Straight

__all__ = ["DEFAULT_FIGURE3_PATH", "FIG3_WAYPOINTS_M", "FIGURE3_PATHS", "ZIGZAG_WAYPOINTS_M"]


def _s_course(radius_m: float) -> Course:
    """Straights joined by half and quarter turns of one radius, alternating left and right (smooth arcs)."""
    r = radius_m
    return Course.from_segments([
        Straight(length_m=10.0), Arc(radius_m=r, angle_rad=math.pi), Straight(length_m=8.0),
        Arc(radius_m=r, angle_rad=-math.pi), Straight(length_m=8.0),
        Arc(radius_m=r, angle_rad=math.pi / 2), Arc(radius_m=r, angle_rad=-math.pi / 2), Straight(length_m=6.0),
        Arc(radius_m=r, angle_rad=-math.pi / 2), Arc(radius_m=r, angle_rad=math.pi / 2),
        Straight(length_m=10.0),
    ])


def _sine_course(amplitude_m: float = 1.5, wavelength_m: float = 8.0, periods: int = 4) -> Course:
    """y = A sin(2πx/λ): always turning, curvature varying continuously (R_min = λ²/(4π²A))."""
    x = np.linspace(0.0, periods * wavelength_m, int(periods * wavelength_m / 0.5) + 1)
    return Course.from_waypoints(np.column_stack([x, amplitude_m * np.sin(2 * np.pi * x / wavelength_m)]))


#: Zig-zag: straight legs with 45–135° corners both ways.
ZIGZAG_WAYPOINTS_M = np.array([
    [0.0, 0.0], [12.0, 0.0], [18.0, 6.0], [12.0, 12.0], [4.0, 12.0], [0.0, 18.0], [6.0, 24.0], [18.0, 24.0],
    [24.0, 18.0], [30.0, 24.0], [40.0, 24.0],
])
#: The chosen Figure-3 course: 10 m legs with right-angle and 120–130° corners, left and right, and a U-turn.
FIG3_WAYPOINTS_M = np.array([
    [0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [20.0, 10.0], [20.0, 0.0], [30.0, 0.0], [35.0, 8.0], [45.0, 8.0],
    [40.0, 16.0], [30.0, 16.0], [25.0, 24.0], [40.0, 24.0],
])

FIGURE3_PATHS: dict[str, Callable[[], Course]] = {
    "arcs-r3": lambda: _s_course(3.0),
    "arcs-r2": lambda: _s_course(2.0),
    "sine": _sine_course,
    "zigzag": lambda: Course.from_waypoints(ZIGZAG_WAYPOINTS_M, smooth=False),
    "zigzag-r0.3": lambda: Course.from_waypoints(ZIGZAG_WAYPOINTS_M, smooth=False, corner_radius_m=0.3),
    "fig3": lambda: Course.from_waypoints(FIG3_WAYPOINTS_M, smooth=False),
    "fig3-r0.3": lambda: Course.from_waypoints(FIG3_WAYPOINTS_M, smooth=False, corner_radius_m=0.3),
    "fig3-r0.6": lambda: Course.from_waypoints(FIG3_WAYPOINTS_M, smooth=False, corner_radius_m=0.6),
}

#: The course of the default Table 3 reconstruction (``tracksim.studies.reproduce.DEFAULT_RECONSTRUCTION``).
DEFAULT_FIGURE3_PATH = "sine"
