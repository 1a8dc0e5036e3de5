"""The one conversion between conplan's box convention and SUMO's vehicle convention.

conplan: box centre, heading in radians counter-clockwise from +x (east).
SUMO: front-bumper centre, angle in navigational degrees clockwise from north.
Both the bridge (libsumo) and FCD parsing (authoring) go through these two functions.
"""

from __future__ import annotations

import numpy as np


def heading_to_sumo_angle(heading_rad):
    """Navigational degrees in [0, 360) of a heading in radians."""
    return np.mod(90.0 - np.degrees(heading_rad), 360.0)


def sumo_angle_to_heading(angle_deg):
    """Heading in radians in [-pi, pi) of a navigational angle in degrees."""
    return np.mod(np.radians(90.0 - np.asarray(angle_deg, dtype=float)) + np.pi, 2.0 * np.pi) - np.pi


def centre_to_front(x, y, heading_rad, length_m):
    """Front-bumper position of a box given its centre."""
    half = np.asarray(length_m, dtype=float) / 2.0
    return x + half * np.cos(heading_rad), y + half * np.sin(heading_rad)


def front_to_centre(x, y, heading_rad, length_m):
    """Box centre given the front-bumper position SUMO reports."""
    half = np.asarray(length_m, dtype=float) / 2.0
    return x - half * np.cos(heading_rad), y - half * np.sin(heading_rad)
