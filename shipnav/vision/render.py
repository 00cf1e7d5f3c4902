"""Synthetic camera images of the ship's deck and its landing-pad AprilTags.

Frames: ``C`` camera (z along the optical axis, x right, y down in the image), ``M`` pad
frame (x starboard, y forward, z up out of the deck, origin at the pad centre). The deck is
the plane ``z_M = 0``. A point ``(x, y, 0)`` of it projects to the pixel

    u ~ K (R_C_M [x, y, 0]^T + p_C_M) = K [r1 r2 p_C_M] [x, y, 1]^T,

so each planar layer is one homography ``H = K [r1 r2 p_C_M] A`` where ``A`` maps texture
pixels to deck coordinates (texture rows run towards -y_M, columns towards +x_M; pixel
centres at integers, texel ``(i, j)`` covering ``[i, i + 1) x [j, j + 1)`` of its edges).
Layers, painted in order with ``cv2.warpPerspective(..., BORDER_TRANSPARENT)``:

1. the sea (a large coarse texture),
2. the deck (a ``deck_size_m`` square: grain, painted touchdown circle, deck outline, an "H",
   caution stripes, lines, rectangles, stencilled text, rivets, stains; no tag-like codes),
3. each pad tag (``scenario.tag.pad``): the official image (black square of ``size_m``,
   upright: image top towards +y_M) with a one-cell white margin.

Each texture is a mip pyramid; the level whose texel maps to about one pixel at the layer's
reference point is warped (bilinear), which keeps far tags from aliasing. Then the optics and
sensor: Gaussian blur (lens), motion blur along the image flow of the body rates during the
exposure (``flow = f (-omega_y, omega_x) t_exp``; the roll about the optical axis is left
out), exposure gain (log-normal per frame), vignetting ``1 - v r^2`` (``r`` = 1 at the image
corner), shot + read noise ``sigma^2 = read^2 + gain_shot I``, 8-bit quantisation; and, for a
camera with distortion, a remap through the plumb_bob model.

Randomness: texture clutter from ``texture_seed``; per-frame gain and noise from the
renderer's own :class:`numpy.random.Generator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from shipnav.config import PadTagConfig
from shipnav.frames import Transform
from shipnav.models.camera import Camera
from shipnav.vision.detect import FAMILIES, family_cells

__all__ = ["DeckRenderer", "RenderOptions", "tag_image"]


@dataclass(frozen=True, slots=True)
class RenderOptions:
    """How the synthetic frames look; the defaults are a plausible small global-shutter camera."""

    deck_size_m: float = 12.0  # square deck around the pad
    deck_texture_px: int = 1024
    sea_size_m: float = 80.0
    sea_texture_px: int = 512
    tag_px_per_cell: int = 32
    clutter: bool = True
    blur_sigma_px: float = 0.6
    exposure_s: float = 0.004
    gain_log_std: float = 0.15
    mean_gain: float = 1.0
    vignetting: float = 0.25
    read_noise_dn: float = 2.0
    shot_noise_gain: float = 0.03
    tag_black_dn: int = 30
    tag_white_dn: int = 215


def tag_image(family: str, tag_id: int, px_per_cell: int, black_dn: int = 0, white_dn: int = 255) -> np.ndarray:
    """The official (upright) image of a tag with a one-cell white margin, ``(cells + 2) * px_per_cell`` square.

    OpenCV draws its AprilTag markers rotated by 180 deg from the official images: undone here.
    """
    cells = family_cells(family)
    dictionary = cv2.aruco.getPredefinedDictionary(FAMILIES[family])
    marker = cv2.aruco.generateImageMarker(dictionary, int(tag_id), cells * px_per_cell, borderBits=1)
    marker = np.rot90(marker, 2)
    out = np.full(((cells + 2) * px_per_cell,) * 2, 255, np.uint8)
    out[px_per_cell:-px_per_cell, px_per_cell:-px_per_cell] = marker
    return np.where(out > 127, white_dn, black_dn).astype(np.uint8)


class _Layer:
    """A square texture pyramid centred at ``centre_M`` covering ``side_m`` of the deck plane."""

    def __init__(self, texture: np.ndarray, side_m: float, centre_M: tuple[float, float]) -> None:
        self.levels = [texture]
        while self.levels[-1].shape[0] >= 16 and self.levels[-1].shape[0] % 2 == 0:
            t = self.levels[-1]
            self.levels.append(cv2.resize(t, (t.shape[1] // 2, t.shape[0] // 2), interpolation=cv2.INTER_AREA))
        self.side_m = side_m
        self.centre_M = np.array(centre_M, dtype=float)

    def A(self, level: int) -> np.ndarray:
        """Texture pixel (centre convention) of ``level`` -> deck coordinates ``(x_M, y_M, 1)``."""
        n = self.levels[level].shape[0]
        s = self.side_m / n
        x0 = self.centre_M[0] - 0.5 * self.side_m + 0.5 * s
        y0 = self.centre_M[1] + 0.5 * self.side_m - 0.5 * s
        return np.array([[s, 0.0, x0], [0.0, -s, y0], [0.0, 0.0, 1.0]])

    def texel_m(self, level: int) -> float:
        return self.side_m / self.levels[level].shape[0]


class DeckRenderer:
    """Renders what ``camera`` sees of the deck and the pad tags from a camera pose ``T_C_M``."""

    def __init__(
        self,
        camera: Camera,
        family: str,
        pad: tuple[PadTagConfig, ...],
        rng: np.random.Generator,
        options: RenderOptions | None = None,
        texture_seed: int = 0,
    ) -> None:
        self.camera = camera
        self.family = family
        self.pad = pad
        self.options = options or RenderOptions()
        self._rng = rng
        o = self.options
        tex_rng = np.random.default_rng(texture_seed)
        self._sea = _Layer(_sea_texture(o.sea_texture_px, tex_rng), o.sea_size_m, (0.0, 0.0))
        self._deck = _Layer(_deck_texture(o.deck_texture_px, o.deck_size_m, tex_rng, o.clutter), o.deck_size_m, (0.0, 0.0))
        cells = family_cells(family)
        self._tags = [
            _Layer(
                tag_image(family, t.tag_id, o.tag_px_per_cell, o.tag_black_dn, o.tag_white_dn), t.size_m * (cells + 2) / cells, t.offset_M_m
            )
            for t in pad
        ]
        self._setup_geometry()
        h, w = camera.height_px, camera.width_px
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
        self._vignette = (1.0 - o.vignetting * r2).astype(np.float32)
        self._noise_bank = self._rng.standard_normal((2 * h, 2 * w)).astype(np.float32)

    def _setup_geometry(self) -> None:
        """Render canvas: the image itself, or (with distortion) an ideal image with a margin, remapped."""
        cam = self.camera
        self._K = cam.K.copy()
        self._size = (cam.width_px, cam.height_px)
        self._maps: tuple[np.ndarray, np.ndarray] | None = None
        if cam.has_distortion:
            h, w = cam.height_px, cam.width_px
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
            pts = np.stack([xx.ravel(), yy.ravel()], axis=1).reshape(-1, 1, 2)
            ideal = cv2.undistortPoints(pts, cam.K, cam.D, P=cam.K).reshape(h, w, 2)
            lo = np.floor(ideal.reshape(-1, 2).min(axis=0)) - 2
            hi = np.ceil(ideal.reshape(-1, 2).max(axis=0)) + 2
            self._K[0, 2] -= lo[0]
            self._K[1, 2] -= lo[1]
            self._size = (int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1)
            self._maps = ((ideal[..., 0] - lo[0]).astype(np.float32), (ideal[..., 1] - lo[1]).astype(np.float32))
        w, h = self._size
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
        Kinv = np.linalg.inv(self._K)
        self._rays_C = np.stack([xx, yy, np.ones_like(xx)], axis=-1) @ Kinv.T  # (h, w, 3), z = 1

    # -- geometry -------------------------------------------------------------------------
    def _homography(self, T_C_M: Transform, A: np.ndarray) -> np.ndarray:
        P = np.column_stack([T_C_M.R[:, 0], T_C_M.R[:, 1], T_C_M.p])
        return self._K @ P @ A

    def _level(self, layer: _Layer, T_C_M: Transform, ref_M: np.ndarray) -> int:
        """Mip level whose texel spans about one pixel at ``ref_M`` (geometric mean of the two axes)."""
        p = T_C_M.R @ np.array([ref_M[0], ref_M[1], 0.0]) + T_C_M.p
        if p[2] <= 1e-6:
            return len(layer.levels) - 1
        f = float(self._K[0, 0])
        # d(u, v)/d(x_M, y_M) of the pinhole projection at p.
        J = (f / p[2]) * (T_C_M.R[:2, :2] - np.outer(p[:2] / p[2], T_C_M.R[2, :2]))
        px_per_m = math.sqrt(abs(float(np.linalg.det(J))))
        px_per_texel = px_per_m * layer.texel_m(0)
        if px_per_texel <= 0.0:
            return len(layer.levels) - 1
        level = round(math.log2(1.0 / px_per_texel)) if px_per_texel < 1.0 else 0
        return min(max(level, 0), len(layer.levels) - 1)

    def _plane_mask(self, T_C_M: Transform) -> np.ndarray | None:
        """None if every pixel's ray meets the deck plane in front of the camera, else the mask of those that do."""
        n_C = T_C_M.R[:, 2]
        height = float(n_C @ T_C_M.p)  # camera below the plane when >= 0 (the plane faces away)
        w, h = self._size
        corners = self._rays_C[[0, 0, h - 1, h - 1], [0, w - 1, 0, w - 1]]
        denom = corners @ n_C
        # A ray lambda * d meets the plane at lambda = (n . p) / (n . d): in front when n . d < 0.
        if height < 0.0 and np.all(denom < -1e-9):
            return None
        if height >= 0.0:
            return np.zeros((h, w), dtype=bool)
        return (self._rays_C @ n_C) < -1e-9

    # -- rendering ------------------------------------------------------------------------
    def render_clean(self, T_C_M: Transform, tags: bool = True) -> np.ndarray:
        """The noise-free, unblurred image (uint8) of the deck seen from ``T_C_M`` (canvas size); ``tags=False`` leaves the tags out."""
        w, h = self._size
        canvas = np.full((h, w), 90, np.uint8)  # sky / no ground
        mask = self._plane_mask(T_C_M)
        if mask is not None and not mask.any():
            return canvas
        layers = [(self._sea, np.zeros(2)), (self._deck, np.zeros(2))] + ([(t, t.centre_M) for t in self._tags] if tags else [])
        for layer, ref in layers:
            level = self._level(layer, T_C_M, ref)
            H = self._homography(T_C_M, layer.A(level))
            cv2.warpPerspective(layer.levels[level], H, (w, h), dst=canvas, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT)
        if mask is not None:
            canvas[~mask] = 90
        return canvas

    def render(self, T_C_M: Transform, omega_C_radps: np.ndarray | None = None, tags: bool = True) -> np.ndarray:
        """One camera frame (uint8, height x width) of the deck seen from ``T_C_M`` with optics and sensor noise.

        ``tags=False`` renders the deck with the tags covered (occlusion); the noise streams advance the same.
        """
        o = self.options
        img = self.render_clean(T_C_M, tags)
        if o.blur_sigma_px > 0.0:
            img = cv2.GaussianBlur(img, (0, 0), o.blur_sigma_px)
        if omega_C_radps is not None and o.exposure_s > 0.0:
            f = float(self._K[0, 0])
            flow_px = f * o.exposure_s * np.array([-omega_C_radps[1], omega_C_radps[0]], dtype=float)
            kernel = motion_blur_kernel(flow_px)
            if kernel is not None:
                img = cv2.filter2D(img, -1, kernel, borderType=cv2.BORDER_REPLICATE)
        if self._maps is not None:
            img = cv2.remap(img, self._maps[0], self._maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return self._sensor(img)

    def _sensor(self, img: np.ndarray) -> np.ndarray:
        o = self.options
        h, w = img.shape
        gain = o.mean_gain * math.exp(o.gain_log_std * float(self._rng.standard_normal())) if o.gain_log_std > 0 else o.mean_gain
        signal = img.astype(np.float32) * np.float32(gain) * self._vignette
        if o.read_noise_dn > 0.0 or o.shot_noise_gain > 0.0:
            i0, j0 = int(self._rng.integers(0, h)), int(self._rng.integers(0, w))
            noise = self._noise_bank[i0 : i0 + h, j0 : j0 + w]
            sigma = np.sqrt(np.float32(o.read_noise_dn**2) + np.float32(o.shot_noise_gain) * signal)
            signal += noise * sigma
        return np.clip(signal + 0.5, 0.0, 255.0).astype(np.uint8)

    def project_corners(self, T_C_M: Transform) -> list[np.ndarray]:
        """Where each pad tag's corners (AprilTag order) fall in the image (with distortion), one (4, 2) per tag."""
        from shipnav.vision.pose import tag_corners_M

        out = []
        for t in self.pad:
            p_M = tag_corners_M(t.size_m) + np.array([t.offset_M_m[0], t.offset_M_m[1], 0.0])
            out.append(self.camera.project_distorted(T_C_M @ p_M))
        return out


def motion_blur_kernel(flow_px: np.ndarray) -> np.ndarray | None:
    """A normalised line kernel of the image motion ``flow_px`` during the exposure (None if under 0.5 px)."""
    length = float(np.hypot(flow_px[0], flow_px[1]))
    if length < 0.5:
        return None
    half = math.ceil(length / 2.0) + 1
    k = np.zeros((2 * half + 1, 2 * half + 1), np.float32)
    n = max(8, int(4 * length))
    for s in np.linspace(-0.5, 0.5, n):
        x, y = half + s * flow_px[0], half + s * flow_px[1]
        x0, y0 = math.floor(x), math.floor(y)
        fx, fy = x - x0, y - y0
        k[y0, x0] += (1 - fx) * (1 - fy)
        k[y0, x0 + 1] += fx * (1 - fy)
        k[y0 + 1, x0] += (1 - fx) * fy
        k[y0 + 1, x0 + 1] += fx * fy
    return k / k.sum()


# -- textures -------------------------------------------------------------------------------
def _smooth_noise(n: int, cells: int, rng: np.random.Generator) -> np.ndarray:
    coarse = rng.standard_normal((cells, cells)).astype(np.float32)
    return cv2.resize(coarse, (n, n), interpolation=cv2.INTER_CUBIC)


def _sea_texture(n: int, rng: np.random.Generator) -> np.ndarray:
    sea = 55.0 + 12.0 * _smooth_noise(n, 24, rng) + 6.0 * _smooth_noise(n, 96, rng) + 4.0 * rng.standard_normal((n, n))
    return np.clip(sea, 0, 255).astype(np.uint8)


def _deck_texture(n: int, side_m: float, rng: np.random.Generator, clutter: bool) -> np.ndarray:
    """Deck paint with clutter: markings and edges of the kind a ship's deck has, never tag-like codes."""
    px_per_m = n / side_m
    base = 105.0 + 10.0 * _smooth_noise(n, 12, rng) + 5.0 * _smooth_noise(n, 64, rng) + 5.0 * rng.standard_normal((n, n))
    deck = np.clip(base, 0, 255).astype(np.uint8)
    c = n / 2.0

    def px(x_m: float, y_m: float) -> tuple[int, int]:
        return round(c + x_m * px_per_m), round(c - y_m * px_per_m)

    def w(m: float) -> int:
        return max(1, round(m * px_per_m))

    # Edge of the deck (the sea starts outside the texture) and its outline.
    margin = 0.3
    cv2.rectangle(deck, px(-side_m / 2 + margin, side_m / 2 - margin), px(side_m / 2 - margin, -side_m / 2 + margin), 200, w(0.15))
    if clutter:
        cv2.circle(deck, px(0.0, 0.0), w(2.6), 190, w(0.2), cv2.LINE_AA)  # touchdown circle
        hx, hy = -3.6, -3.0
        for x0 in (hx - 0.6, hx + 0.6):
            cv2.rectangle(deck, px(x0 - 0.15, hy + 1.0), px(x0 + 0.15, hy - 1.0), 200, -1)
        cv2.rectangle(deck, px(hx - 0.6, hy + 0.12), px(hx + 0.6, hy - 0.12), 200, -1)
        # Caution stripes along the forward edge.
        y_top = side_m / 2 - 0.9
        for k in range(int(side_m / 0.5)):
            x0 = -side_m / 2 + 0.5 + 0.5 * k
            pts = np.array([px(x0, y_top), px(x0 + 0.25, y_top), px(x0 + 0.45, y_top - 0.35), px(x0 + 0.2, y_top - 0.35)], np.int32)
            cv2.fillPoly(deck, [pts], 25 if k % 2 == 0 else 185)
        for _ in range(14):  # lines (seams, painted guides)
            a = rng.uniform(-side_m / 2, side_m / 2, 2)
            b = a + rng.uniform(-3.0, 3.0, 2)
            cv2.line(deck, px(*a), px(*b), int(rng.choice([40, 170, 200])), w(rng.uniform(0.02, 0.1)), cv2.LINE_AA)
        for _ in range(10):  # hatches, plates, boxes
            a = rng.uniform(-side_m / 2 + 0.5, side_m / 2 - 1.0, 2)
            if np.hypot(*a) < 2.2:  # keep the pad itself clear
                continue
            size = rng.uniform(0.2, 1.0, 2)
            color = int(rng.choice([35, 60, 150, 190]))
            thickness = -1 if rng.random() < 0.5 else w(0.04)
            cv2.rectangle(deck, px(a[0], a[1] + size[1]), px(a[0] + size[0], a[1]), color, thickness)
        letters = "ABCDEFGHJKLMNPRSTUVWXYZ0123456789"
        for _ in range(16):  # stencilled text
            a = rng.uniform(-side_m / 2 + 0.5, side_m / 2 - 1.5, 2)
            if np.hypot(*a) < 2.2:
                continue
            text = "".join(rng.choice(list(letters), int(rng.integers(2, 6))))
            scale = rng.uniform(0.15, 0.5) * px_per_m / 22.0
            cv2.putText(
                deck, text, px(*a), cv2.FONT_HERSHEY_SIMPLEX, scale, int(rng.choice([30, 200])), max(1, int(scale * 2.5)), cv2.LINE_AA
            )
        for _ in range(60):  # rivets, tie-down points
            a = rng.uniform(-side_m / 2, side_m / 2, 2)
            cv2.circle(deck, px(*a), w(rng.uniform(0.01, 0.05)), int(rng.choice([40, 180])), -1, cv2.LINE_AA)
        stains = np.zeros((n, n), np.float32)
        for _ in range(8):
            a = rng.uniform(-side_m / 2, side_m / 2, 2)
            cv2.circle(stains, px(*a), w(rng.uniform(0.2, 0.8)), float(rng.uniform(15, 40)), -1)
        stains = cv2.GaussianBlur(stains, (0, 0), 0.1 * px_per_m)
        deck = np.clip(deck.astype(np.float32) - stains, 0, 255).astype(np.uint8)
    return deck
