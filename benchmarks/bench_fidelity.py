"""Benchmark: a proxy for anatomical fidelity on the ICT head, printed, not asserted.

The real figure (mean error against sculpted expressions the project does not hold) is measured
outside the project. This proxy needs no sculpture. It builds its own targets and checks what an
artist's head keeps under FAPs:

- **jaw**: open_jaw at the value that drops the chin 2.5 cm. Target: the mandible (lower lip,
  chin and jaw regions) turned rigidly about a hinge placed by the bench's own rule (the
  condyle 55 % up the ear's front root 10.7 -> 10.9 and 1 cm in front of it, axis x), the
  chin dropping as the FAP says. Printed: the mouth opening (2.2 - 2.3, cm), the lower-lip and
  chin vertices' error against the rigid target over their target motion (0 = rigid, 1 = no
  motion), the jaw-line points' (2.11-2.14) overshoot past the target (cm), and the upper lip's
  drag (its mean motion over the lower lip's).
- **blink**: close_t_l/r_eyelid 1024. The gap left between the lids along the margin (cm;
  negative: crossed), and lid vertices deeper in the eyeball than at rest.
- **brows**: the outer brows raised (35, 36 at 300): the upper forehead's mean motion over the
  brow point's (the issue's "forehead dragged").
- **head turn**: head_yaw 0.35 rad: how far the neck's base moves (cm; a pendulum swings it).
- **expressions**: the six MPEG-4 expressions (FAP 2 at 63): the smallest inner-lip gap at the
  midline and at the lips' sides (cm; negative: through each other) and lid vertices inside the
  eyeballs.

The same checks (but the expressions) run on two other people made with ICT's identity modes
(neutral + sum w_k mode_k, w ~ N(0, 1), seeds 1 and 2): the rules are placed from each face's
own feature points.

Then, when ../shared is beside the project, the development set (issue 24): each of the 36
sculpted expressions of ../shared/faces/ict/expressions_dev.npz encoded as a tracker would and
posed, with ../shared/tools/ict_fidelity.py's encoding and metric (0: the sculpture, 1: no
motion), now and as measured before issue 24 (commit fcc758c, the same encoding and metric), and
each expression with the open-axes shares re-chosen without its family (tools/fit_open_axes.py's
held-out figure). Last, the held-out jawOpen rebuilt from the facts the issue gives (chin 2.82 cm
down and 2.91 back: FAP 3 and FAP 14 = -1404 as the tracker sends them; lower lip 2.3 3.51 cm
down: FAP 5 relative to the chin; the sculpted opening 2.2-2.3 2.93 cm, so 2.2 0.66 cm down: FAP
4): the mouth opening it gives, with and without FAP 4.

Run: .venv/bin/python benchmarks/bench_fidelity.py  (the ICT head and two identities; a minute or two)
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.animate import Animator  # noqa: E402
from fapplayer.heads import default_face  # noqa: E402
from fapplayer.mpeg4.faps import fap_values  # noqa: E402

SHARED = ROOT.parent / "shared"
#: ../shared/tools/ict_fidelity.py per expression at fcc758c (before issue 24): mean 0.765.
BEFORE = {
    "browOuterUp_L": 0.595, "browOuterUp_R": 0.592, "cheekSquint_L": 0.817, "cheekSquint_R": 0.819,
    "eyeLookDown_L": 0.523, "eyeLookDown_R": 0.535, "eyeLookIn_L": 0.999, "eyeLookIn_R": 0.999,
    "eyeLookOut_L": 1.001, "eyeLookOut_R": 1.001, "eyeLookUp_L": 0.514, "eyeLookUp_R": 0.526,
    "eyeSquint_L": 0.807, "eyeSquint_R": 0.807, "eyeWide_L": 0.546, "eyeWide_R": 0.563, "jawForward": 0.667,
    "mouthClose": 0.603, "mouthDimple_L": 1.007, "mouthDimple_R": 1.007, "mouthFrown_L": 0.702,
    "mouthFrown_R": 0.702, "mouthLeft": 0.725, "mouthLowerDown_L": 0.850, "mouthLowerDown_R": 0.850,
    "mouthPress_L": 0.973, "mouthPress_R": 0.975, "mouthRight": 0.726, "mouthRollLower": 0.841,
    "mouthRollUpper": 0.896, "mouthShrugLower": 0.986, "mouthShrugUpper": 0.535, "mouthStretch_L": 0.766,
    "mouthStretch_R": 0.766, "mouthUpperUp_L": 0.667, "mouthUpperUp_R": 0.671,
}
IDENTITY_SEEDS = (1, 2)  # other people, from ICT's identity modes: the rules must hold on them too
CHIN_DROP = 2.5  # cm, about what a sculpted jaw-open of 2.93 cm at the lips asks of the chin


def values(**faps: float) -> np.ndarray:
    """FAP values from f3=..., f19=... keywords."""
    return fap_values({int(k[1:]): v for k, v in faps.items()})


def skin(anim: Animator, pose) -> np.ndarray:
    return np.concatenate([pose.parts[n] for n in anim.rig.parts])


def turn_x(points: np.ndarray, pivot: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    r = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return (points - pivot) @ r.T + pivot


def bench_hinge(face) -> np.ndarray:
    fp = face.positions()
    sides = [fp[a] + 0.55 * (fp[b] - fp[a]) + np.array([0.0, 0.0, 1.0]) for a, b in (("10.7", "10.9"), ("10.8", "10.10"))]
    return 0.5 * (sides[0] + sides[1])


def jaw(anim: Animator) -> None:
    face = anim.face
    mns = face.fapu.MNS
    value = CHIN_DROP / mns
    pose = anim.pose(values(f3=value))
    s = skin(anim, pose)
    rest = anim.rig.rest
    pivot = bench_hinge(face)
    chin = face.feature_point("2.1")
    # The rigid target's angle: the chin drops by CHIN_DROP.
    r = chin - pivot
    angles = np.linspace(0.0, 0.8, 8001)
    drop = r[1] - (r[1] * np.cos(angles) - r[2] * np.sin(angles))
    angle = float(np.interp(CHIN_DROP, drop, angles))
    reg = anim.rig.regions
    mandible = np.unique(np.concatenate([reg["lower_lip"], reg["jaw"]]))
    target = turn_x(rest[mandible], pivot, angle)
    err = np.linalg.norm(s[mandible] - target, axis=1).mean() / np.linalg.norm(target - rest[mandible], axis=1).mean()
    opening = pose.feature_point("2.2")[1] - pose.feature_point("2.3")[1]
    over = []
    for p in ("2.11", "2.12", "2.13", "2.14"):
        t = turn_x(face.feature_point(p)[None], pivot, angle)[0]
        over.append(np.linalg.norm(pose.feature_point(p) - t))
    motion = np.linalg.norm(s - rest, axis=1)
    drag = motion[reg["upper_lip"]].mean() / motion[reg["lower_lip"]].mean()
    print(f"  jaw (open_jaw {value:.0f}, chin -{CHIN_DROP} cm): mouth opening {opening:.2f} cm; "
          f"mandible vs rigid {err:.3f}; jaw-line points off the rigid target {np.mean(over):.2f} cm "
          f"(max {np.max(over):.2f}); upper-lip drag {drag:.1%} of the lower lip")


def lid_gap(anim: Animator, s: np.ndarray, side: str) -> np.ndarray:
    up, lo = anim.rig.margins[f"{side}_upper_eyelid"], anim.rig.margins[f"{side}_lower_eyelid"]
    order = np.argsort(s[lo, 0])
    lx = s[lo[order], 0]
    x = s[up, 0]
    inside = (x > lx.min() + 0.1 * np.ptp(lx)) & (x < lx.max() - 0.1 * np.ptp(lx))
    return s[up[inside], 1] - np.interp(x[inside], lx, s[lo[order], 1])


def inside_eyes(anim: Animator, s: np.ndarray) -> int:
    count = 0
    for side, (centre, radius) in anim.eyes.items():
        lids = np.unique(np.concatenate([anim.rig.regions[f"{side}_{w}_eyelid"] for w in ("upper", "lower")]))
        lids = lids[anim.rig.rest[lids, 2] > centre[2]]
        rest = np.linalg.norm(anim.rig.rest[lids] - centre, axis=1)
        now = np.linalg.norm(s[lids] - centre, axis=1)
        count += int(np.sum(now < np.minimum(rest, radius) * (1 - 1e-9)))
    return count


def blink(anim: Animator) -> None:
    s = skin(anim, anim.pose(values(f19=1024, f20=1024)))
    gaps = np.concatenate([lid_gap(anim, s, side) for side in "lr"])
    print(f"  blink (19, 20 at 1024): lid gap along the margin {np.abs(gaps).mean():.3f} cm mean, "
          f"{gaps.min():+.3f} .. {gaps.max():+.3f} cm; lid vertices inside the eyeballs {inside_eyes(anim, s)}")


def brows(anim: Animator) -> None:
    fp = anim.face.positions()
    pose = anim.pose(values(f35=300, f36=300))
    motion = np.linalg.norm(skin(anim, pose) - anim.rig.rest, axis=1)
    top = max(fp[p][1] for p in ("4.1", "4.2", "4.3", "4.4", "4.5", "4.6"))
    upper = (anim.rig.rest[:, 1] > top + 0.5 * (fp["11.1"][1] - top)) & (anim.rig.rest[:, 2] > fp["10.1"][2])
    brow = np.linalg.norm(pose.feature_point("4.5") - fp["4.5"])
    print(f"  outer brows raised (35, 36 at 300): upper forehead moves {motion[upper].mean() / brow:.1%} "
          f"(max {motion[upper].max() / brow:.1%}) of the brow")


def head_turn(anim: Animator) -> None:
    s = skin(anim, anim.pose(values(f49=35000)))
    rest = anim.rig.rest
    base = rest[:, 1] < rest[:, 1].min() + 1.0
    print(f"  head yaw 0.35 rad: neck base moves {np.linalg.norm(s[base] - rest[base], axis=1).max():.2f} cm (max)")


def expressions(anim: Animator) -> None:
    from fapplayer.mpeg4 import EXPRESSIONS

    for e in EXPRESSIONS[1:]:
        pose = anim.pose(np.zeros(68), {"expression_select1": e.number, "expression_intensity1": 63})
        mid = pose.feature_point("2.2")[1] - pose.feature_point("2.3")[1]
        sides = min(pose.feature_point(a)[1] - pose.feature_point(b)[1] for a, b in (("2.6", "2.8"), ("2.7", "2.9")))
        print(f"  {e.name:<9} inner-lip gap: midline {mid:+.2f} cm, sides {sides:+.2f} cm; "
              f"lid vertices inside the eyeballs {inside_eyes(anim, skin(anim, pose))}")


def person(face, seed: int):
    """A plausible other person: the neutral ICT head + sum_k w_k identity mode k, w ~ N(0, 1)."""
    from fapplayer.heads.ict.identity import ict_identity_modes

    modes = ict_identity_modes()
    w = np.random.default_rng(seed).normal(size=len(next(iter(modes.values()))))
    vertices = {k: p.vertices + np.tensordot(w, modes[k], axes=1) for k, p in face.parts.items()}
    return face.deformed(vertices, name=f"ICT identity seed {seed}")


def development_set() -> None:
    import importlib.util
    import json

    from fapplayer.animate.openaxes import load_constants

    spec = importlib.util.spec_from_file_location("fit_open_axes", ROOT / "tools" / "fit_open_axes.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    bench = tool.Bench(SHARED)
    now = bench.scores(load_constants())
    doc = json.loads((ROOT / "src" / "fapplayer" / "animate" / "data" / "open_axes.json").read_text())
    held = doc["figures"]["family_held_out"]
    print("development set (../shared/tools/ict_fidelity.py's metric):")
    print(f"  {'expression':18s} before  now   family held out")
    for name in bench.names:
        print(f"  {name:18s} {BEFORE.get(name, float('nan')):.3f}  {now[name]:.3f}  {held.get(name, float('nan')):.3f}")
    print(f"  mean               0.765  {np.mean(list(now.values())):.3f}  "
          f"{np.mean(list(held.values())):.3f}; above 0.90 now: "
          f"{', '.join(n for n in bench.names if now[n] > 0.90) or 'none'}")


def jaw_open_facts(anim: Animator) -> None:
    face = anim.face
    mns = face.fapu.MNS
    fp = face.positions()
    gap = fp["2.2"][1] - fp["2.3"][1]
    v = values(f3=2.82 / mns, f14=-2.91 / mns, f5=-(3.51 - 2.82) / mns)
    for label, faps in (("3, 14, 5", v), ("3, 14, 5 and 4", v + values(f4=(3.51 - (2.93 - gap)) / mns))):
        pose = anim.pose(faps)
        chin = pose.feature_point("2.1") - fp["2.1"]
        opening = pose.feature_point("2.2")[1] - pose.feature_point("2.3")[1]
        print(f"  jawOpen from the issue's facts (FAPs {label}): chin moved {chin[1]:+.2f} cm in y, {chin[2]:+.2f} cm "
              f"in z; mouth opening 2.2-2.3 {opening:.2f} cm (sculpted 2.93, goal 2.6-3.3)")


def main() -> int:
    face = default_face()
    for k, f in enumerate([face] + [person(face, seed) for seed in IDENTITY_SEEDS]):
        t = time.perf_counter()
        anim = Animator(f)
        print(f"{f.name}: set-up {time.perf_counter() - t:.1f} s")
        jaw(anim)
        blink(anim)
        brows(anim)
        head_turn(anim)
        if k == 0:
            expressions(anim)
            jaw_open_facts(anim)
    if (SHARED / "faces" / "ict" / "expressions_dev.npz").exists():
        development_set()
    else:
        print(f"{SHARED} is absent: the development set is not measured")
    return 0


if __name__ == "__main__":
    sys.exit(main())
