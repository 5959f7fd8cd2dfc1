"""Image comparison for regression checks: PSNR, SSIM (scikit-image), a worst-patch SSIM, a diff heat-map.

Mean PSNR and SSIM forgive a small local change on a big picture (a mouth that did not open is a
few hundred pixels of a 160x120 frame); the worst patch, the lowest mean SSIM over the tiles of
the SSIM map, does not, while scattered edge differences between rasterisers stay above it.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..errors import FapplayerError
from ..images import open_image

PATCH = 8  # pixels per side of the tiles the worst-patch score is taken over (smaller images: one tile)
MIN_SIDE = 3  # SSIM's smallest window: a structure score needs at least 3x3 pixels


@dataclass(frozen=True)
class Tolerance:
    """Lowest acceptable scores; an image pair passes when it meets all three."""

    psnr: float = 30.0  # dB
    ssim: float = 0.95
    patch_ssim: float = 0.5

    @classmethod
    def parse(cls, text: str | None) -> "Tolerance":
        """From "psnr=30,ssim=0.95,patch=0.5" (any subset; the rest keep their defaults)."""
        if not text:
            return cls()
        values = {}
        names = {"psnr": "psnr", "ssim": "ssim", "patch": "patch_ssim", "patch_ssim": "patch_ssim"}
        for item in text.split(","):
            key, sep, value = item.partition("=")
            key = key.strip().lower()
            if not sep or key not in names:
                raise FapplayerError(f"bad tolerance item {item.strip()!r}: expected psnr=DB, ssim=X or patch=X (e.g. psnr=30,ssim=0.95)")
            try:
                number = float(value)
            except ValueError:
                number = float("nan")
            lo, hi = (-math.inf, math.inf) if key == "psnr" else (-1.0, 1.0)
            if not lo <= number <= hi or (key == "psnr" and number == -math.inf):
                what = "a number of dB (or inf: identical only)" if key == "psnr" else "a number from -1 to 1"
                raise FapplayerError(f"bad tolerance value {value.strip()!r} for {key}: expected {what}")
            values[names[key]] = number
        return cls(**values)


@dataclass(frozen=True)
class Comparison:
    """How close two images are."""

    psnr: float  # dB; inf when identical
    ssim: float  # mean structural similarity, 1 when identical
    patch_ssim: float  # the lowest mean SSIM over PATCH x PATCH tiles
    max_diff: int  # largest channel difference, 0..255
    changed_share: float  # share of pixels differing by more than 32 levels in some channel

    def passes(self, tolerance: Tolerance) -> bool:
        """True when every score meets `tolerance`."""
        return self.psnr >= tolerance.psnr and self.ssim >= tolerance.ssim and self.patch_ssim >= tolerance.patch_ssim

    def failures(self, tolerance: Tolerance) -> list[str]:
        """Which scores miss the tolerance, as readable phrases."""
        out = []
        if self.psnr < tolerance.psnr:
            out.append(f"PSNR {self.psnr:.2f} dB < {tolerance.psnr:g}")
        if self.ssim < tolerance.ssim:
            out.append(f"SSIM {self.ssim:.4f} < {tolerance.ssim:g}")
        if self.patch_ssim < tolerance.patch_ssim:
            out.append(f"worst-patch SSIM {self.patch_ssim:.3f} < {tolerance.patch_ssim:g}")
        return out

    def summary(self) -> str:
        """One line with all scores."""
        return (f"PSNR {self.psnr:.2f} dB, SSIM {self.ssim:.4f}, worst patch {self.patch_ssim:.3f}, "
                f"max diff {self.max_diff}, changed {100 * self.changed_share:.2f} %")


def load_rgb(path: str | os.PathLike) -> np.ndarray:
    """An image file as (h, w, 3) uint8 RGB; FapplayerError when it cannot be read."""
    return np.asarray(open_image(path, "image").convert("RGB"))


def _ssim_map(a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    from skimage.metrics import structural_similarity

    side = min(a.shape[0], a.shape[1])
    win = min(7, side if side % 2 else side - 1)  # scikit-image needs an odd window within the image
    score, full = structural_similarity(a, b, channel_axis=2, data_range=255, win_size=win, full=True)
    return float(score), full.mean(axis=2)


def compare_images(a: np.ndarray, b: np.ndarray) -> Comparison:
    """Scores of image `a` against `b` (same shape, uint8 RGB)."""
    if a.shape != b.shape:
        raise ValueError(f"image sizes differ: {a.shape[1]}x{a.shape[0]} vs {b.shape[1]}x{b.shape[0]}")
    if min(a.shape[:2]) < MIN_SIDE:
        raise FapplayerError(f"images of {a.shape[1]}x{a.shape[0]} pixels are too small to compare: "
                             f"SSIM needs at least {MIN_SIDE}x{MIN_SIDE}")
    from skimage.metrics import peak_signal_noise_ratio

    diff = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2)
    if not diff.any():
        return Comparison(float("inf"), 1.0, 1.0, 0, 0.0)
    psnr = float(peak_signal_noise_ratio(a, b, data_range=255))
    ssim, smap = _ssim_map(a, b)
    side = min(PATCH, *smap.shape[:2])
    h, w = (smap.shape[0] // side) * side, (smap.shape[1] // side) * side
    tiles = smap[:h, :w].reshape(h // side, side, w // side, side).mean(axis=(1, 3))
    return Comparison(psnr, ssim, float(tiles.min()), int(diff.max()), float((diff > 32).mean()))


def diff_heatmap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(h, w, 3) uint8: `a` in dim grey, with differences from black-red to yellow-white on top."""
    diff = np.abs(a.astype(np.float32) - b.astype(np.float32)).max(axis=2) / 255.0
    level = np.clip(diff * 4.0, 0.0, 1.0)  # a quarter of the range already saturates: small changes show
    grey = a.astype(np.float32).mean(axis=2) * 0.35
    heat = np.stack([np.clip(level * 3, 0, 1), np.clip(level * 3 - 1, 0, 1), np.clip(level * 3 - 2, 0, 1)], axis=2) * 255
    shown = level[..., None] > 0.02
    out = np.where(shown, heat, grey[..., None])
    return out.round().astype(np.uint8)
