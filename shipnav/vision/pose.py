"""Tag pose from its four corners: ``solvePnPGeneric(SOLVEPNP_IPPE_SQUARE)`` and its ambiguity.

Frames: ``C`` the camera (z along the optical axis, x right in the image, y down); the tag
frame of a :class:`~shipnav.records.TagDetection` has the axes of the pad frame ``M`` (x
starboard, y forward, z up out of the deck) and its origin at the tag centre. A tag is
printed on the deck *upright* when the top of its official image points forward (+y_M) and
its right edge starboard (+x_M); then the AprilTag library corners (bottom-left,
bottom-right, top-right, top-left of the image) sit at, for edge length ``s``::

    c0 = (-s/2, -s/2, 0)   c1 = (s/2, -s/2, 0)   c2 = (s/2, s/2, 0)   c3 = (-s/2, s/2, 0)

(The AprilTag 3 library's own tag frame is x right, y down, z into the tag:
``R_AT_M = diag(1, -1, -1)``; shipnav never exposes it.)

IPPE on a square gives two poses ``T_C_M`` that explain the corners almost equally well
when the tag is small or seen near-frontally (the plane can be tilted either way about the
line of sight). The deck is near level, so its normal ``z_M`` seen in C must point against
gravity: with the IMU's gravity direction ``g_C`` (a unit vector, ``g_C = R_C_E [0, 0, -1]``)
the candidate with the largest ``z_M . (-g_C)`` is kept; without it, the candidate whose
rotation is nearest to the previous frame's; otherwise the one with the smaller
reprojection error.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from shipnav.frames import Transform, so3_log
from shipnav.models.camera import Camera

__all__ = ["PoseCandidate", "choose_pose", "estimate_tag_pose", "tag_corners_M", "tag_pose_candidates"]

# Keep the gravity (or previous-pose) choice unless its reprojection error is this many times worse
# than the best candidate's and above REPROJ_FLOOR_PX: then the geometry, not the prior, decides.
AMBIGUITY_ERROR_RATIO = 4.0
REPROJ_FLOOR_PX = 1.0


def tag_corners_M(size_m: float) -> np.ndarray:
    """The four corners (4, 3) of an upright tag of edge ``size_m`` in its own M-axes frame, AprilTag order."""
    h = 0.5 * size_m
    return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


# IPPE_SQUARE wants (-h, h), (h, h), (h, -h), (-h, -h): AprilTag corners 3, 2, 1, 0.
_IPPE_ORDER = [3, 2, 1, 0]


class PoseCandidate:
    """One IPPE solution: ``T_C_M`` and its RMS reprojection error (px)."""

    __slots__ = ("T_C_M", "reproj_px")

    def __init__(self, T_C_M: Transform, reproj_px: float) -> None:
        self.T_C_M = T_C_M
        self.reproj_px = reproj_px


def tag_pose_candidates(corners_px: np.ndarray, size_m: float, camera: Camera) -> list[PoseCandidate]:
    """Both IPPE solutions for a square tag, best reprojection first (empty if OpenCV finds none)."""
    obj = tag_corners_M(size_m)[_IPPE_ORDER].astype(np.float64)
    img = np.asarray(corners_px, dtype=np.float64).reshape(4, 2)[_IPPE_ORDER]
    try:
        n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, camera.K, camera.D, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    except cv2.error:
        return []
    out = []
    for k in range(int(n)):
        R, _ = cv2.Rodrigues(rvecs[k])
        out.append(PoseCandidate(Transform(R, np.asarray(tvecs[k], dtype=float).ravel()), float(np.ravel(errs)[k])))
    out.sort(key=lambda c: c.reproj_px)
    return out


def _rotation_distance_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return float(np.linalg.norm(so3_log(R_a.T @ R_b)))


def choose_pose(
    candidates: list[PoseCandidate], g_C: np.ndarray | None = None, R_C_M_prev: np.ndarray | None = None
) -> PoseCandidate | None:
    """Resolve IPPE's two-fold ambiguity (module docstring): gravity, else previous pose, else reprojection."""
    if not candidates:
        return None
    best = candidates[0]
    if len(candidates) == 1:
        return best
    if g_C is not None:
        up_C = -np.asarray(g_C, dtype=float) / max(float(np.linalg.norm(g_C)), 1e-12)
        chosen = max(candidates, key=lambda c: float(c.T_C_M.R[:, 2] @ up_C))
    elif R_C_M_prev is not None:
        chosen = min(candidates, key=lambda c: _rotation_distance_rad(c.T_C_M.R, R_C_M_prev))
    else:
        return best
    if chosen.reproj_px > AMBIGUITY_ERROR_RATIO * best.reproj_px and chosen.reproj_px > REPROJ_FLOOR_PX:
        return best
    return chosen


def estimate_tag_pose(
    corners_px: np.ndarray,
    size_m: float,
    camera: Camera,
    g_C: np.ndarray | None = None,
    R_C_M_prev: np.ndarray | None = None,
) -> Transform | None:
    """``T_C_M`` of one tag (M-axes tag frame, origin at its centre) from its AprilTag-order corners."""
    if not (size_m > 0.0 and math.isfinite(size_m)):
        return None
    chosen = choose_pose(tag_pose_candidates(corners_px, size_m, camera), g_C, R_C_M_prev)
    return None if chosen is None else chosen.T_C_M
