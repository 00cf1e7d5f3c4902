"""Random camera poses over the deck, for the detector benchmark and the vision tests.

A view of a target point ``p_M`` on the deck (frame M: x starboard, y forward, z up) from
``range_m`` away, ``off_nadir`` from the deck normal (uniform over the spherical cap up
to ``max_off_nadir_deg``), with the target imaged at a uniformly drawn pixel (``margin_px``
from the border) and a uniform roll about the line of sight. Camera frame C: z optical
axis, x right, y down in the image.
"""

from __future__ import annotations

import math

import numpy as np

from shipnav.frames import Transform, rot_z
from shipnav.models.camera import Camera

__all__ = ["look_at_T_C_M", "random_view"]


def _min_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` onto unit vector ``b``."""
    v = np.cross(a, b)
    c = float(a @ b)
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K * ((1.0 - c) / s**2)


def look_at_T_C_M(p_M_C: np.ndarray, target_M: np.ndarray, pixel: np.ndarray, roll_rad: float, camera: Camera) -> Transform:
    """``T_C_M`` of a camera at ``p_M_C`` that images ``target_M`` at ``pixel``, rolled by ``roll_rad`` about the ray."""
    w_M = np.asarray(target_M, float) - np.asarray(p_M_C, float)
    w_M /= np.linalg.norm(w_M)
    R0 = _min_rotation(w_M, np.array([0.0, 0.0, 1.0]))  # R_C0_M: line of sight onto the optical axis
    d_C = np.linalg.solve(camera.K, np.array([pixel[0], pixel[1], 1.0]))
    d_C /= np.linalg.norm(d_C)
    R_C_M = _min_rotation(np.array([0.0, 0.0, 1.0]), d_C) @ rot_z(roll_rad) @ R0
    return Transform(R_C_M, -(R_C_M @ np.asarray(p_M_C, float)))


def random_view(
    rng: np.random.Generator,
    camera: Camera,
    range_m: float,
    max_off_nadir_deg: float = 35.0,
    target_M: np.ndarray | None = None,
    margin_px: float = 10.0,
) -> Transform:
    """A random ``T_C_M`` looking at ``target_M`` (default the pad origin) from ``range_m`` (module docstring)."""
    target = np.zeros(3) if target_M is None else np.asarray(target_M, float)
    cos_max = math.cos(math.radians(max_off_nadir_deg))
    cos_t = rng.uniform(cos_max, 1.0)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t**2))
    phi = rng.uniform(0.0, 2.0 * math.pi)
    p_M_C = target + range_m * np.array([sin_t * math.cos(phi), sin_t * math.sin(phi), cos_t])
    pixel = np.array([rng.uniform(margin_px, camera.width_px - 1 - margin_px), rng.uniform(margin_px, camera.height_px - 1 - margin_px)])
    return look_at_T_C_M(p_M_C, target, pixel, rng.uniform(-math.pi, math.pi), camera)
