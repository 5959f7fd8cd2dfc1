#!/usr/bin/env python3
"""Rebuild src/fapplayer/animate/data/open_axes.json: the shares of the open-axes rules
(fapplayer.animate.openaxes) that no face's shape gives, fitted to ICT-FaceKit's sculpted
expressions, with how well each holds on expression families left out of the fit.

Data: ../shared/faces/ict/expressions_dev.npz (36 of ICT-FaceKit's sculpted expressions, MIT,
USC ICT) and the reference encoding and metric of ../shared/tools/ict_fidelity.py (used as it
is: a tracker's FAPs of each sculpture, posed on the built-in head, mean vertex error over the
sculpted motion). Method: each share in turn is set to the grid value that minimises the mean
error over the development set with the others held (two rounds). Then, per expression family
(an expression and its mirror twin, e.g. mouthStretch_L/_R; the four eyeLooks are one family),
each share is chosen again on the other families only, from the same one-at-a-time grid, and
the family is scored with those: the "held out" figure. Shares no expression in the set moves
(the gaze's, a falling brow's) keep their anatomical values and say so.

Run from the project root (about ten minutes on two cores):
    PYTHONPATH=src .venv/bin/python tools/fit_open_axes.py [--shared ../shared] [--check]
--check prints the figures without writing the file.
"""
from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "src" / "fapplayer" / "animate" / "data" / "open_axes.json"
#: Share -> (grid, why it is fitted or not). Anatomical ones are not fitted.
GRIDS = {
    "lip_side": [0.4, 0.6, 0.8, 1.0, 1.2],
    "lip_outer": [0.2, 0.4, 0.6, 0.8],
    "crease_lid": [0.0, 0.25, 0.5, 0.75, 1.0],
    "crease_brow": [0.3, 0.5, 0.7, 0.9],
    "nose_base": [0.0, 0.15, 0.3, 0.45, 0.6],
    "cheek_lift": [0.0, 0.25, 0.5, 0.75],
    "cheek_forward": [0.0, 0.2, 0.4, 0.6],
    "cheek_corner": [0.0, 0.25, 0.5, 0.75],
    "cheek_side": [0.0, 0.3, 0.6, 0.9],
    "corner_thrust": [0.0, 0.25, 0.5, 0.75],
    "corner_lip": [0.0, 0.3, 0.6, 0.9],
    "brow_spread": [0.0, 0.15, 0.3, 0.45],
    "squint_in": [0.0, 0.3, 0.6, 0.9, 1.2],
    "squint_cheek": [0.0, 0.3, 0.6, 0.9],
}
ANATOMY = {
    "lip_outer_push": (0.95, "a lip pushed out goes forward as a body: the outer midpoint 0.95 as far as the inner one "
                             "in the set's mouthClose, jawForward and mouthShrugLower (0.5-1.7 cm); not fitted, as the "
                             "metric's optimum (0.6) comes from the set's smallest pushes (mouthShrugUpper's 0.1 cm, "
                             "where the outer lip follows 0.3) and a pucker's large one is what the share is for"),
    "brow_draw": (1.0, "the corrugator's pull at 45 degrees: a falling brow is drawn in as far as it falls "
                       "(no expression of the set lowers a brow)"),
    "lid_lift": (0.4, "a rising cheek lifts the lower lid 0.4 as far: the lid's and the cheekbone's rise in the "
                      "set's cheekSquint (0.20 and 0.48 cm); not fitted, as the set's encoding always sends the "
                      "lid's own FAP, which then decides it"),
    "chin_push": (0.5, "the chin's boss (2.10) comes forward half as far as a lower lip pushed out (the set's "
                       "mouthClose: 0.9 of 8.2's depth, mouthRollLower 0.43 drawn in); not fitted, as the set's "
                       "figure does not move with it (0.6193 to 0.6194 at 0.5) and fear's pushed lower lip stood "
                       "out over the chin"),
    "chin_follow": (0.9, "the chin's boss (2.10) moves 0.86-0.98 as far as the outer lower lip (8.2) relative to the "
                         "jaw in the set's mouthClose, mouthLowerDown and mouthRollLower; not fitted, as the set's "
                         "encoding always sends 2.10's own FAP"),
    "nose_shift": (0.45, "the nose's base (9.15, 9.5, 9.4) goes 0.45 of the way with the lips shifted sideways: "
                         "0.44 of the upper lip's midline (8.1) at 9.15, 0.47-0.49 of the lip below (8.5, 8.6) at "
                         "9.4 and 9.5 in the set's mouthLeft and mouthRight; not fitted, as only that one family "
                         "shifts the lips"),
    "corner_back": (0.15, "a corner stretched out goes back beyond the skin's slope by 0.15 of its outward motion; not "
                        "fitted: the set's optimum (0.45: the sculpted mouthStretch moves 2.4 0.67 cm back for 0.70 out)"
                        " pulls the Song head's corner behind its lip lining in fear (a red drip at the corner, three-"
                        "quarter view), 0.3 too; at 0.15 it is clean (the set's mean 0.5835 against 0.5817)"),
    "brow_slide": (0.7, "a brow slides 0.7 as far in depth as the forehead's profile slope says: the skin bunches as it "
                       "rises and lifts off the bone a little (the set's browOuterUp: 4.3 and 4.5 go back 0.64 and 0.79"
                       " of the slope times their rise); not fitted (only that family raises a brow)"),
    "nose_dorsum": (0.75, "the skin of the nose's dorsum slides 0.75 as far as the tip moves up or down: 0.9-1.2 at "
                          "9.12 and 9.13, 0.7 at 9.14 in the set's mouthPress_L and cheekSquint_L; not fitted (the "
                          "set's figure is flat over 0.5-1.0)"),
    "gaze_side": (0.4, "the lid margin travels sideways 0.4 of the cornea's travel (no expression of the set "
                       "turns an eyeball)"),
    "gaze_lid": (0.8, "the upper lid follows 0.8 of the cornea's vertical travel (no expression of the set "
                      "turns an eyeball)"),
    "gaze_lower": (0.4, "the lower lid moves 0.4 as far as the upper one with the gaze: the ratio of the two "
                        "lids' motion in the set's eyeLookUp and eyeLookDown (0.50 and 0.31)"),
}


