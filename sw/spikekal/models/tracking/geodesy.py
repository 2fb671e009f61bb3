"""Latitude and longitude (WGS 84, degrees) to local east and north metres.

The filters' constant-velocity model is Cartesian: a track recorded in degrees is put on
the local tangent plane (east, north, up) at a reference point, through Earth-centred
Cartesian coordinates on the WGS 84 ellipsoid at height 0. Over a track of a few hundred
kilometres the plane's east and north differ from distances along the ellipsoid by well
under a part in a thousand, far below any sensor noise these filters see.
"""
from __future__ import annotations

import numpy as np

WGS84_A = 6378137.0                    # semi-major axis, m
WGS84_F = 1.0 / 298.257223563          # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)   # first eccentricity squared


def ecef(lat_deg, lon_deg) -> np.ndarray:
    """Earth-centred Cartesian coordinates (N x 3, metres) of points at height 0."""
    lat, lon = np.radians(np.asarray(lat_deg, dtype=float)), np.radians(np.asarray(lon_deg,
                                                                                  dtype=float))
    radius = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)   # prime vertical
    return np.stack([radius * np.cos(lat) * np.cos(lon), radius * np.cos(lat) * np.sin(lon),
                     radius * (1.0 - WGS84_E2) * np.sin(lat)], axis=-1)


def east_north(lat_deg, lon_deg, origin: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """East and north metres of each point on the tangent plane at ``origin`` (lat, lon)."""
    lat0, lon0 = np.radians(origin[0]), np.radians(origin[1])
    d = ecef(lat_deg, lon_deg) - ecef(origin[0], origin[1])
    east = -np.sin(lon0) * d[..., 0] + np.cos(lon0) * d[..., 1]
    north = (-np.sin(lat0) * np.cos(lon0) * d[..., 0] - np.sin(lat0) * np.sin(lon0) * d[..., 1]
             + np.cos(lat0) * d[..., 2])
    return east, north
