"""Draw detections on an image (for ``shipnav detect --annotate`` and for looking at renders)."""

from __future__ import annotations

import cv2
import numpy as np

from shipnav.models.camera import Camera
from shipnav.records import TagDetection

__all__ = ["draw_detections"]


def draw_detections(
    image: np.ndarray, detections: tuple[TagDetection, ...] | list[TagDetection], camera: Camera | None = None
) -> np.ndarray:
    """A BGR copy of ``image`` with each tag's outline, first corner (bottom-left), id and, with a pose, its axes.

    Axes of the tag frame (M's axes): x red (starboard), y green (forward), z blue (up), half the tag's size long.
    """
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    for det in detections:
        c = np.asarray(det.corners_px, dtype=float)
        pts = np.round(c).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(out, [pts], True, (0, 255, 0), 1, cv2.LINE_AA)
        cv2.circle(out, tuple(int(v) for v in np.round(c[0])), 3, (0, 0, 255), -1)
        centre = c.mean(axis=0)
        cv2.putText(
            out, str(det.tag_id), (int(centre[0]) + 4, int(centre[1]) - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 255, 255), 1, cv2.LINE_AA
        )
        if det.T_C_M is not None and camera is not None:
            edge = float(np.linalg.norm(c[1] - c[0]))
            depth = max(float(det.T_C_M.p[2]), 1e-6)
            length_m = 0.5 * edge * depth / float(camera.K[0, 0])
            axes_M = np.array([[0.0, 0.0, 0.0], [length_m, 0.0, 0.0], [0.0, length_m, 0.0], [0.0, 0.0, length_m]])
            p_C = det.T_C_M @ axes_M
            if np.all(p_C[:, 2] > 1e-6):
                uv = np.round(camera.project_distorted(p_C)).astype(int)
                for k, color in ((1, (0, 0, 255)), (2, (0, 255, 0)), (3, (255, 0, 0))):
                    cv2.line(out, tuple(uv[0]), tuple(uv[k]), color, 2, cv2.LINE_AA)
    return out