def family(name: str) -> str:
    """An expression's family: its name without the side (both eyeLooks' directions are one)."""
    if name.startswith("eyeLook"):
        return "eyeLook"
    for a, b in (("_L", ""), ("_R", ""), ("Left", "LR"), ("Right", "LR")):
        if name.endswith(a):
            return name[: -len(a)] + b
    return name


class Bench:
    """The development set posed through ict_fidelity's encoding, for a given set of shares."""

    def __init__(self, shared: Path):
        spec = importlib.util.spec_from_file_location("ict_fidelity", shared / "tools" / "ict_fidelity.py")
        self.fid = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(self.fid)
        from fapplayer.animate import Animator
        from fapplayer.heads import default_face
        from fapplayer.heads.ict import ict_number, ict_part_vertex

        ict = shared / "faces" / "ict"
        self.source = ict / "expressions_dev.npz"
        with np.load(self.source) as data:
            self.names = [str(n) for n in data["names"]]
            shapes = data["displacements"].astype(np.float64)
        landmarks = np.asarray(json.loads((ict / "vertex_indices.json").read_text())["idx_to_landmark_verts"])
        self.face = face = default_face()
        rest = np.zeros((shapes.shape[1], 3))
        for name, part in face.parts.items():
            rest[ict_number(name, np.arange(len(part.vertices)))] = part.vertices
        number_of = {}
        for k, fp in face.feature_points.items():
            if fp.part is not None and fp.vertex is not None:
                number_of[k] = int(ict_number(fp.part, fp.vertex))
            else:
                number_of[k] = int(np.argmin(np.linalg.norm(rest - np.asarray(fp.position), axis=1)))
        n_face = self.fid.N_FACE
        owner = [ict_part_vertex(i) for i in range(n_face)]
        self.owner_part = np.array([p for p, _ in owner])
        self.owner_index = np.array([i for _, i in owner])
        self.rest = rest[:n_face]
        self.cases = []
        for k, name in enumerate(self.names):
            d = shapes[k]
            mask = self.fid.moved_mask(d, rest, landmarks)
            self.cases.append((self.fid.encode(face, number_of, d, rest), d[:n_face], mask))
        self.animator = Animator(face)

    def scores(self, constants: dict[str, float], names=None) -> dict[str, float]:
        """Relative error per expression with these shares."""
        from fapplayer.animate.openaxes import OpenAxes

        a = self.animator
        a.open_axes = OpenAxes(a.face, a.rig, a.eyes, constants)
        out = {}
        for name, (values, d, mask) in zip(self.names, self.cases):
            if names is not None and name not in names:
                continue
            pose = a.pose(values)
            posed = np.empty_like(self.rest)
            for part in np.unique(self.owner_part):
                m = self.owner_part == part
                posed[m] = pose.parts[part][self.owner_index[m]]
            err = np.linalg.norm(posed - self.rest - d, axis=1)[mask].mean()
            out[name] = float(err / np.linalg.norm(d, axis=1)[mask].mean())
        return out


