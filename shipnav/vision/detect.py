"""AprilTag detectors behind one protocol: the AprilTag 3 reference library and OpenCV's aruco.

Both return :class:`~shipnav.records.TagDetection` records (without pose) in one
convention, whatever the library does internally:

- corners in the AprilTag library order: bottom-left, bottom-right, top-right, top-left of
  the tag's official image (counter-clockwise in the image for an upright tag);
- pixel coordinates with pixel centres at integers (OpenCV/ROS, as ``Camera.K``).
  AprilTag 3 puts pixel centres at +0.5 (its corners are shifted by -0.5 here);
  OpenCV's ``generateImageMarker`` draws each AprilTag dictionary marker rotated by 180 deg
  with respect to the official image and aruco lists corners from the top-left of *its*
  marker clockwise, so aruco corners ``a0..a3`` become ``[a1, a0, a3, a2]``.

Acceptance (16h5 has many look-alikes in clutter): only ``hamming <= max_hamming`` and
``decision_margin >= min_decision_margin`` (AprilTag 3), or aruco with
``errorCorrectionRate = 0`` (exact codes only).

The native detector objects are created once per configuration and kept alive for the
whole process (:func:`get_detector`): one prototype crashed when a pupil-apriltags
detector was destroyed, so shipnav never destroys them.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from shipnav.errors import UsageError
from shipnav.records import TagDetection

__all__ = [
    "DEFAULT_DETECTOR",
    "DETECTORS",
    "FAMILIES",
    "MIN_DECISION_MARGIN",
    "AprilTag3Detector",
    "ArucoTagDetector",
    "DetectorOptions",
    "TagDetector",
    "check_family",
    "family_cells",
    "get_detector",
]

FAMILIES: dict[str, int] = {
    "tag16h5": cv2.aruco.DICT_APRILTAG_16h5,
    "tag25h9": cv2.aruco.DICT_APRILTAG_25h9,
    "tag36h11": cv2.aruco.DICT_APRILTAG_36h11,
}

# Cells across the black square (data bits + one black border cell each side).
_FAMILY_CELLS = {"tag16h5": 6, "tag25h9": 7, "tag36h11": 8}


def family_cells(family: str) -> int:
    """Cells across the black square of a family's tag (16h5: 6, 25h9: 7, 36h11: 8)."""
    check_family(family)
    return _FAMILY_CELLS[family]


def check_family(family: str) -> None:
    if family not in FAMILIES:
        raise UsageError(f"unknown tag family {family!r}; known: {', '.join(FAMILIES)}")


# Decision-margin thresholds per family, chosen on the numbers of analysis/bench_vision.py
# (docs/vision.md): 16h5 has only 5 bits of minimum distance, so clutter decodes into valid
# codes unless weak decodes are refused; 36h11 (11 bits) needs no threshold.
MIN_DECISION_MARGIN: dict[str, float] = {"tag16h5": 30.0, "tag25h9": 15.0, "tag36h11": 0.0}


@dataclass(frozen=True, slots=True)
class DetectorOptions:
    """Detector settings (AprilTag 3 names; aruco uses ``max_hamming`` only as 'exact codes')."""

    quad_decimate: float = 1.0  # AprilTag 3: 1 keeps the range of a 15 cm tag at 376x240 (paper: 5 m)
    quad_sigma: float = 0.0
    refine_edges: bool = True
    decode_sharpening: float = 1.0  # library default 0.25; 1.0 takes a 15 cm 16h5 tag from ~63 % to ~90 % at 5 m
    max_hamming: int = 0
    min_decision_margin: float | None = None  # None: the family's default (MIN_DECISION_MARGIN)

    def margin_for(self, family: str) -> float:
        """The decision-margin threshold in force for ``family``."""
        return MIN_DECISION_MARGIN[family] if self.min_decision_margin is None else self.min_decision_margin


class TagDetector(Protocol):
    """A tag detector: one gray uint8 image in, detections (no pose) out, in the module's convention."""

    name: str
    family: str

    def detect(self, image: np.ndarray) -> list[TagDetection]: ...


