"""A vision-based tactile sensor: gel texture with markers, imprints, shear and noise.

The image barely changes in free space (sensor noise, a faint illumination flicker), changes
sharply when an object presses into the gel or leaves it, and drifts slowly while in contact
(shear under load, occasional micro-slip), which is the structure the Q2 diagnostic measures.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["TactileSensor"]

_NOISE_BANK = 8


class TactileSensor:
    """Renders frames of one sensor at a fixed resolution.

    Args:
        height: Image height in pixels.
        width: Image width in pixels.
        imprint: Object shape pressed into the gel (see :class:`TaskPreset`).
        rng: Random generator (texture, marker jitter, noise).
        mirror: Mirror the imprint (the opposite finger sees the object flipped).
    """

    def __init__(
        self, height: int, width: int, *, imprint: str, rng: np.random.Generator, mirror: bool
    ) -> None:
        self.h, self.w = height, width
        self._rng = rng
        yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
        self._grid = (xx, yy)
        self._base = _gel_base(height, width, rng)
        self._markers = _marker_map(height, width, rng)
        height_map = _imprint_height(height, width, imprint, rng, mirror)
        self._imprint = _shade(height_map)
        self._weight = np.asarray(
            cv2.GaussianBlur(height_map, (0, 0), sigmaX=max(2.0, width / 25)), dtype=np.float32
        )
        self._weight /= max(float(self._weight.max()), 1e-6)
        sigma = rng.uniform(0.6, 1.2)
        self._noise = [
            rng.normal(0.0, sigma, size=(height, width, 3)).astype(np.float32) for _ in range(_NOISE_BANK)
        ]
        self._slip = np.zeros(2, dtype=np.float32)

    def render(self, contact: float, shear: tuple[float, float], t: int) -> np.ndarray:
        """One ``(H, W, 3)`` uint8 frame for indentation ``contact`` (0..1) and shear (px)."""
        scale = self.w / 640.0
        if contact > 0 and self._rng.random() < 0.06:
            self._slip += self._rng.normal(0.0, 0.9, size=2).astype(np.float32)  # micro-slip
        if contact == 0:
            self._slip[:] = 0
        dx = (shear[0] + self._slip[0]) * scale
        dy = (shear[1] + self._slip[1]) * scale
        xx, yy = self._grid
        if contact > 0 and (dx or dy):
            map_x = xx - dx * self._weight
            map_y = yy - dy * self._weight
            markers = cv2.remap(self._markers, map_x, map_y, cv2.INTER_LINEAR)
            imprint = cv2.remap(self._imprint, map_x, map_y, cv2.INTER_LINEAR)
        else:
            markers, imprint = self._markers, self._imprint
        flicker = 1.0 + 0.004 * np.sin(t * 0.21)
        img = self._base * (flicker * (1.0 - 0.75 * markers[..., None]))
        if contact > 0:
            img = img + contact * imprint
        img += self._noise[int(self._rng.integers(_NOISE_BANK))]
        frame: np.ndarray = np.clip(img, 0, 255).astype(np.uint8)
        return frame


def _gel_base(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """Illuminated gel: coloured LED gradients, vignetting and a fine elastomer texture."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    u, v = xx / w, yy / h
    tint = rng.uniform(-12, 12, size=3)
    r = 95 + 70 * u + tint[0]
    g = 120 + 45 * (1 - v) + tint[1]
    b = 150 + 60 * (1 - u) * v + tint[2]
    base = np.stack([r, g, b], axis=-1)
    vignette = 1.0 - 0.35 * ((u - 0.5) ** 2 + (v - 0.5) ** 2) * 2
    texture: np.ndarray = cv2.GaussianBlur(
        rng.normal(0, 1, size=(h, w)).astype(np.float32), (0, 0), sigmaX=max(1.0, w / 160)
    )
    texture *= 6.0 / max(float(texture.std()), 1e-6)
    gel: np.ndarray = (base * vignette[..., None] + texture[..., None]).astype(np.float32)
    return gel


def _marker_map(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """Soft dark dots on a slightly irregular grid, 0..1 (1: marker centre)."""
    m: np.ndarray = np.zeros((h, w), dtype=np.float32)
    rows, cols = 9, 12
    radius = max(1, round(min(h, w) / 70))
    for i in range(rows):
        for j in range(cols):
            cy = (i + 0.5) * h / rows + rng.normal(0, h / 400)
            cx = (j + 0.5) * w / cols + rng.normal(0, w / 400)
            cv2.circle(m, (round(cx), round(cy)), radius, (1.0,), -1, lineType=cv2.LINE_AA)
    return cv2.GaussianBlur(m, (0, 0), sigmaX=max(0.6, radius / 2))


def _imprint_height(h: int, w: int, shape: str, rng: np.random.Generator, mirror: bool) -> np.ndarray:
    """Height map (0..1) of the object's contact patch."""
    m: np.ndarray = np.zeros((h, w), dtype=np.float32)
    cx = w * rng.uniform(0.4, 0.6)
    cy = h * rng.uniform(0.4, 0.6)
    angle = rng.uniform(-20, 20)
    if shape == "rect":
        box = ((cx, cy), (w * 0.35, h * 0.22), angle)
        cv2.fillPoly(m, [cv2.boxPoints(box).astype(np.int32)], (1.0,))
    elif shape == "ellipse":
        cv2.ellipse(m, (round(cx), round(cy)), (round(w * 0.3), round(h * 0.3)), angle, 0, 360, (1.0,), -1)
    elif shape == "ridge":
        cv2.ellipse(m, (round(cx), round(cy)), (round(w * 0.4), round(h * 0.07)), angle, 0, 360, (1.0,), -1)
    elif shape == "band":
        cv2.rectangle(m, (0, round(cy - h * 0.18)), (w - 1, round(cy + h * 0.18)), (1.0,), -1)
    else:  # "edge"
        start, end = (round(w * 0.1), round(cy)), (round(w * 0.9), round(cy + h * 0.05))
        cv2.line(m, start, end, (1.0,), max(2, h // 40))
    m = np.asarray(cv2.GaussianBlur(m, (0, 0), sigmaX=max(1.5, w / 60)), dtype=np.float32)
    m /= max(float(m.max()), 1e-6)
    return np.ascontiguousarray(m[:, ::-1]) if mirror else m


def _shade(height_map: np.ndarray) -> np.ndarray:
    """Photometric-stereo-like shading of a height map: bright patch with lit/shadowed rims."""
    gx = cv2.Sobel(height_map, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(height_map, cv2.CV_32F, 0, 1, ksize=3)
    scale = 1.0 / max(float(np.abs(gx).max()), float(np.abs(gy).max()), 1e-6)
    gx, gy = gx * scale, gy * scale
    return np.stack(
        [60 * height_map + 55 * gx, 40 * height_map - 45 * gy, 25 * height_map + 35 * (gy - gx)],
        axis=-1,
    ).astype(np.float32)
