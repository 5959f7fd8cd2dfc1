"""Anatomy for the axes FAPs leave open (issue 24): how a point moves along the axes no FAP of its
own carries, and how points no FAP moves at all follow the ones that move.

A FAP moves its feature point along one axis. The rest of the motion is anatomy, here a few
physically built rules in the feature points' own frame (x lateral, towards the face's outside,
so that one rule serves both sides; y up; z forward), every distance a displacement of the face
itself, so that they transfer to any face with feature points. Their constants are either read
off the face's own shape (profile slopes, positions along the mouth) or, where a rule needs a
share no shape gives, taken from package data that `tools/fit_open_axes.py` rebuilds from
ICT-FaceKit's sculpted expressions (`data/open_axes.json` says which and how well they hold on
expressions left out of the fit):

- **corner**: a mouth corner that moves sideways slides round the teeth: forward by the slope of
  the face's horizontal profile at the corner's height (the frontmost skin within 0.2 MW0 of
  the corner's x) times its lateral motion; stretched out, it goes back.
  A corner also rides `corner_thrust` of the jaw's thrust (FAP 14).
- **band**: the lips are a band between the corners: a lip point a share s of the half mouth
  width from the midline takes s x its corner's lateral motion and depth.
- **shift**: the lips move sideways as a whole only when both corners do: the midline points
  take sign x sqrt(a b) of the corners' motions a, b along x when they have one sign, else 0.
- **lip depth**: the inner lip's side points take `lip_side` of their midpoint's depth (2.3 for
  the lower lip, 2.2 for the upper), the outer lip's midpoint `lip_outer` of it and its side
  points both shares: a lip pressed or rolled in moves in depth as a whole.
- **follow**: points no FAP moves follow their neighbours: the lower lid's cheek edge (3.9) half
  its lid's point and half the cheekbone (5.3); the lid's crease (3.13) `crease_lid` of its lid
  and `crease_brow` of the brow's middle; the bow's peaks (8.9, 8.10) the outer lip's midpoint and
  side point by their place between them.
- **cheek**: the cheek (5.1) rises `cheek_lift` of the cheekbone's lift (5.3), and a rising
  cheek bunches forward by `cheek_forward` of its rise.
- **chin**: the chin's boss (2.10) goes up and down `chin_follow` as far as the outer lower lip
  (8.2) does, relative to the jaw, where its own FAP is not sent: a lower lip pulled down takes
  the skin under it along instead of bulging out over it (and showing its inner side).
- **brow**: a brow slides on the forehead: in depth by the forehead's slope above it (its
  vertical profile within 0.1 ES0) times its rise; a rising brow spreads out by `brow_spread` of
  its rise, a falling one is drawn in by `brow_draw` of its fall (the corrugator's pull, at 45
  degrees, anatomy: the sculpted set has no falling brow) and so meets its partner in a furrow.
- **squint**: as a lower lid rises, its cheek edge (3.9) moves in towards the nose by
  `squint_in` of the rise (the orbicularis closes towards the inner corner; the lid's margin
  itself stays over its partner's, so that closing lids meet).
- **lid lift**: a cheek that rises lifts the lower lid by `lid_lift` of its rise, where the lid's
  own FAP is not sent.
- **gaze**: the lids follow the eye: the margins move sideways by `gaze_side` of the cornea's
  sideways travel (eyeball radius x yaw) and, where the lid's FAP is not sent, the upper lid
  follows the gaze up or down by `gaze_lid` of the cornea's vertical travel. (The sculpted set
  turns no eyeball, so these two are anatomy's, not fitted.)

Every rule acts on the axes it names; the sent axes are then set exactly (exact.py), so a rule
never overrides what a stream defines. Per frame: one product of a fixed matrix with the FAP
values split into their positive and negative parts, and the shift.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..face import FaceModel
from ..mpeg4 import FAPS, N_FAPS
from .fap_numbers import EYE_FAPS, OPEN_JAW
from .rig import Rig

X, Y, Z = 0, 1, 2
#: Left feature point -> its right partner (the rules are written for the left side and the midline).
RIGHT_OF = {"2.4": "2.5", "2.6": "2.7", "2.8": "2.9", "8.3": "8.4", "8.5": "8.6", "8.7": "8.8", "8.10": "8.9",
            "3.1": "3.2", "3.3": "3.4", "3.7": "3.8", "3.9": "3.10", "3.11": "3.12", "3.13": "3.14",
            "4.1": "4.2", "4.3": "4.4", "4.5": "4.6", "5.1": "5.2", "5.3": "5.4"}
CORNERS = ("2.4", "8.3")
#: The lip points of the band (left and midline), with the lip's inner midpoint whose depth they share.
UPPER_LIP = ("2.6", "8.5", "8.10", "2.2", "8.1")
LOWER_LIP = ("2.8", "8.7", "2.3", "8.2")
MIDLINE_LIPS = ("2.2", "2.3", "8.1", "8.2")
BROWS = ("4.1", "4.3", "4.5")


def load_constants() -> dict[str, float]:
    """The fitted shares of data/open_axes.json (name -> value)."""
    text = resources.files("fapplayer.animate").joinpath("data", "open_axes.json").read_text()
    return {name: float(entry["value"]) for name, entry in json.loads(text)["constants"].items()}


@dataclass(frozen=True)
class Term:
    """Target point's axis (its own frame) += coefficient x source point's own-FAP displacement along
    an axis (its own frame), all of it, or only its positive or negative part (`part` 0, 1, -1)."""

    target: str
    axis: int
    source: str
    source_axis: int
    coefficient: float
    part: int = 0


class OpenAxes:
    """The rules of the module docstring for one face, set up once: `add(v, dq)` per frame."""

    def __init__(self, face: FaceModel, rig: Rig, eyes: dict[str, tuple[np.ndarray, float]],
                 constants: dict[str, float] | None = None):
        self.face = face
        c = load_constants() if constants is None else constants
        fp = face.positions()
        self._fp = fp
        self._units = np.array([face.fapu.unit(f.fapu) if f.fapu else 0.0 for f in FAPS])
        corners = [fp[p] for p in ("2.4", "2.5", "8.3", "8.4") if p in fp]
        xs = [q[0] for q in corners]
        self._mid = 0.5 * (max(xs) + min(xs)) if corners else 0.0
        self._half = 0.5 * (max(xs) - min(xs)) if corners else 0.0
        # The face's surface for its profiles: its largest skin part (not a brow strip or lash
        # card standing in front of it).
        surface = max((p for p in face.parts.values() if p.role == "skin"), key=lambda p: len(p.vertices), default=None)
        skin = surface.vertices if surface is not None else rig.rest
        terms = self._terms(c, skin, eyes)
        self.terms = [t for t in terms if t.target in fp and t.source in fp]
        index: dict[str, list[tuple[int, float]]] = {}
        for j, cid in enumerate(rig.control_ids):
            root = cid.split("~")[0]
            index.setdefault(root, []).append((int(rig.control_of[j]), rig.gains.get(cid, 1.0) if "~" in cid else 1.0))
        self._matrix = self._build(index, len(rig.controls))
        self._gaze(index, eyes, c)
        self._features = np.zeros(2 * N_FAPS)
        self._shift = self._shift_setup(index, len(rig.controls))

    # ------------------------------------------------------------------ set-up
    def side(self, fid: str) -> float:
        """+1 for a point on the face's left, -1 on its right, 0 on the midline (to 1e-6 of MW0)."""
        x = self._fp[fid][0] - self._mid
        tol = 1e-6 * self.face.fapu.MW * 1024.0
        return 0.0 if abs(x) <= tol else float(np.sign(x))

    def _share(self, fid: str) -> float:
        """How far along the half mouth width from the midline a point lies (0..1)."""
        if self._half <= 0:
            return 0.0
        return float(min(abs(self._fp[fid][0] - self._mid) / self._half, 1.0))

    def _profile_slope(self, skin: np.ndarray, fid: str, along: int, reach: float) -> float:
        """dz/d(along) of the frontmost skin through a point, over +-reach along x (along=X, at
        the point's height) or y (along=Y, at its x), in its own frame (x lateral)."""
        p = self._fp[fid]
        other = Y if along == X else X
        at: list[float] = []
        for band in (0.25 * reach, 0.5 * reach, reach):  # wider on a coarse mesh
            near = skin[(np.abs(skin[:, other] - p[other]) < band) & (np.abs(skin[:, along] - p[along]) < reach)
                        & (skin[:, 2] > p[2] - reach)]
            bins = np.linspace(p[along] - reach, p[along] + reach, 9)
            at, front = [], []
            for lo, hi in zip(bins[:-1], bins[1:]):
                m = (near[:, along] >= lo) & (near[:, along] < hi)
                if m.any():
                    at.append(0.5 * (lo + hi))
                    front.append(near[m, 2].max())
            if len(at) >= 4:
                break
        if len(at) < 3:
            return 0.0
        slope = float(np.polyfit(at, front, 1)[0])
        return slope * (self.side(fid) or 1.0) if along == X else slope

    def _terms(self, c: dict[str, float], skin: np.ndarray, eyes) -> list[Term]:
        fp, mw0, es0 = self._fp, self.face.fapu.MW * 1024.0, self.face.fapu.ES * 1024.0
        terms: list[Term] = []
        # corner: round the teeth.
        slope = {p: self._profile_slope(skin, p, X, 0.2 * mw0) for p in CORNERS if p in fp}
        for p, s in slope.items():
            terms.append(Term(p, Z, p, X, s))
            # The corner joins a lip that rides the jaw to one that does not: it takes a share
            # of the jaw's thrust (the sculpted jawForward: 0.57 cm of the chin's 1.09).
            terms.append(Term(p, Z, "2.1", Z, c["corner_thrust"]))
        # band: a share of the corner's lateral motion and depth (the depth it gets by the corner rule).
        for q in UPPER_LIP + LOWER_LIP:
            if q in fp and q not in MIDLINE_LIPS:
                s = self._share(q)
                corner = "8.3" if q.startswith("8") else "2.4"
                if corner in slope:
                    terms.append(Term(q, X, corner, X, s))
                    terms.append(Term(q, Z, corner, X, s * slope[corner]))
        # lip depth: with the inner midpoint's depth (FAPs 16, 17).
        for mid, lip, outer in (("2.3", LOWER_LIP, "8.2"), ("2.2", UPPER_LIP, "8.1")):
            for q in lip:
                if q == mid:
                    continue
                share = c["lip_outer"] if q == outer else c["lip_side"] * (c["lip_outer"] if q.startswith("8") else 1.0)
                terms.append(Term(q, Z, mid, Z, share))
        # follow: points no FAP moves.
        for axis in (X, Y, Z):
            terms += [Term("3.9", axis, "3.3", axis, 0.5), Term("3.9", axis, "5.3", axis, 0.5),
                      Term("3.13", axis, "3.1", axis, c["crease_lid"]), Term("3.13", axis, "4.3", axis, c["crease_brow"])]
            if all(p in fp for p in ("8.1", "8.5", "8.10")):
                t = float(np.clip((fp["8.10"][0] - fp["8.1"][0]) / (fp["8.5"][0] - fp["8.1"][0]), 0.0, 1.0))
                terms += [Term("8.10", axis, "8.1", axis, 1.0 - t), Term("8.10", axis, "8.5", axis, t)]
        # cheek; the chin's boss under the lower lip.
        terms.append(Term("5.1", Y, "5.3", Y, c["cheek_lift"]))
        terms.append(Term("5.3", Z, "5.3", Y, c["cheek_forward"]))
        terms.append(Term("5.1", Z, "5.3", Y, c["cheek_forward"] * c["cheek_lift"]))
        terms.append(Term("2.10", Y, "8.2", Y, c["chin_follow"]))
        # brow: slide, spread as it rises, drawn in as it falls.
        for b in BROWS:
            if b in fp:
                terms.append(Term(b, Z, b, Y, self._profile_slope(skin, b, Y, 0.1 * es0)))
                terms.append(Term(b, X, b, Y, c["brow_spread"], part=1))
                terms.append(Term(b, X, b, Y, c["brow_draw"], part=-1))
        # squint and lid lift (the lower lid and its cheek edge).
        terms.append(Term("3.9", X, "3.3", Y, -c["squint_in"], part=1))
        terms.append(Term("3.3", Y, "5.3", Y, c["lid_lift"]))
        return terms

    def _source_row(self, source: str, axis: int, part: int) -> np.ndarray:
        """(136,) the source's own-FAP displacement along `axis` (its own frame) over the split values."""
        row = np.zeros(2 * N_FAPS)
        lateral = self.side(source) or 1.0
        for f in FAPS:
            # The jaw's own motion is the jaw's (jaw.py), but its thrust and shift, which only
            # translate it, may be a source (the corners ride them in part).
            if f.kind != "translation" or f.feature_point != source or f.number == OPEN_JAW:
                continue
            u = f.direction[axis] * self._units[f.number - 1] * (lateral if axis == X else 1.0)
            if u == 0.0:
                continue
            # The displacement is positive where value x u > 0: the value's positive part if u > 0.
            for half, sign in ((0, 1.0), (1, -1.0)):
                if part == 0 or part * sign * np.sign(u) > 0:
                    row[half * N_FAPS + f.number - 1] = u
        return row

    def _build(self, index: dict[str, list[tuple[int, float]]], n: int) -> np.ndarray:
        matrix = np.zeros((n, 3, 2 * N_FAPS))
        for t in self.terms:
            for target, source, mirror in ((t.target, t.source, 1.0), (RIGHT_OF.get(t.target), RIGHT_OF.get(t.source, t.source), -1.0)):
                if target is None or target not in self._fp or source not in self._fp:
                    continue
                if mirror < 0 and target == t.target:
                    continue
                row = self._source_row(source, t.source_axis, t.part) * t.coefficient
                lateral = self.side(target) or 1.0
                for c, gain in index.get(target, ()):
                    matrix[c, t.axis] += gain * row * (lateral if t.axis == X else 1.0)
        return matrix.reshape(n * 3, 2 * N_FAPS)

    def _gaze(self, index, eyes, c: dict[str, float]) -> None:
        """The lids follow the eye (rule gaze): rows over the eyeball's yaw and pitch values."""
        m = self._matrix.reshape(-1, 3, 2 * N_FAPS)
        au = self.face.fapu.AU
        for side, (upper, lower) in (("l", ("3.1", "3.3")), ("r", ("3.2", "3.4"))):
            if side not in eyes:
                continue
            radius = eyes[side][1]
            f = EYE_FAPS[side]
            yaw = np.asarray(FAPS[f.yaw - 1].direction, float)  # +y: the cornea goes to +x
            for lid, vertical in ((upper, c["gaze_lid"]), (lower, c["gaze_lid"] * c["gaze_lower"])):
                for ctrl, _gain in index.get(lid, ()):
                    for half in (0, N_FAPS):
                        m[ctrl, X, half + f.yaw - 1] += c["gaze_side"] * radius * au * yaw[1]
                        # pitch > 0 turns the gaze down: the cornea goes to -y.
                        m[ctrl, Y, half + f.pitch - 1] -= vertical * radius * au

    def _shift_setup(self, index, n: int):
        """Controls of the midline lip points, and the corners' lateral FAPs (left, right)."""
        targets = [c for p in MIDLINE_LIPS for c, _ in index.get(p, ())]
        rows = [self._source_row(p, X, 0)[:N_FAPS] * (self.side(p) or 1.0) for p in ("2.4", "2.5") if p in self._fp]
        return (np.array(targets, int), np.array(rows)) if len(rows) == 2 and targets else None

    # ------------------------------------------------------------------ per frame
    def add(self, v: np.ndarray, dq: np.ndarray) -> None:
        """Add the open axes' anatomy for FAP values `v` to the controls' displacements `dq`."""
        f = self._features
        np.maximum(v, 0.0, out=f[:N_FAPS])
        np.minimum(v, 0.0, out=f[N_FAPS:])
        dq += (self._matrix @ f).reshape(dq.shape)
        if self._shift is not None:
            targets, rows = self._shift
            a, b = rows @ v  # the corners' motion along the face's x
            if a * b > 0:
                dq[targets, X] += np.sign(a) * np.sqrt(a * b)
