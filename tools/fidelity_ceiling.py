#!/usr/bin/env python3
"""What the development set's figure can come to, and what its FAPs say.

For each of the 36 sculpted expressions of ../shared/faces/ict/expressions_dev.npz, with
../shared/tools/ict_fidelity.py's encoding and metric (loaded as they are):

- **sent**: the FAPs the reference encoding sends for it (a tracker's reading of the sculpture),
  those of magnitude 1 or more;
- **now**: the rig's figure (Animator.pose);
- **ceiling**: the figure when every first-level DFFD control of the built-in head (its feature
  points, the lids' margin controls, the followers and the mouth's lining) is placed exactly
  where the sculpture moves its vertex, in all three axes, and the DFFD alone moves the rest
  (no jaw turn, no lid slide). No FAP player can place them so; it is the shape the two-level
  DFFD gives between points that move right, so the gap now - ceiling is the part of the error
  that lies in the points' motion, and the ceiling the part that lies in the shape between them.

Run from the project root:
    PYTHONPATH=src .venv/bin/python tools/fidelity_ceiling.py [--shared ../shared] [NAME ...]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=ROOT.parent / "shared")
    parser.add_argument("names", nargs="*", help="expressions (default: all 36)")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    sys.path.insert(0, str(ROOT / "tools"))
    from fit_open_axes import Bench

    from fapplayer.heads.ict import ict_number
    from fapplayer.mpeg4 import FAPS

    bench = Bench(args.shared)
    unknown = sorted(set(args.names) - set(bench.names))
    if unknown:
        print(f"error: not in the development set: {', '.join(unknown)}", file=sys.stderr)
        return 2
    with np.load(bench.source) as data:
        shapes = data["displacements"].astype(np.float64)
    now = bench.scores(None, args.names or None)
    rig = bench.animator.rig
    n_face = len(bench.rest)
    # The rig's vertices in ICT's numbering, and each first-level control's own vertex.
    ict_of = np.concatenate([ict_number(p, np.arange(rig.slices[p].stop - rig.slices[p].start)) for p in rig.parts])
    control_vertex = {int(rig.control_of[j]): rig.control_vertex[cid]
                      for j, cid in enumerate(rig.control_ids) if cid in rig.control_vertex}
    on_face = ict_of < n_face
    ceilings = []
    for name, (values, d, mask) in zip(bench.names, bench.cases):
        if name not in now:
            continue
        full = shapes[bench.names.index(name)]
        dq = np.zeros((len(rig.controls), 3))
        for c, i in control_vertex.items():
            dq[c] = full[ict_of[i]]
        moved = rig.deformer.deform(dq) - rig.rest
        placed = np.zeros((n_face, 3))
        placed[ict_of[on_face]] = moved[on_face]
        err = np.linalg.norm(placed - d, axis=1)[mask].mean()
        ceilings.append(float(err / np.linalg.norm(d, axis=1)[mask].mean()))
        sent = " ".join(f"{k + 1}:{values[k]:.0f}" for k in np.flatnonzero(np.abs(values) >= 1))
        print(f"{name:18s} now {now[name]:.3f}  ceiling {ceilings[-1]:.3f}  sent {sent}")
    print(f"mean: now {np.mean(list(now.values())):.3f}, ceiling {np.mean(ceilings):.3f} over {len(ceilings)} expressions")
    print("(FAP numbers: " + ", ".join(f"{f.number} {f.name}" for f in FAPS if f.number in (19, 21, 23, 25)) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())
