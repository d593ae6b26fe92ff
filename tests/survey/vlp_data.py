"""The VLPCalibration surveys (docs/datasets.md#real-data-the-tests-read): five ceiling LEDs
facing down, a photodiode facing up (``RSS.txt``) or tilted about x (``RSS_0616.txt``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

# From the repository's calibration.cc (the README lists them).
RSS_TXT_LEDS = np.array(
    [(0.26, 0.66, 2.60), (4.61, 0.67, 2.60), (4.57, 4.25, 2.60), (0.18, 4.25, 2.60),
     (2.45, 2.49, 2.60)]
)  # fmt: skip


@dataclass(frozen=True)
class Survey:
    leds: np.ndarray  # (5, 3)
    positions: np.ndarray  # (N, 3) photodiode
    normals: np.ndarray  # (N, 3)
    tilt_deg: np.ndarray  # (N,) about x, towards +y
    rss: np.ndarray  # (N, 5)


def load_rss_txt(directory: Path) -> Survey:
    a = np.loadtxt(directory / "RSS.txt")
    n = len(a)
    return Survey(RSS_TXT_LEDS, a[:, :3], np.tile([0.0, 0.0, 1.0], (n, 1)), np.zeros(n), a[:, 3:8])


def load_rss_0616(directory: Path) -> Survey:
    lines = [ln.split() for ln in (directory / "RSS_0616.txt").read_text().splitlines()]
    lines = [ln for ln in lines if ln]
    rows = np.array([[float(v) for v in ln] for ln in lines[:20]])
    leds = np.array([[float(v) for v in ln] for ln in lines[20:25]])
    tilts = np.repeat(np.array([float(v) for v in lines[25]]), 5)  # four blocks of five rows
    normals = np.column_stack([np.zeros_like(tilts), np.sin(tilts), np.cos(tilts)])
    return Survey(leds, rows[:, :3], normals, np.degrees(tilts), rows[:, 3:8])


def split(n: int, holdout: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A fixed, seeded split: (fit rows, held-out rows)."""
    idx = np.random.default_rng(seed).permutation(n)
    k = round(holdout * n)
    return np.sort(idx[k:]), np.sort(idx[:k])
