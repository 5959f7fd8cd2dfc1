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
import importlib.util
import json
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
    from fapplayer.animate import Animator
    from fapplayer.heads import default_face
    from fapplayer.heads.ict import ict_number, ict_part_vertex
    from fapplayer.mpeg4 import FAPS

    spec = importlib.util.spec_from_file_location("ict_fidelity", args.shared / "tools" / "ict_fidelity.py")
    fid = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fid)
    ict = args.shared / "faces" / "ict"
    with np.load(ict / "expressions_dev.npz") as data:
        names = [str(n) for n in data["names"]]
        shapes = data["displacements"].astype(np.float64)
    unknown = sorted(set(args.names) - set(names))
    if unknown:
        print(f"error: not in the development set: {', '.join(unknown)}", file=sys.stderr)
        return 2
    landmarks = np.asarray(json.loads((ict / "vertex_indices.json").read_text())["idx_to_landmark_verts"])
    face = default_face()
    rest = np.zeros((shapes.shape[1], 3))
    for name, part in face.parts.items():
        rest[ict_number(name, np.arange(len(part.vertices)))] = part.vertices
    number_of = {}
    for k, fp in face.feature_points.items():
        if fp.part is not None and fp.vertex is not None:
            number_of[k] = int(ict_number(fp.part, fp.vertex))
        else:
            number_of[k] = int(np.argmin(np.linalg.norm(rest - np.asarray(fp.position), axis=1)))
    n_face = fid.N_FACE
    owner = [ict_part_vertex(n) for n in range(n_face)]
    animator = Animator(face)
    rig = animator.rig
    # The rig's vertices in ICT's numbering, and each first-level control's own vertex.
    ict_of = np.concatenate([ict_number(p, np.arange(rig.slices[p].stop - rig.slices[p].start)) for p in rig.parts])
    control_vertex = {int(rig.control_of[j]): rig.control_vertex[cid]
                      for j, cid in enumerate(rig.control_ids) if cid in rig.control_vertex}
    on_face = ict_of < n_face

    def figure(posed: np.ndarray, d: np.ndarray, mask: np.ndarray) -> float:
        err = np.linalg.norm(posed - d[:n_face], axis=1)[mask].mean()
        return float(err / np.linalg.norm(d[:n_face], axis=1)[mask].mean())

    now_all, ceiling_all = [], []
    for name in args.names or names:
        d = shapes[names.index(name)]
        mask = fid.moved_mask(d, rest, landmarks)
        values = fid.encode(face, number_of, d, rest)
        pose = animator.pose(values)
        now = figure(np.array([pose.parts[p][i] for p, i in owner]) - rest[:n_face], d, mask)
        dq = np.zeros((len(rig.controls), 3))
        for c, i in control_vertex.items():
            dq[c] = d[ict_of[i]]
        moved = rig.deformer.deform(dq) - rig.rest
        placed = np.zeros((n_face, 3))
        placed[ict_of[on_face]] = moved[on_face]
        ceiling = figure(placed, d, mask)
        now_all.append(now)
        ceiling_all.append(ceiling)
        sent = " ".join(f"{k + 1}:{values[k]:.0f}" for k in np.flatnonzero(np.abs(values) >= 1))
        print(f"{name:18s} now {now:.3f}  ceiling {ceiling:.3f}  sent {sent}")
    print(f"mean: now {np.mean(now_all):.3f}, ceiling {np.mean(ceiling_all):.3f} over {len(now_all)} expressions")
    print("(FAP numbers: " + ", ".join(f"{f.number} {f.name}" for f in FAPS if f.number in (19, 21, 23, 25)) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())
