"""Personalisation on the ICT head: whole-mesh error and time of `fit_face`, DFFD alone against
identity modes + DFFD, on random identities (w ~ N(0, 1)) turned, scaled and moved.

    PYTHONPATH=src python benchmarks/bench_fit.py [--trials 5]

Prints, per identity, the whole-mesh RMS error (cm, all 26,719 vertices) of each fit, their
ratio, and the seconds each fit took; then the same with a person of 30 modes fitted by a model
that knows only the first 20 (a stand-in for ICT's 70 modes the project does not ship).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_fit_identity import person, rms  # noqa: E402

from fapplayer.heads import default_face  # noqa: E402
from fapplayer.fit import fit_face  # noqa: E402
from fapplayer.fit import ict_identity_modes_100 as ict_identity_modes  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5)
    args = parser.parse_args()
    head, modes = default_face(), ict_identity_modes()
    fit_face(head, {k: fp.position for k, fp in head.feature_points.items()})  # warm-up (numba, caches)
    for label, known in (("30 modes, all known", 30), ("30 modes, 20 known", 20)):
        print(f"== {label}")
        print("  seed   dffd-only   identity+dffd   ratio   t_dffd   t_identity")
        ratios = []
        for seed in range(args.trials):
            truth = person(head, modes, 100 + seed)
            targets = {k: fp.position for k, fp in truth.feature_points.items()}
            t0 = time.perf_counter()
            plain = fit_face(head, targets)
            t1 = time.perf_counter()
            shaped = fit_face(head, targets, modes={k: m[:known] for k, m in modes.items()})
            t2 = time.perf_counter()
            a, b = rms(plain, truth), rms(shaped, truth)
            ratios.append(b / a)
            print(f"  {seed:4d}   {a:9.4f}   {b:13.4f}   {b / a:5.3f}   {t1 - t0:6.2f}   {t2 - t1:10.2f}")
        print(f"  ratio median {np.median(ratios):.3f}, worst {max(ratios):.3f}")


if __name__ == "__main__":
    main()
