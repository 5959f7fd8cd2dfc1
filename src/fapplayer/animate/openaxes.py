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
  the corner's x) times its lateral motion; stretched out, it goes back, and further back by
  `corner_back` of its outward motion (it wraps round the dental arch, which curves back more
  steeply than the skin: the sculpted mouthStretch moves 2.4 0.67 cm back for 0.70 out; held
  below that, see data/open_axes.json).
  A corner also rides `corner_thrust` of the jaw's thrust (FAP 14).
- **band**: the lips are a band between the corners: a lip point a share s of the half mouth
  width from the midline takes s x its corner's lateral motion and depth.
- **shift**: the lips move sideways as a whole only when both corners do: when the corners'
  motions a, b along x have one sign, the midline points take the larger (the sculpted mouthLeft:
  the midline 1.36-1.61 cm with corners 0.64 and 1.51), the chin's soft tissue under the lower
  lip (2.10) with them, and the lips' side points the part of it their band share s does not
  give them, 1 - s (the lips move as a body between the corners: 1.1-1.7 cm there too); on the jaw (2.3, 8.2, 2.10) only what the jaw's own shift (FAP 15) does
  not already carry, so a jaw moved sideways does not move its lip twice. The nose's base over
  the upper lip (9.15, 9.5, 9.4) goes `nose_shift` of the way (the sculpted mouthLeft: 0.44-0.49
  of the lip below it).
- **lip depth**: the inner lip's side points take `lip_side` of their midpoint's depth (2.3 for
  the lower lip, 2.2 for the upper), the outer lip's midpoint a share of it and its side points
  both shares: pushed out (16, 17 above 0) a lip goes forward as a body, its outer contour by
  `lip_outer_push` (0.95, the sculpted mouthClose, jawForward, mouthShrugLower); drawn in it
  rolls over the teeth, its outer contour by `lip_outer`. A corner comes forward with the lips
  by `corner_lip` of their mean protrusion (the lip is a band between its corners; a pucker
  brings them along).