def fit(bench: Bench, start: dict[str, float], rounds: int = 2) -> tuple[dict[str, float], dict]:
    """Coordinate search over GRIDS; returns the shares and the last round's table
    {share: {grid value: {expression: error}}}."""
    best = dict(start)
    table: dict[str, dict[float, dict[str, float]]] = {}
    for r in range(rounds):
        for name, grid in GRIDS.items():
            table[name] = {}
            for value in grid:
                trial = dict(best, **{name: value})
                table[name][value] = bench.scores(trial)
            best[name] = min(grid, key=lambda g: np.mean(list(table[name][g].values())))
            print(f"  round {r + 1}: {name} = {best[name]} "
                  f"(mean {np.mean(list(table[name][best[name]].values())):.4f})", file=sys.stderr, flush=True)
    return best, table


def held_out(bench: Bench, best: dict[str, float], table: dict) -> dict[str, float]:
    """Per family: each share re-chosen on the other families (one at a time, from the table),
    then the family's expressions scored with them."""
    out = {}
    for fam in sorted({family(n) for n in bench.names}):
        others = [n for n in bench.names if family(n) != fam]
        mine = [n for n in bench.names if family(n) == fam]
        chosen = dict(best)
        for name, by_value in table.items():
            chosen[name] = min(by_value, key=lambda g: np.mean([by_value[g][n] for n in others]))
        out.update(bench.scores(chosen, mine))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=ROOT.parent / "shared")
    parser.add_argument("--check", action="store_true", help="print the figures, do not write the file")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    bench = Bench(args.shared)
    from fapplayer.animate.openaxes import load_constants

    start = load_constants()
    for name, (value, _) in ANATOMY.items():
        start[name] = value
    best, table = fit(bench, start)
    fitted = bench.scores(best)
    outside = held_out(bench, best, table)
    for n in bench.names:
        print(f"{n:18s} fitted {fitted[n]:.3f}  family held out {outside[n]:.3f}")
    print(f"mean: fitted {np.mean(list(fitted.values())):.3f}, each family held out {np.mean(list(outside.values())):.3f}")
    if args.check:
        return 0
    digest = hashlib.sha256(bench.source.read_bytes()).hexdigest()
    doc = {
        "about": "Shares of the open-axes rules of fapplayer.animate.openaxes that no face's shape gives. "
                 "Rebuilt by tools/fit_open_axes.py (its docstring: data, method) from ICT-FaceKit's sculpted "
                 "expressions (MIT, USC Institute for Creative Technologies); the script rewrites this file.",
        "source": {"file": "faces/ict/expressions_dev.npz", "sha256": digest, "expressions": len(bench.names)},
        "constants": {name: {"value": best[name], "fitted": True, "grid": GRIDS[name]} for name in GRIDS},
        "figures": {"metric": "ict_fidelity.py mean relative error (0: the sculpture, 1: no motion)",
                    "fitted": {n: round(v, 4) for n, v in fitted.items()},
                    "family_held_out": {n: round(v, 4) for n, v in outside.items()},
                    "mean_fitted": round(float(np.mean(list(fitted.values()))), 4),
                    "mean_family_held_out": round(float(np.mean(list(outside.values()))), 4)},
    }
    for name, (value, why) in ANATOMY.items():
        doc["constants"][name] = {"value": value, "fitted": False, "why": why}
    from fapplayer.files import write_text

    write_text(OUT, json.dumps(doc, indent=1) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
