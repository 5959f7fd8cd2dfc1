"""Benchmark: cost of one animation frame (FAP values -> all vertices), printed, not asserted.

Faces: the built-in head (about 30k vertices), and the Song head from ../shared with every part
subdivided once (about 4x its vertices), when present. For each: the DFFD set-up time (first
build, then from the cache), and per frame the median of
  - deform only: Deformer.deform into the reused buffer,
  - pose: a full Animator.pose (lips and jaw / an expression / head and eyes turning),
next to two baselines measured in the same run: copying the vertex buffer (the floor any
player pays) and `rest + M @ dq` with scipy.sparse, allocating (the plain implementation).
Target: a frame <= 2 ms of deformation on a 30k-vertex face.

Run: .venv/bin/python benchmarks/bench_animate.py
"""
from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.animate import Animator  # noqa: E402
from fapplayer.errors import FapplayerError  # noqa: E402
from fapplayer.face import FaceModel, FacePart
from fapplayer.heads import default_face
from fapplayer.face.io import load_face  # noqa: E402
from fapplayer.mpeg4.profiles import EXPRESSION_TABLE, VISEME_TABLE  # noqa: E402

SHARED = ROOT.parent / "shared"
REPEAT = 200


def median_ms(fn, repeat: int = REPEAT) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def subdivided(face: FaceModel) -> FaceModel:
    """Every part split 1 -> 4 triangles (vertices keep their indices, so feature points hold)."""
    import trimesh

    parts = {}
    for name, p in face.parts.items():
        v, f = trimesh.remesh.subdivide(p.vertices, p.faces)
        parts[name] = FacePart(name, p.role, v, f)
    return FaceModel(face.name + " x4", parts, face.feature_points, face.fapu, face.fapu_source)


def frames(anim: Animator) -> dict[str, np.ndarray]:
    lips = np.zeros(68)
    lips[[2, 3, 4, 51, 52]] = [400, -150, -300, -150, -300]
    expression = VISEME_TABLE[10] + EXPRESSION_TABLE[1]
    turning = np.zeros(68)
    turning[[18, 19, 22, 23, 47, 48, 49]] = [300, 300, 20000, 20000, 5000, 12000, 3000]
    return {"lips+jaw": lips, "aa+joy": expression, "head+eyes+lids": turning}


def _motion(anim: Animator, values: np.ndarray) -> np.ndarray:
    pose = anim.pose(values)
    return np.linalg.norm(np.concatenate([pose.parts[n] for n in anim.rig.parts]) - anim.rig.rest, axis=1)


def _one(k: int, value: float) -> np.ndarray:
    v = np.zeros(68)
    v[k - 1] = value
    return v


def fidelity(anim: Animator) -> None:
    """Region isolation, measured (the issue's figures): motion of what should stay, over what moves."""
    reg = anim.rig.regions
    jaw = _motion(anim, _one(3, 600.0))
    lower = np.median(jaw[reg["lower_lip"]])
    print(f"  open_jaw 600: lower lip moves {lower:.3f} (median), upper-lip vertices at most "
          f"{jaw[reg['upper_lip']].max() / lower:.2%} of it")
    lip = _motion(anim, _one(4, -300.0))
    step = 300.0 * anim.face.fapu.MNS
    print(f"  lower_t_midlip -300: lower-lip vertices move at most {lip[reg['lower_lip']].max() / step:.2%} of the step")
    lid = _motion(anim, _one(19, 1024.0))
    step = 1024.0 * anim.face.fapu.IRISD
    other = max(lid[reg[r]].max() for r in ("r_upper_eyelid", "r_lower_eyelid"))
    print(f"  close_t_l_eyelid 1024: right lids move at most {other / step:.2%}, left lower lid "
          f"{lid[reg['l_lower_eyelid']].max() / step:.2%} of the step")


def bench(face: FaceModel) -> None:
    n = sum(len(p.vertices) for p in face.parts.values())
    t = time.perf_counter()
    anim = Animator(face, cache=False)
    build = time.perf_counter() - t
    t = time.perf_counter()
    Animator(face, cache=True)
    Animator(face, cache=True)
    cached = time.perf_counter() - t
    deformer = anim.rig.deformer
    m = deformer.matrix
    print(f"\n{face.name}: {n} vertices, {m.shape[0]} deformed by DFFD, {m.shape[1]} controls, "
          f"{m.nnz / max(m.shape[0], 1):.1f} weights per vertex")
    print(f"  set-up: {build:.1f} s first build, {cached / 2:.2f} s from the cache")
    fidelity(anim)
    dq = np.random.default_rng(0).normal(size=(m.shape[1], 3))
    out = np.empty((m.shape[0], 3))
    everything = np.concatenate([p.vertices for p in face.parts.values()])
    copy_buf = np.empty_like(everything)
    floor = median_ms(lambda: np.copyto(copy_buf, everything))
    plain = median_ms(lambda: deformer.rest + m @ dq)
    deform = median_ms(lambda: deformer.deform(dq, out=out))
    print(f"  baseline copy of all vertices      {floor:7.3f} ms")
    print(f"  baseline rest + M @ dq (scipy)     {plain:7.3f} ms")
    print(f"  Deformer.deform(out=)              {deform:7.3f} ms   {deform / plain:5.2f}x scipy")
    for label, v in frames(anim).items():
        ms = median_ms(lambda: anim.pose(v))
        print(f"  Animator.pose {label:<20} {ms:7.3f} ms   {ms / plain:5.2f}x scipy, {ms / floor:6.1f}x copy"
              f"   {'<=' if ms <= 2.0 else '>'} 2 ms")


def main() -> int:
    from fapplayer.heads.ict.build import forget_built_head

    default_face()  # builds the head once and caches it on disk
    forget_built_head()
    t = time.perf_counter()
    default_face()
    print(f"built-in head read from its on-disk cache: {time.perf_counter() - t:.3f} s")
    try:
        bench(default_face())
    except FapplayerError as e:
        print(f"\nbuilt-in head: cannot set up its DFFD: {e.user_message()}")
    song = SHARED / "faces" / "song"
    if (song / "song.WRL").exists():
        bench(subdivided(load_face(song / "song.WRL", song / "song.fdp")))
    else:
        print(f"\n{song} is absent: Song benchmark skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
