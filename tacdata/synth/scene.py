"""RGB cameras of the synthetic rig: a table-top scene seen from outside and from the wrist."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["SceneCamera"]


class SceneCamera:
    """Draws a table, the objects and the two-finger gripper for one camera.

    Args:
        height: Image height in pixels.
        width: Image width in pixels.
        view: ``third``, ``second_third`` or ``wrist``.
        objects: Number of objects on the table.
        rng: Random generator (colours, layout, noise).
    """

    def __init__(self, height: int, width: int, *, view: str, objects: int, rng: np.random.Generator) -> None:
        self.h, self.w, self.view = height, width, view
        yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
        wood = 0.5 + 0.5 * np.sin(xx / width * 40 + 3 * np.sin(yy / height * 6))
        base = np.stack([150 + 30 * wood, 110 + 25 * wood, 80 + 15 * wood], axis=-1)
        if view != "wrist":
            base[: height // 3] = (200, 205, 210)  # wall behind the table
        self._base = np.clip(base, 0, 255).astype(np.uint8)
        self._colors = [tuple(int(c) for c in rng.integers(30, 230, size=3)) for _ in range(objects)]
        self._spots = [(rng.uniform(0.25, 0.75), rng.uniform(0.55, 0.85)) for _ in range(objects)]
        self._noise = [rng.integers(-3, 4, size=(height, width, 3), dtype=np.int16) for _ in range(4)]
        self._rng = rng

    def render(self, eef_xy: tuple[float, float], width_mm: float, held: int | None, t: int) -> np.ndarray:
        """Frame for end-effector position (0..1 image coordinates), opening and held object."""
        img = self._base.copy()
        h, w = self.h, self.w
        if self.view == "wrist":
            for k, color in enumerate(self._colors):
                if k == held:
                    continue
                ox, oy = self._spots[k]
                dist = np.hypot(ox - eef_xy[0], oy - eef_xy[1])
                r = int(min(h, w) * (0.05 + 0.25 * max(0.0, 1 - dist * 2)))
                cv2.circle(
                    img, (int(w * (0.5 + ox - eef_xy[0])), int(h * (0.5 + oy - eef_xy[1]))), r, color, -1
                )
            if held is not None:
                cv2.circle(img, (w // 2, int(h * 0.62)), int(min(h, w) * 0.22), self._colors[held], -1)
            gap = int(w * (0.08 + 0.35 * width_mm / 100))
            for sx in (w // 2 - gap, w // 2 + gap):
                cv2.rectangle(img, (sx - w // 30, int(h * 0.55)), (sx + w // 30, h - 1), (60, 60, 65), -1)
        else:
            shift = 0.15 if self.view == "second_third" else 0.0
            for k, color in enumerate(self._colors):
                if k == held:
                    continue
                ox, oy = self._spots[k]
                cv2.circle(img, (int(w * (ox - shift)), int(h * oy)), max(2, w // 40), color, -1)
            ex, ey = int(w * (eef_xy[0] - shift)), int(h * eef_xy[1])
            cv2.line(img, (int(w * (0.9 - shift)), 0), (ex, ey - h // 12), (90, 90, 95), max(2, w // 60))
            gap = max(2, int(w / 40 * (0.3 + width_mm / 100)))
            cv2.rectangle(img, (ex - gap - 2, ey - h // 12), (ex - gap + 2, ey), (40, 40, 45), -1)
            cv2.rectangle(img, (ex + gap - 2, ey - h // 12), (ex + gap + 2, ey), (40, 40, 45), -1)
            if held is not None:
                cv2.circle(img, (ex, ey - h // 30), max(2, w // 40), self._colors[held], -1)
        noisy = img.astype(np.int16) + self._noise[t % len(self._noise)]
        image: np.ndarray = np.clip(noisy, 0, 255).astype(np.uint8)
        return image
