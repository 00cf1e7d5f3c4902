"""Detector comparison on rendered frames: range, pose error, false positives, time.

    python analysis/bench_vision.py [--poses 100] [--fp-frames 1000] [--seed 0]

Scenes: the paper's camera (376x240, 60 deg horizontal field of view), one 15 cm tag16h5
on the cluttered deck (shipnav.vision.render), random views up to 35 deg off nadir with the
tag anywhere in the image (shipnav.vision.scenes), random body rates (motion blur), noise
and exposure changes. A detection counts when the right id is found with its corners within
2 px (RMS) of the truth. Pose error at 2 m: tag position error (median, 95th percentile) and
range bias (median of (|p| - |p_true|) / |p_true|). False positives: any detection in
tag-free frames of 10 different decks seen from 1-10 m. Times on one core (cv2 threads = 1).
The margin sweep re-scores AprilTag 3 detections at decision-margin thresholds.
"""

from __future__ import annotations

import argparse
import math
import time

import cv2
import numpy as np

from shipnav.config import PadTagConfig, Scenario
from shipnav.frames import so3_log
from shipnav.models.camera import Camera
from shipnav.vision.detect import DetectorOptions, get_detector
from shipnav.vision.pose import estimate_tag_pose, tag_corners_M
from shipnav.vision.render import DeckRenderer
from shipnav.vision.scenes import random_view

FAMILY = "tag16h5"
SIZE_M = 0.15
RANGES_M = (1.0, 2.0, 3.0, 4.0, 5.0, 5.5, 6.0, 7.0)
CONFIGS = {
    "apriltag3 dec 1, sharpening 0.25": ("apriltag3", DetectorOptions(quad_decimate=1.0, decode_sharpening=0.25, min_decision_margin=0.0)),
    "apriltag3 dec 1, sharpening 1.0": ("apriltag3", DetectorOptions(quad_decimate=1.0, decode_sharpening=1.0, min_decision_margin=0.0)),
    "apriltag3 dec 2, sharpening 1.0": ("apriltag3", DetectorOptions(quad_decimate=2.0, decode_sharpening=1.0, min_decision_margin=0.0)),
    "aruco subpix": ("aruco", DetectorOptions()),
}
MARGINS = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0)


