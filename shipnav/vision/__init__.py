"""Vision: deck and tag rendering, AprilTag detection, PnP pose (see docs/vision.md)."""

from shipnav.vision.detect import DEFAULT_DETECTOR, DETECTORS, FAMILIES, DetectorOptions, TagDetector, get_detector
from shipnav.vision.pipeline import VisionPipeline, detect_tags, pad_sizes, redetect
from shipnav.vision.pose import choose_pose, estimate_tag_pose, tag_corners_M, tag_pose_candidates
from shipnav.vision.render import DeckRenderer, RenderOptions, tag_image

__all__ = [
    "DEFAULT_DETECTOR",
    "DETECTORS",
    "FAMILIES",
    "DeckRenderer",
    "DetectorOptions",
    "RenderOptions",
    "TagDetector",
    "VisionPipeline",
    "choose_pose",
    "detect_tags",
    "estimate_tag_pose",
    "get_detector",
    "pad_sizes",
    "redetect",
    "tag_corners_M",
    "tag_image",
    "tag_pose_candidates",
]