def _keep_alive(obj: object) -> None:
    # A deliberate, bounded leak (one per configuration): the refcount never reaches zero, so the
    # native destructor never runs, not even at interpreter shutdown.
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


class AprilTag3Detector:
    """The AprilTag 3 reference library (pupil-apriltags bindings)."""

    name = "apriltag3"

    def __init__(self, family: str, options: DetectorOptions) -> None:
        import pupil_apriltags

        check_family(family)
        self.family = family
        self.options = options
        self._det = pupil_apriltags.Detector(
            families=family,
            nthreads=1,
            quad_decimate=options.quad_decimate,
            quad_sigma=options.quad_sigma,
            refine_edges=int(options.refine_edges),
            decode_sharpening=options.decode_sharpening,
        )
        _keep_alive(self._det)
        self._min_margin = options.margin_for(family)

    def detect(self, image: np.ndarray) -> list[TagDetection]:
        img = np.ascontiguousarray(image, dtype=np.uint8)
        out = []
        for d in self._det.detect(img):
            if d.hamming > self.options.max_hamming or d.decision_margin < self._min_margin:
                continue
            out.append(
                TagDetection(
                    family=self.family,
                    tag_id=int(d.tag_id),
                    corners_px=np.asarray(d.corners, dtype=float) - 0.5,
                    decision_margin=float(d.decision_margin),
                    hamming=int(d.hamming),
                    center_px=np.asarray(d.center, dtype=float) - 0.5,
                    homography=np.asarray(d.homography, dtype=float),
                )
            )
        return out


class ArucoTagDetector:
    """OpenCV's aruco detector with an AprilTag dictionary (AprilTag corner refinement)."""

    name = "aruco"

    def __init__(self, family: str, options: DetectorOptions) -> None:
        check_family(family)
        self.family = family
        self.options = options
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        params.errorCorrectionRate = 0.0 if options.max_hamming == 0 else 0.6
        params.minMarkerPerimeterRate = 0.02  # allow ~8 px tags at 376x240 (default 0.03)
        self._det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(FAMILIES[family]), params)
        _keep_alive(self._det)

    def detect(self, image: np.ndarray) -> list[TagDetection]:
        corners, ids, _ = self._det.detectMarkers(np.ascontiguousarray(image, dtype=np.uint8))
        out = []
        if ids is None:
            return out
        for c, tag_id in zip(corners, ids.ravel(), strict=True):
            a = np.asarray(c, dtype=float).reshape(4, 2)
            corners_px = a[[1, 0, 3, 2]]
            out.append(
                TagDetection(family=self.family, tag_id=int(tag_id), corners_px=corners_px, center_px=_diagonal_intersection(corners_px))
            )
        return out


def _diagonal_intersection(c: np.ndarray) -> np.ndarray:
    """Image of the tag centre: the intersection of the quad's diagonals (c0-c2, c1-c3)."""
    l1 = np.cross(np.append(c[0], 1.0), np.append(c[2], 1.0))
    l2 = np.cross(np.append(c[1], 1.0), np.append(c[3], 1.0))
    p = np.cross(l1, l2)
    return p[:2] / p[2] if abs(p[2]) > 1e-12 else c.mean(axis=0)


DETECTORS: dict[str, type] = {"apriltag3": AprilTag3Detector, "aruco": ArucoTagDetector}
DEFAULT_DETECTOR = "apriltag3"

_CACHE: dict[tuple[str, str, DetectorOptions], TagDetector] = {}


def get_detector(name: str = DEFAULT_DETECTOR, family: str = "tag16h5", options: DetectorOptions | None = None) -> TagDetector:
    """The process-wide detector for (name, family, options), created on first use and never destroyed."""
    if name not in DETECTORS:
        raise UsageError(f"unknown detector {name!r}; known: {', '.join(DETECTORS)}")
    check_family(family)
    key = (name, family, options or DetectorOptions())
    if key not in _CACHE:
        _CACHE[key] = DETECTORS[name](family, key[2])
    return _CACHE[key]
