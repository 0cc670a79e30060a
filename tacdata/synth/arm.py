"""A 7-joint arm that follows the task: joint positions, end-effector pose and commands."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ArmTrajectory", "make_arm"]


@dataclass(frozen=True)
class ArmTrajectory:
    """Per-tick arm state.

    Attributes:
        joints_rad: ``(N, 7)`` measured joint positions in radians.
        eef_pose: ``(N, 9)`` TCP position (m) and 6-D rotation (first two matrix columns).
        eef_command: ``(N, 9)`` commanded TCP pose (leads the measured pose by one tick).
        image_xy: ``(N, 2)`` end-effector position in normalised image coordinates.
    """

    joints_rad: np.ndarray
    eef_pose: np.ndarray
    eef_command: np.ndarray
    image_xy: np.ndarray


def make_arm(
    waypoints_xy: list[tuple[int, tuple[float, float]]], n: int, rng: np.random.Generator
) -> ArmTrajectory:
    """Smooth arm motion through image-space waypoints given as ``(frame, (x, y))``."""
    frames = np.array([f for f, _ in waypoints_xy], dtype=np.float64)
    xs = np.array([p[0] for _, p in waypoints_xy])
    ys = np.array([p[1] for _, p in waypoints_xy])
    t = np.arange(n, dtype=np.float64)
    x = _smooth(np.interp(t, frames, xs))
    y = _smooth(np.interp(t, frames, ys))
    home = rng.uniform(-0.3, 0.3, size=7) + np.array([0.0, -0.7, 0.0, 1.6, 0.0, 0.9, 0.0])
    tremor = 0.002 * np.sin(t[:, None] * rng.uniform(0.05, 0.3, size=7) + rng.uniform(0, 6, size=7))
    joints = (
        home
        + np.stack(
            [
                (x - 0.5) * 1.2,
                (y - 0.6) * 0.8,
                (x - 0.5) * 0.3,
                -(y - 0.6) * 1.1,
                (x - 0.5) * 0.4,
                (y - 0.6) * 0.5,
                np.sin(t / n * np.pi) * 0.6,
            ],
            axis=1,
        )
        + tremor
    )
    pos = np.stack([0.35 + 0.4 * y, 0.3 * (x - 0.5), 0.05 + 0.25 * (1 - y)], axis=1)
    yaw = joints[:, 6]
    roll = joints[:, 4] * 0.2
    r1 = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(n)], axis=1)
    r2 = np.stack([-np.sin(yaw) * np.cos(roll), np.cos(yaw) * np.cos(roll), np.sin(roll)], axis=1)
    pose = np.concatenate([pos, r1, r2], axis=1)
    command = np.concatenate([pose[1:], pose[-1:]], axis=0) + rng.normal(0, 2e-4, size=pose.shape)
    return ArmTrajectory(joints_rad=joints, eef_pose=pose, eef_command=command, image_xy=np.stack([x, y], 1))


def _smooth(v: np.ndarray, k: int = 15) -> np.ndarray:
    kernel = np.hanning(k)
    kernel /= kernel.sum()
    padded = np.pad(v, k // 2, mode="edge")
    return np.convolve(padded, kernel, mode="valid")[: len(v)]