- **follow**: points no FAP moves follow their neighbours: the lower lid's cheek edge (3.9) half
  its lid's point and half the cheekbone (5.3), the lid's half sliding on the eyeball (forward
  by the slope of the sphere about the eyeball's centre through 3.9 as it rises: the sculpted
  eyeLookUp/Down and eyeSquint bring 3.9 0.5-0.7 as far forward as its lid rises); the lid's crease (3.13) `crease_lid` of its lid
  and `crease_brow` of the brow's middle; the bow's peaks (8.9, 8.10) the outer lip's midpoint and
  side point by their place between them; the nose's base (9.15 under the tip, 9.5 and 9.4 beside
  the nostrils) `nose_base` of the vertical motion of the upper lip below it (8.1; 8.5, 8.6: in
  the set's mouthUpperUp, mouthShrugUpper and mouthRollUpper they go 0.33-0.68 as far).
- **ear**: the auricle is cartilage: its points (10.1, 10.3, 10.5, 10.7, 10.9) rise and fall with
  its top (10.1, FAP 65) as one body (the sculpted browOuterUp and cheekSquint move all five
  alike, 0.05 and -0.08 cm). A pull (10.3, FAP 67) swings the rim out about the ear's root and
  stays its own point's.
- **nose**: the skin of the nose's dorsum (9.12, 9.13, 9.14) slides up and down `nose_dorsum`
  as far as the tip (9.3, FAP 63); it does not bend sideways with it (the bone does not). (The
  bridge between the eyes, 9.6 and 9.7, too gained nothing more and reached the lids' sockets.)
- **cheek**: the cheek (5.1) rises `cheek_lift` of the cheekbone's lift (5.3), and a rising
  cheek bunches forward by `cheek_forward` of its rise. Beside the mouth it goes with the outer
  corner (8.3, else 2.4): up and down by `cheek_corner` of the corner's motion (the sculpted
  mouthFrown, mouthUpperUp, mouthLeft: 5.1 moves 0.83, 1.32 and 0.91 as far as 8.3 does), and
  sideways by `cheek_side` of it, sliding round the face by its horizontal profile's slope.
- **puff**: a cheek that moves out (or in) beyond what its corner carries it (a sent puff FAP,
  39 or 40, less `cheek_side` of the corner's lateral motion, when that leaves motion in the
  cheek's own direction) bulges (or sinks) along the skin's normal there: its
  vertical and forward motion are that excess times the normal's y and z over its lateral part.
- **chin**: the chin's boss (2.10) goes up and down `chin_follow` as far as the outer lower lip
  (8.2) does, relative to the jaw, where its own FAP is not sent: a lower lip pulled down takes
  the skin under it along instead of bulging out over it (and showing its inner side); and it
  comes forward `chin_push` as far as a lower lip pushed out, so the lip does not stand out over
  the chin as a flap (fear's FAP 16).
- **brow**: a brow slides on the forehead: in depth by `brow_slide` of the forehead's slope
  above it (its vertical profile within 0.1 ES0) times its rise (the skin bunches as it rises
  and lifts off the bone a little); a rising brow spreads out by `brow_spread` of
  its rise, a falling one is drawn in by `brow_draw` of its fall (the corrugator's pull, at 45
  degrees, anatomy) and so meets its partner in a furrow; the pull is all the inner end's (4.1)
  and fades to none at the outer end (4.5) by a point's place along the brow, as the muscle
  inserts into the inner half (the sculpted cheekSquint and eyeLookDown lower 4.3 and 4.5 by
  0.02-0.1 cm and draw neither in).
- **squint**: a lower lid squeezed up (its rise less the upper lid's, when that rises too: a lid
  that follows the gaze up is not squeezed) draws its cheek edge (3.9) in towards the nose by
  `squint_in` of the squeeze and the cheekbone's skin (5.3) by `squint_cheek` (the orbicularis
  closes towards the inner corner; the lid's margin itself stays over its partner's, so that
  closing lids meet).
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

from ..face import FaceModel, FacePart
from ..mpeg4 import FAPS, N_FAPS
from .controls import control_root, is_derived
from .fap_numbers import EYE_FAPS, OPEN_JAW
from .rig import Rig

X, Y, Z = 0, 1, 2
#: Left feature point -> its right partner (the rules are written for the left side and the midline).
RIGHT_OF = {"2.4": "2.5", "2.6": "2.7", "2.8": "2.9", "8.3": "8.4", "8.5": "8.6", "8.7": "8.8", "8.10": "8.9",
            "3.1": "3.2", "3.3": "3.4", "3.7": "3.8", "3.9": "3.10", "3.11": "3.12", "3.13": "3.14",
            "4.1": "4.2", "4.3": "4.4", "4.5": "4.6", "5.1": "5.2", "5.3": "5.4", "9.1": "9.2", "9.5": "9.4",
            "9.13": "9.14", "9.7": "9.6", "10.1": "10.2", "10.3": "10.4", "10.5": "10.6", "10.7": "10.8",
            "10.9": "10.10"}
CORNERS = ("2.4", "8.3")
#: The lip points of the band (left and midline), with the lip's inner midpoint whose depth they share.
UPPER_LIP = ("2.6", "8.5", "8.10", "2.2", "8.1")
LOWER_LIP = ("2.8", "8.7", "2.3", "8.2")
MIDLINE_LIPS = ("2.2", "2.3", "8.1", "8.2")
#: The midline points the lips' sideways shift moves: above the jaw, and on it.
SHIFTED_UPPER, SHIFTED_LOWER = ("2.2", "8.1"), ("2.3", "8.2", "2.10")
#: The nose's base over the upper lip, which a shift of the lips takes part of the way.
SHIFTED_NOSE = ("9.15", "9.5", "9.4")
BROWS = ("4.1", "4.3", "4.5")
EAR = ("10.1", "10.3", "10.5", "10.7", "10.9")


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


#: A puff's bulge off its axis is at most this many times its lateral part (a cheek that faces
#: forward would otherwise turn a small lateral step into a large one).
PUFF_MOST = 1.4


@dataclass(frozen=True)
class Puff:
    """A cheek's puff: its point, the face's x per unit of its lateral (outward) motion (+1 or
    -1), its FAP (index), lateral displacement per unit value, the corner's lateral displacement it
    is carried by (68,), its controls and gains, and its normal's (y, z) per unit lateral bulge."""

    point: str
    lateral: float
    fap: int
    unit: float
    corner: np.ndarray
    controls: np.ndarray
    gains: np.ndarray
    ratio: np.ndarray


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
            index.setdefault(control_root(cid), []).append(
                (int(rig.control_of[j]), rig.gains.get(cid, 1.0) if is_derived(cid) else 1.0))
        self._matrix = self._build(index, len(rig.controls))
        self._gaze(index, eyes, c)
        self._features = np.zeros(2 * N_FAPS)
        self._shift = self._shift_setup(index, c["nose_shift"])
        #: The cheeks' puffs (the puff rule), for the cheeks' domes (cheeks.py).
        self.puffs = self._puff_setup(index, surface, c)
        self._squeeze = self._squeeze_setup(index, c)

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
            # Stretched out, it also goes back round the teeth, beyond the skin's own slope.
            terms.append(Term(p, Z, p, X, -c["corner_back"], part=1))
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
        # lip depth: with the inner midpoint's depth (FAPs 16, 17); pushed out, the lip goes as a
        # body (its outer contour by lip_outer_push), drawn in it rolls (by lip_outer); the
        # corners take corner_lip of the two lips' mean depth.
        for mid, lip, outer in (("2.3", LOWER_LIP, "8.2"), ("2.2", UPPER_LIP, "8.1")):
            for q in lip:
                if q == mid:
                    continue
                for part, outer_share in ((1, c["lip_outer_push"]), (-1, c["lip_outer"])):
                    share = outer_share if q == outer else c["lip_side"] * (outer_share if q.startswith("8") else 1.0)
                    terms.append(Term(q, Z, mid, Z, share, part=part))
            for p in slope:
                terms.append(Term(p, Z, mid, Z, 0.5 * c["corner_lip"], part=1))
        # follow: points no FAP moves.
        for axis in (X, Y, Z):
            terms += [Term("3.9", axis, "3.3", axis, 0.5), Term("3.9", axis, "5.3", axis, 0.5),
                      Term("3.13", axis, "3.1", axis, c["crease_lid"]), Term("3.13", axis, "4.3", axis, c["crease_brow"])]
            if axis == Y:  # the nose's base sits on the upper lip and goes part of its way up or down
                terms += [Term("9.15", Y, "8.1", Y, c["nose_base"]), Term("9.5", Y, "8.5", Y, c["nose_base"])]
            if all(p in fp for p in ("8.1", "8.5", "8.10")):
                t = float(np.clip((fp["8.10"][0] - fp["8.1"][0]) / (fp["8.5"][0] - fp["8.1"][0]), 0.0, 1.0))
                terms += [Term("8.10", axis, "8.1", axis, 1.0 - t), Term("8.10", axis, "8.5", axis, t)]
        # ear: the auricle is cartilage, raised as a body with its top (10.1).
        for q in EAR:
            if q != "10.1":
                terms.append(Term(q, Y, "10.1", Y, 1.0))
        # nose: the skin of the dorsum slides up and down with the tip.
        for q in ("9.12", "9.13"):
            terms.append(Term(q, Y, "9.3", Y, c["nose_dorsum"]))
        # cheek; the chin's boss under the lower lip.
        terms.append(Term("5.1", Y, "5.3", Y, c["cheek_lift"]))
        mouth_corner = "8.3" if "8.3" in fp else "2.4"
        if "5.1" in fp and mouth_corner in fp:
            terms.append(Term("5.1", Y, mouth_corner, Y, c["cheek_corner"]))
            terms.append(Term("5.1", X, mouth_corner, X, c["cheek_side"]))
            cheek_slope = self._profile_slope(skin, "5.1", X, 0.2 * mw0)
            terms.append(Term("5.1", Z, mouth_corner, X, c["cheek_side"] * cheek_slope))
        terms.append(Term("5.3", Z, "5.3", Y, c["cheek_forward"]))
        terms.append(Term("5.1", Z, "5.3", Y, c["cheek_forward"] * c["cheek_lift"]))
        terms.append(Term("2.10", Y, "8.2", Y, c["chin_follow"]))
        terms.append(Term("2.10", Z, "2.3", Z, c["chin_push"], part=1))
        # brow: slide, spread as it rises, drawn in as it falls.
        for b in BROWS:
            if b in fp:
                terms.append(Term(b, Z, b, Y, c["brow_slide"] * self._profile_slope(skin, b, Y, 0.1 * es0)))
                terms.append(Term(b, X, b, Y, c["brow_spread"], part=1))
                terms.append(Term(b, X, b, Y, self._corrugator(b) * c["brow_draw"], part=-1))
        # lid lift (the squint's squeeze is not linear in the values: add()).
        # The lid's half of its cheek edge's rise slides on the eyeball's front, forward as it rises.
        if "l" in eyes and "3.9" in fp:
            centre, edge = eyes["l"][0], fp["3.9"]
            if edge[2] > centre[2]:
                terms.append(Term("3.9", Z, "3.3", Y, -0.5 * (edge[1] - centre[1]) / (edge[2] - centre[2])))
        terms.append(Term("3.3", Y, "5.3", Y, c["lid_lift"]))
        return terms

    def _corrugator(self, brow: str) -> float:
        """How much of the corrugator's medial pull a brow point takes: all of it at the inner end
        (4.1), none at the outer (4.5), between by its place along the brow."""
        inner, outer = self._fp.get("4.1"), self._fp.get("4.5")
        if inner is None or outer is None or outer[0] == inner[0]:
            return 1.0
        t = (self._fp[brow][0] - inner[0]) / (outer[0] - inner[0])
        return float(np.clip(1.0 - t, 0.0, 1.0))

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

    def _shift_setup(self, index, nose_shift: float):
        """Controls of the midline points above and on the jaw, the corners' motion along the
        face's x per FAP value (left, right), the jaw's (2.1's shift), and the nose base's controls
        with their share of the shift."""
        def group(midline, lip):
            # The midline points take the whole shift, the lip's side points what the band
            # (their share s of their corner's motion) does not give them: 1 - s of it.
            out = [(c, 1.0) for p in midline for c, _ in index.get(p, ())]
            for q in lip:
                for side_point in (q, RIGHT_OF.get(q)):
                    if side_point in self._fp and side_point not in MIDLINE_LIPS and side_point not in CORNERS:
                        out += [(c, g * (1.0 - self._share(side_point))) for c, g in index.get(side_point, ())]
            return np.array([c for c, _ in out], int), np.array([w for _, w in out])

        upper = group(SHIFTED_UPPER, UPPER_LIP)
        lower = group(SHIFTED_LOWER, LOWER_LIP)
        rows = [self._source_row(p, X, 0)[:N_FAPS] * (self.side(p) or 1.0) for p in ("2.4", "2.5") if p in self._fp]
        if len(rows) != 2 or not (len(upper[0]) or len(lower[0])):
            return None
        jaw = self._source_row("2.1", X, 0)[:N_FAPS] if "2.1" in self._fp else np.zeros(N_FAPS)
        nose = [(c, g) for p in SHIFTED_NOSE for c, g in index.get(p, ())]
        return (upper, lower, np.array(rows), jaw,
                np.array([c for c, _ in nose], int), nose_shift * np.array([g for _, g in nose]))

    def _squeeze_setup(self, index, c: dict[str, float]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Per eye: its lower and upper lid's rise per FAP value (68,) each, and the controls the
        squeeze draws in with their face-x displacement per unit squeeze (rule squint)."""
        out = []
        for upper, lower, edge, bone in (("3.1", "3.3", "3.9", "5.3"), ("3.2", "3.4", "3.10", "5.4")):
            if upper not in self._fp or lower not in self._fp:
                continue
            controls, pull = [], []
            for target, share in ((edge, c["squint_in"]), (bone, c["squint_cheek"])):
                if target not in self._fp:
                    continue
                for ctrl, gain in index.get(target, ()):
                    controls.append(ctrl)
                    pull.append(-share * gain * (self.side(target) or 1.0))
            if controls:
                out.append((self._source_row(lower, Y, 0)[:N_FAPS], self._source_row(upper, Y, 0)[:N_FAPS],
                            np.array(controls, int), np.array(pull)))
        return out

    def _puff_setup(self, index, surface: FacePart | None, c: dict[str, float]) -> list[Puff]:
        """Per cheek (5.1, 5.2) with a puff FAP: its controls and its skin's normal, in the lateral
        frame (none on a face without a skin part: no normal to bulge along)."""
        from scipy.spatial import cKDTree

        out = []
        if surface is None or not len(surface.vertices):
            return out
        tree = cKDTree(surface.vertices)
        normals = None
        for cheek, corner in (("5.1", "8.3" if "8.3" in self._fp else "2.4"), ("5.2", "8.4" if "8.4" in self._fp else "2.5")):
            puff = [f for f in FAPS if f.kind == "translation" and f.feature_point == cheek and abs(f.direction[X]) > 0]
            if cheek not in self._fp or corner not in self._fp or not puff or cheek not in index:
                continue
            if normals is None:
                normals = surface.vertex_normals()
            n = normals[tree.query(self._fp[cheek])[1]]
            ratio = np.array([0.0, n[Y], n[Z]]) / max(abs(float(n[X])), 1e-9)
            ratio *= min(1.0, PUFF_MOST / max(float(np.linalg.norm(ratio)), 1e-9))
            f = puff[0]
            corner_row = self._source_row(corner, X, 0)[:N_FAPS]  # lateral, outward +
            out.append(Puff(cheek, self.side(cheek) or 1.0, f.number - 1,
                            float(f.direction[X] * self._units[f.number - 1]) * (self.side(cheek) or 1.0),
                            c["cheek_side"] * corner_row, np.array([i for i, _ in index[cheek]], int),
                            np.array([g for _, g in index[cheek]]), ratio))
        return out

    # ------------------------------------------------------------------ per frame
    def add(self, v: np.ndarray, dq: np.ndarray, sent: np.ndarray | None = None) -> None:
        """Add the open axes' anatomy for FAP values `v` (`sent`: which were sent, 68 bools; None:
        those not 0) to the controls' displacements `dq`."""
        f = self._features
        np.maximum(v, 0.0, out=f[:N_FAPS])
        np.minimum(v, 0.0, out=f[N_FAPS:])
        dq += (self._matrix @ f).reshape(dq.shape)
        for p in self.puffs:
            excess = self.puff_excess(p, v, sent)
            if excess:
                dq[p.controls] += excess * p.gains[:, None] * p.ratio
        for lower, upper, controls, pull in self._squeeze:
            # The lower lid's rise that the upper lid does not share: a lid looking up with the
            # gaze is not squeezed.
            squeeze = float(lower @ v) - max(float(upper @ v), 0.0)
            if squeeze > 0.0:
                dq[controls, X] += squeeze * pull
        if self._shift is not None:
            upper, lower, rows, jaw, nose, nose_gain = self._shift
            a, b = rows @ v  # the corners' motion along the face's x
            if a * b > 0:
                m = np.sign(a) * max(abs(a), abs(b))
                dq[upper[0], X] += m * upper[1]
                dq[nose, X] += m * nose_gain
                beyond = m - jaw @ v  # what the jaw's own shift does not already carry
                if beyond * m > 0:
                    dq[lower[0], X] += beyond * lower[1]

    @staticmethod
    def puff_excess(p: Puff, v: np.ndarray, sent: np.ndarray | None) -> float:
        """How far (outward, in the face's units) a cheek moves beyond what its mouth corner
        carries it: it is puffed, and the skin bulges along its normal (the FAP gives the lateral
        part). Only a sent puff says so (`sent` None: the FAPs not 0 are)."""
        if not (v[p.fap] != 0 if sent is None else sent[p.fap]):
            return 0.0
        own = float(v[p.fap] * p.unit)
        excess = own - float(p.corner @ v)
        # A cheek that lags behind its corner is not sucked in, nor one that runs ahead of a corner
        # drawn in puffed out: only motion beyond the corner's, in the cheek's own direction.
        return excess if excess * own > 0 else 0.0
