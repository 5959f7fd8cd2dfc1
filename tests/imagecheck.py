"""pytest helper: compare a rendered image with a golden PNG (the check `fapplayer compare` makes).

FAPPLAYER_UPDATE_GOLDEN=1 (what `make golden` sets) rewrites the golden instead of comparing.
On a failure the actual image and a diff heat-map are written beside the system temp dir and
named in the message.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

from fapplayer.output.compare import Comparison, Tolerance, compare_images, diff_heatmap, load_rgb
from fapplayer.images import save_png

UPDATE_ENV = "FAPPLAYER_UPDATE_GOLDEN"


def updating_goldens() -> bool:
    """True when goldens are being rewritten (`make golden`)."""
    return os.environ.get(UPDATE_ENV, "") not in ("", "0")


def assert_images_close(actual: np.ndarray, golden_path: str | os.PathLike, tolerance: Tolerance | None = None) -> Comparison | None:
    """Fail unless `actual` matches the golden within `tolerance`; returns the scores."""
    golden_path = Path(golden_path)
    if updating_goldens():
        save_png(actual, golden_path)
        return None
    if not golden_path.exists():
        pytest.fail(f"golden image {golden_path} is missing: run `make golden` to create it")
    golden = load_rgb(golden_path)
    tolerance = tolerance or Tolerance()
    if golden.shape != actual.shape:
        pytest.fail(f"{golden_path.name}: size {actual.shape[1]}x{actual.shape[0]} != golden {golden.shape[1]}x{golden.shape[0]}")
    result = compare_images(actual, golden)
    if not result.passes(tolerance):
        out = Path(tempfile.gettempdir()) / "fapplayer-golden-failures"
        stem = golden_path.stem
        save_png(actual, out / f"{stem}.actual.png")
        save_png(diff_heatmap(actual, golden), out / f"{stem}.diff.png")
        pytest.fail(
            f"{golden_path.name} differs from its golden: {'; '.join(result.failures(tolerance))} "
            f"({result.summary()}); actual and diff in {out}; if the change is deliberate, run `make golden`"
        )
    return result
