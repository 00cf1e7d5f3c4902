"""Pinhole camera mounted on the quadrotor at ``T_Q_C`` (frame C: z along the optical axis,
x to the right of the image, y down the image).

Intrinsics follow OpenCV/ROS conventions: pixel centres at integer coordinates, so the
principal point of a centred camera is ``((w - 1) / 2, (h - 1) / 2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shipnav.config import CameraConfig
from shipnav.frames import Transform

__all__ = ["Camera"]


@dataclass(frozen=True, slots=True, eq=False)
class Camera:
    """Intrinsics ``K`` (3x3), distortion ``D`` (plumb_bob), image size, mounting ``T_Q_C``."""

    width_px: int
    height_px: int
    K: np.ndarray
    D: np.ndarray
    T_Q_C: Transform

    @staticmethod
    def from_config(cfg: CameraConfig) -> Camera:
        fx = (cfg.width_px / 2.0) / math.tan(math.radians(cfg.hfov_deg) / 2.0)
        K = np.array([[fx, 0.0, (cfg.width_px - 1) / 2.0], [0.0, fx, (cfg.height_px - 1) / 2.0], [0.0, 0.0, 1.0]])
        roll, pitch, yaw = (math.radians(a) for a in cfg.rpy_Q_C_deg)
        T_Q_C = Transform.from_euler_zyx(roll, pitch, yaw, np.array(cfg.offset_Q_m, dtype=float))
        return Camera(cfg.width_px, cfg.height_px, K, np.array(cfg.distortion, dtype=float), T_Q_C)

    @property
    def hfov_rad(self) -> float:
        return 2.0 * math.atan((self.width_px / 2.0) / self.K[0, 0])

    def project(self, p_C: np.ndarray) -> np.ndarray:
        """Pixel coordinates of points in C, ``(N, 3) -> (N, 2)`` (or ``(3,) -> (2,)``), no distortion."""
        p = np.asarray(p_C, dtype=float)
        uvw = p @ self.K.T
        return uvw[..., :2] / uvw[..., 2:3]

    def in_view(self, p_C: np.ndarray, margin_px: float = 0.0) -> np.ndarray | bool:
        """Whether points in C are in front of the camera and inside the image (minus ``margin_px``)."""
        p = np.asarray(p_C, dtype=float)
        front = p[..., 2] > 1e-6
        uv = self.project(np.where(front[..., None], p, 1.0))
        lo, hi_u, hi_v = -0.5 + margin_px, self.width_px - 0.5 - margin_px, self.height_px - 0.5 - margin_px
        inside = front & (uv[..., 0] >= lo) & (uv[..., 0] <= hi_u) & (uv[..., 1] >= lo) & (uv[..., 1] <= hi_v)
        return bool(inside) if inside.ndim == 0 else inside