def _views(camera: Camera, rng: np.random.Generator, r: float, n: int) -> list:
    margin = camera.K[0, 0] * SIZE_M * 0.75 / r + 4.0
    return [(random_view(rng, camera, r, 35.0, margin_px=margin), rng.normal(0.0, 0.3, 3)) for _ in range(n)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=100, help="random views per range")
    ap.add_argument("--fp-frames", type=int, default=1000, help="tag-free frames for the false-positive count")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    ss = np.random.SeedSequence(args.seed)
    view_ss, noise_ss, fp_ss = ss.spawn(3)
    camera = Camera.from_config(Scenario().camera)
    pad = (PadTagConfig(tag_id=0, size_m=SIZE_M, offset_M_m=(0.0, 0.0)),)
    renderer = DeckRenderer(camera, FAMILY, pad, np.random.default_rng(noise_ss), texture_seed=1)
    view_rng = np.random.default_rng(view_ss)
    views = {r: _views(camera, view_rng, r, args.poses) for r in RANGES_M}
    frames = {r: [] for r in RANGES_M}
    t_render = []
    for r in RANGES_M:
        for T_C_M, omega in views[r]:
            t0 = time.perf_counter()
            img = renderer.render(T_C_M, omega)
            t_render.append(time.perf_counter() - t0)
            frames[r].append((img, T_C_M, renderer.project_corners(T_C_M)[0]))
    print(f"render: {1e3 * np.median(t_render):.2f} ms/frame median, {1e3 * np.percentile(t_render, 95):.2f} ms p95 (376x240, one core)")

    # Tag-free frames: 10 decks, random views from 1-10 m of random deck points.
    fp_rng = np.random.default_rng(fp_ss)
    fp_frames = []
    n_decks = 10
    for k in range(n_decks):
        deck = DeckRenderer(camera, FAMILY, (), np.random.default_rng(fp_rng.integers(1 << 32)), texture_seed=100 + k)
        for _ in range(args.fp_frames // n_decks):
            target = np.array([*fp_rng.uniform(-4.0, 4.0, 2), 0.0])
            T_C_M = random_view(fp_rng, camera, fp_rng.uniform(1.0, 10.0), 35.0, target_M=target)
            fp_frames.append(deck.render(T_C_M, fp_rng.normal(0.0, 0.3, 3)))

    gravity_C = lambda T: -T.R[:, 2]  # noqa: E731 - deck normal as the IMU would give it (level deck)
    for label, (name, options) in CONFIGS.items():
        det = get_detector(name, FAMILY, options)
        print(f"\n== {label} ==")
        margins_true: dict[float, list[float]] = {r: [] for r in RANGES_M}
        t_det, t_pose = [], []
        rates = []
        for r in RANGES_M:
            hits = 0
            pos_err, range_rel, att_err, corner_err = [], [], [], []
            for img, T_C_M, corners_true in frames[r]:
                t0 = time.perf_counter()
                dets = det.detect(img)
                t_det.append(time.perf_counter() - t0)
                for d in dets:
                    if d.tag_id != 0:
                        continue
                    rms = float(np.sqrt(np.mean(np.sum((d.corners_px - corners_true) ** 2, axis=1))))
                    if rms > 2.0:
                        continue
                    hits += 1
                    margins_true[r].append(d.decision_margin)
                    t0 = time.perf_counter()
                    T = estimate_tag_pose(d.corners_px, SIZE_M, camera, g_C=gravity_C(T_C_M))
                    t_pose.append(time.perf_counter() - t0)
                    if T is not None:
                        pos_err.append(float(np.linalg.norm(T.p - T_C_M.p)))
                        range_rel.append((np.linalg.norm(T.p) - np.linalg.norm(T_C_M.p)) / np.linalg.norm(T_C_M.p))
                        att_err.append(math.degrees(float(np.linalg.norm(so3_log(T.R.T @ T_C_M.R)))))
                    corner_err.append(rms)
                    break
            rate = hits / len(frames[r])
            rates.append(rate)
            line = f"  range {r:4.1f} m: detected {100 * rate:5.1f} %"
            if pos_err:
                line += (
                    f"  pos err median {100 * np.median(pos_err):5.2f} cm p95 {100 * np.percentile(pos_err, 95):5.2f} cm"
                    f"  range bias {100 * np.median(range_rel):+5.2f} %  att err median {np.median(att_err):5.2f} deg"
                    f"  corner rms {np.median(corner_err):.2f} px"
                )
            print(line)
        reach = max([r for r, rate in zip(RANGES_M, rates, strict=True) if rate >= 0.9], default=0.0)
        print(f"  farthest range with >= 90 % detected: {reach:.1f} m")
        fps = []
        t_fp = []
        for img in fp_frames:
            t0 = time.perf_counter()
            dets = det.detect(img)
            t_fp.append(time.perf_counter() - t0)
            fps.extend(d.decision_margin for d in dets)
        t_all = t_det + t_fp
        print(f"  false positives in {len(fp_frames)} tag-free frames: {len(fps)}")
        print(
            f"  detect: {1e3 * np.median(t_all):.2f} ms/frame median, {1e3 * np.percentile(t_all, 95):.2f} ms p95;"
            f" pose {1e3 * np.median(t_pose) if t_pose else float('nan'):.3f} ms/tag"
        )
        total = np.median(t_render) + np.median(t_all) + (np.median(t_pose) if t_pose else 0.0)
        print(f"  render + detect + pose: {1e3 * total:.2f} ms/frame (sum of medians, one core)")
        if name == "apriltag3":
            print("  decision-margin sweep: detected % per range, farthest >= 90 %, false positives")
            for m in MARGINS:
                pct = [100.0 * sum(1 for v in margins_true[r] if v >= m) / len(frames[r]) for r in RANGES_M]
                far = max([r for r, p in zip(RANGES_M, pct, strict=True) if p >= 90.0], default=0.0)
                fp = sum(1 for v in fps if v >= m)
                cells = " ".join(f"{p:5.1f}" for p in pct)
                print(f"    margin >= {m:4.0f}: {cells}  reach {far:.1f} m  FP {fp}")
    _ = tag_corners_M  # the corner convention the truth above uses (render.project_corners)


if __name__ == "__main__":
    main()
