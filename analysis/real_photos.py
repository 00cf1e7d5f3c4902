"""Tag detection on real photographs: shipnav's defaults against AprilTag 3's library defaults.

    python analysis/real_photos.py [DIR]     # DIR: ../shared/data/apriltag/pupil (default)

The pupil-apriltags test photographs (36h11 tags, 6.5 cm) are read in place. A tag counts as
found when the right id is detected in an image that shows it; the ids each image shows are
those of ``tests/vision/test_real_images.py`` (``EXPECTED``, and tag 76 in every rotation
image). For each setting it prints the tags found, detections with an id the image does not
show, and the largest corner distance from the reference (AprilTag 3 at full resolution:
decimate 1, sharpening 0.25) over the tags both found. The machine, commit and date are
printed with the table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import provenance

from shipnav.io.images import read_image
from shipnav.vision.detect import DetectorOptions, get_detector

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DIR = (ROOT / ".." / "shared" / "data" / "apriltag" / "pupil").resolve()
MULTIPLE = {22, 24, 58, 85, 144, 198}
EXPECTED = {
    "test_image.png": {60, 82, 318, 328, 387},
    "test_image_multiple_01.png": MULTIPLE,
    "test_image_multiple_02.png": MULTIPLE - {58},
    "test_image_multiple_03.png": MULTIPLE,
    "test_image_multiple_04.png": MULTIPLE,
    "test_image_multiple_05.png": MULTIPLE - {58, 144},
}
ROTATION_TAG = 76

# (label, options); the library's defaults are pupil_apriltags.Detector's: decimate 2, sharpening 0.25.
SETTINGS = [
    ("shipnav default (decimate 1, sharpening 1.0, hamming 0)", DetectorOptions()),
    (
        "AprilTag 3 library defaults (decimate 2, sharpening 0.25)",
        DetectorOptions(quad_decimate=2.0, decode_sharpening=0.25, max_hamming=2),
    ),
    ("decimate 1, sharpening 0.25, hamming <= 2", DetectorOptions(quad_decimate=1.0, decode_sharpening=0.25, max_hamming=2)),
    ("decimate 2, sharpening 1.0, hamming 0", DetectorOptions(quad_decimate=2.0)),
]
REFERENCE = DetectorOptions(quad_decimate=1.0, decode_sharpening=0.25, max_hamming=2)


def expected_tags(folder: Path) -> dict[str, set[int]]:
    """Image name -> the tag ids it shows, for the images present in ``folder``."""
    out = {name: ids for name, ids in EXPECTED.items() if (folder / name).is_file()}
    out.update({p.name: {ROTATION_TAG} for p in sorted(folder.glob("test_image_rotation_*.png"))})
    return out


def evaluate(folder: Path, options: DetectorOptions, family: str = "tag36h11") -> dict[str, float]:
    """``found``, ``expected``, ``wrong`` (ids an image does not show), ``max_corner_px`` (against the reference)."""
    expected = expected_tags(folder)
    found = wrong = 0
    worst = 0.0
    for name, ids in expected.items():
        image = read_image(folder / name)
        ref = {d.tag_id: d.corners_px for d in get_detector("apriltag3", family, REFERENCE).detect(image)}
        for d in get_detector("apriltag3", family, options).detect(image):
            if d.tag_id not in ids:
                wrong += 1
                continue
            found += 1
            if d.tag_id in ref:
                worst = max(worst, float(np.max(np.linalg.norm(d.corners_px - ref[d.tag_id], axis=1))))
    return {"found": found, "expected": sum(len(v) for v in expected.values()), "wrong": wrong, "max_corner_px": worst}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", type=Path, default=DEFAULT_DIR)
    args = ap.parse_args()
    if not expected_tags(args.folder):
        print(f"{args.folder}: no pupil-apriltags test photographs here", file=sys.stderr)
        return 2
    print(f"{len(expected_tags(args.folder))} photographs in {args.folder}")
    print("| setting | tags found | wrong ids | largest corner distance from the reference |")
    print("| --- | --- | --- | --- |")
    for label, options in SETTINGS:
        r = evaluate(args.folder, options)
        print(f"| {label} | {r['found']} of {r['expected']} | {r['wrong']} | {r['max_corner_px']:.2f} px |")
    print(f"\n{provenance.stamp()}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
