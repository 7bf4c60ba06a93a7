"""Geodetic ↔ local NED, exact WGS-84 through pymap3d (not the thesis's small-angle (2.5))."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    """The NED origin: latitude, longitude (deg) and altitude (m, same datum as the fixes)."""

    lat_deg: float
    lon_deg: float
    alt_m: float


def geodetic_to_ned(origin: GeoOrigin, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
    """Position of a fix in the origin's local NED frame, metres, shape (3,)."""
    n, e, d = pymap3d.geodetic2ned(lat_deg, lon_deg, alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.array([float(n), float(e), float(d)])


def ned_to_geodetic(origin: GeoOrigin, pos_ned: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`geodetic_to_ned`: ``(lat_deg, lon_deg, alt_m)``."""
    lat, lon, alt = pymap3d.ned2geodetic(*(float(v) for v in pos_ned), origin.lat_deg, origin.lon_deg,
                                         origin.alt_m)
    return float(lat), float(lon), float(alt)
