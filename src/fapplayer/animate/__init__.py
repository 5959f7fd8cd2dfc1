"""Animation: FAP values drive a face (DFFD skin, rigid eyes, teeth, tongue and head).

Per frame, in this order:
1. FAP values: held stream values; the fill options (symmetric_fill, lip_coupling, both on by
   default, see `Animator`); then FAP 1 (viseme) and FAP 2 (expression) become low-level values
   from the profile tables (fapplayer.mpeg4.profiles) and the frame's low-level values are
   *added* to them.
2. Translation FAPs move their feature points by value x FAPU along the standard's direction.
   Anatomy gives the axes no FAP of a point carries and moves the points no FAP moves
   (openaxes.py: corners round the teeth, the lips as a band, brows on the forehead, lids with
   the gaze..., its shares in data/open_axes.json); protrusion pushes the whole lip
   (lips.Lips.push). Then the sent FAPs' axes are set exactly where each point will end after
   the jaw's turn (exact.py: a sent FAP defines its point's axis, the chin's and the lips'
   relative to the jaw), and where tissue stops them points stop: lids closing past each
   other (lids.Lids.stop), inner lips driven into each other or behind the teeth
   (lips.Lips.stop), inner brows drawn together (brows.Brows.stop).
3. The two-level DFFD (rig.py) moves the skin: first level the face's feature points plus
   lid-margin controls (which follow their lid FAP in proportion to the local opening, so a lid
   closes along its whole margin), second level skin samples per region (lips, jaw, lids, rest),
   grouped so regions stay apart; faces without regions get them derived from their feature
   points. The skull's vertices take none of it and the upper forehead fades out of it
   (anatomy.skull_factors, folded into the matrix).
4. The jaw (jaw.py, its rules in anatomy.py): open_jaw turns the mandible about the hinge
   through the condyles (placed in front of the ears) so that 2.1 drops by value x MNS; thrust
   and shift translate it (a sent thrust glides the condyles so that 2.1 lands exactly; below
   0, open_jaw raises the chin's soft tissue, the teeth shut). The skin takes its share of that
   turn (a rotational blend, harmonic along the mesh from the lower lip and chin to the cheeks
   and neck); lower teeth, gum and tongue ride rigidly. The lower-lip FAPs act on top (they
   move the skin before the jaw turns it). A face with no hinge translates its jaw as before,
   with one warning.
   The brows fold the skin between them as they come together (brows.Brows.furrow).
5. Lid vertices (lids.py) slide round their eyeball (their distance from its horizontal axis
   kept) and never sink into it (a gap of LID_GAP x radius; x and y kept).
6. Eyeballs (eyes.py: every part of an eye's role) turn about the centre of the sphere fitted
   to the eye's largest part (yaw then pitch), move forward by thrust (ES), and a part named
   "pupil" grows by dilate x IRISD in diameter. Upper teeth stay with the skull. The tongue
   (tongue.py) bends (rigid.TongueBend) and rides on the jaw. Lashes (lashes.py) follow the
   lid vertex they grow from.
7. Head pitch/yaw/roll (head.py) turn everything about feature point 7.1 (estimated when the
   face lacks it), R = yaw . pitch . roll; the neck takes a share of the turn, from all of it
   at the jaw line to none at its base, so it twists rather than swings.

Per-vertex work is set up once per face, each part in its own module (a class built once, a
per-frame method; its state in dataclasses); `Animator` (animator.py) composes them in this
order. FAPs are named by the standard's names (fap_numbers.py, from mpeg4's table). A frame runs
sparse products and compiled loops (kernels.py) only.
"""
from .animator import Animator, Pose

__all__ = ["Animator", "Pose"]
