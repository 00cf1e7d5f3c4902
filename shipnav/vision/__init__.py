"""Vision: deck and tag rendering, AprilTag detection, PnP pose (see docs/vision.md)."""

from shipnav.vision.codec import decode_image, encode_image, to_camera_image
from shipnav.vision.detect import DEFAULT_DETECTOR, DETECTORS, FAMILIES, DetectorOptions, TagDetector, get_detector
from shipnav.vision.pipeline import Redetector, VisionPipeline, detect_tags, gravity_C, pad_sizes, redetect
from shipnav.vision.pose import choose_pose, estimate_tag_pose, tag_corners_M, tag_pose_candidates
from shipnav.vision.render import DeckRenderer, RenderOptions, tag_image

__all__ = [
    "DEFAULT_DETECTOR",
    "DETECTORS",
    "FAMILIES",
    "DeckRenderer",
    "DetectorOptions",
    "Redetector",
    "RenderOptions",
    "TagDetector",
    "VisionPipeline",
    "choose_pose",
    "decode_image",
    "detect_tags",
    "encode_image",
    "estimate_tag_pose",
    "get_detector",
    "gravity_C",
    "pad_sizes",
    "redetect",
    "tag_corners_M",
    "tag_image",
    "tag_pose_candidates",
    "to_camera_image",
]
