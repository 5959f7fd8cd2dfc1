"""What `fapplayer export` achieves on the built-in head (run by hand; the goals of issue 26).

    .venv/bin/python benchmarks/bench_export.py [--no-faps]

Prints, each with how it is measured:
- the .glb of a 10 s real stream (the shared Xface streams joy, anger and test played one after
  the other: 259 frames at 25 fps, 10.36 s): its size, and the export's time against the
  Animator posing the same frames (the ratio is what the fit and the writing add);
- the Khronos glTF validator's errors and warnings on it (npm gltf-validator, when installed);
- the farthest any vertex is from the Animator's (what `fapplayer play` renders), over every
  frame of the 7 shared real streams: with the FAP basis alone ("basis", the per-frame fit
  before the stream's residual targets) and played from the file and from its --blender split
  through the numpy glTF player (export/sample.py), with the residual targets each needed;
- per FAP, alone at a strong value of each sign (FAR and half of it), the farthest vertex of the
  per-frame fit on the basis alone ("fit"), of the exported stream of those values with its
  residual targets ("export"), and of the basis driven linearly from the FAP value alone
  ("live": what an engine driving `--face-only` gets, with the joints right): the table in
  docs/gltf.md.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer import read_fap  # noqa: E402
from fapplayer.animate import Animator  # noqa: E402
from fapplayer.export.animation import fit_stream, glb_bytes, rig_for  # noqa: E402
from fapplayer.export.document import METRES_PER_UNIT  # noqa: E402
from fapplayer.export.gltf import read_glb  # noqa: E402
from fapplayer.export.linear import FrameFit, probe_value  # noqa: E402
from fapplayer.export.sample import sample_meshes  # noqa: E402
from fapplayer.heads import default_face  # noqa: E402
from fapplayer.mpeg4 import FAPS  # noqa: E402
from fapplayer.stream import FapStream  # noqa: E402

SHARED = ROOT.parent / "shared" / "streams"
STREAMS = ("crystal_basic_emotion.fap", "greta_au_interpolation_2.fap", "vreng_anger.fap", "vreng_eyes.fap",
           "xface_anger.fap", "xface_joy.fap", "xface_test.fap")


def ten_seconds() -> FapStream:
    """The Xface streams joy, anger and test one after the other: 259 frames at 25 fps."""
    parts = [read_fap(SHARED / name) for name in ("xface_joy.fap", "xface_anger.fap", "xface_test.fap")]
    return FapStream.from_values(np.concatenate([p.values for p in parts]), np.concatenate([p.mask for p in parts]),
                                 fps=25.0, name="xface joy + anger + test")


def worst(glb, animator, stream) -> tuple[float, float, str]:
    """(worst, worst per-frame RMS, where) of the file against the Animator, in cm."""
    far, rms, where = 0.0, 0.0, ""
    for pose in animator.frames(stream):
        errors = []
        for name, v in sample_meshes(glb, pose.time).items():
            truth = pose.parts[name]
            e = np.linalg.norm(v[: len(truth)] / METRES_PER_UNIT - truth, axis=1)
            errors.append(e)
            if e.max() > far:
                far, where = float(e.max()), f"{name}, frame {pose.frame_number}"
        rms = max(rms, float(np.sqrt(np.mean(np.concatenate(errors) ** 2))))
    return far, rms, where


def basis_only(rig, fits) -> list[FrameFit]:
    """A StreamFit's frames without the stream's residual targets (what the FAP basis alone plays)."""
    return [FrameFit(f.joints, f.weights[:rig.n_targets], f.time) for f in fits]


def live_weights(rig, values: np.ndarray) -> np.ndarray:
    """Weights from FAP values alone, as extras.fapplayer.target_weights describes them."""
    w = np.zeros(rig.n_targets)
    primary = {}
    for i, t in enumerate(rig.target_list):
        v = values[t.fap - 1]
        if t.kind == "primary":
            if t.side == 0 or np.sign(v) == t.side:
                w[i] = v / t.value
            primary[(t.fap, t.side)] = t.value
    for i, t in enumerate(rig.target_list):
        if t.kind == "corrective":
            v = values[t.fap - 1]
            near = primary.get((t.fap, t.side), primary.get((t.fap, 0.0)))
            near = abs(near) * np.sign(t.value)
            if np.sign(v) == np.sign(t.value) and abs(v) > abs(near):
                w[i] = (v - near) / (t.value - near)
    return w


def main() -> int:
    """Print the figures (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-faps", action="store_true", help="skip the per-FAP table")
    args = parser.parse_args()
    face = default_face()
    animator = Animator(face)
    t0 = time.perf_counter()
    rig = rig_for(animator=animator)
    print(f"linear rig of the built-in head: {time.perf_counter() - t0:.1f} s, {rig.n_targets} morph targets "
          f"({sum(t.kind == 'corrective' for t in rig.target_list)} corrective)")

    stream = ten_seconds()
    t0 = time.perf_counter()
    for _ in animator.frames(stream):
        pass
    posing = time.perf_counter() - t0
    t0 = time.perf_counter()
    fits = fit_stream(rig, stream)
    data = glb_bytes(rig, stream, fits)
    export = time.perf_counter() - t0
    print(f"10 s stream ({stream.n_frames} frames, {stream.duration:.2f} s): .glb {len(data) / 1e6:.2f} MB "
          f"(goal <= 6; {fits.shared} shared and {fits.keyed} keyed residual targets, "
          f"{(len(data) - len(glb_bytes(rig, stream, basis_only(rig, fits)))) / 1e3:.0f} kB); export {export:.2f} s, "
          f"{export / posing:.1f}x the Animator posing the frames ({posing:.2f} s)")

    node = shutil.which("node")
    if node and (ROOT / "node_modules" / "gltf-validator").is_dir():
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "ten.glb"
            path.write_bytes(data)
            run = subprocess.run([node, str(ROOT / "tests" / "js" / "validate_gltf.mjs"), str(path)],
                                 capture_output=True, text=True, cwd=ROOT)
        issues = json.loads(run.stdout)["issues"]
        print(f"Khronos glTF validator: {issues['numErrors']} errors, {issues['numWarnings']} warnings, "
              f"{issues['numInfos']} infos (goal: 0 errors)")
    else:
        print("Khronos glTF validator: not installed (npm ci)")

    overall = overall_blender = 0.0
    print(f"worst vertex against the Animator (mm; the residual targets' bound {10 * fits.bound:.2f}):")
    for name in STREAMS:
        s = read_fap(SHARED / name)
        fitted = fit_stream(rig, s)
        far, rms, where = worst(read_glb(glb_bytes(rig, s, fitted)), animator, s)
        split, _, _ = worst(read_glb(glb_bytes(rig, s, fitted, blender=True)), animator, s)
        overall, overall_blender = max(overall, far), max(overall_blender, split)
        print(f"  {name:30s} {s.n_frames:4d} frames: basis {10 * fitted.before.max():.3f}, file {10 * far:.3f} "
              f"({where}), --blender {10 * split:.3f}; worst frame RMS {10 * rms:.3f}; residual targets "
              f"{fitted.shared} shared, {fitted.keyed} keyed")
    print(f"worst vertex over the 7 shared streams: {10 * overall:.3f} mm, --blender {10 * overall_blender:.3f} mm "
          f"(goal <= 3)")

    if args.no_faps:
        return 0
    print("\nper FAP alone (mm): fit = the basis alone, export = an exported stream (with its residual targets), "
          "live = --face-only driven from the value")
    print(f"{'FAP':>3s} {'name':22s} {'values':>16s} {'fit':>6s} {'export':>6s} {'live':>6s}")
    for k in animator.animatable_faps:
        if k <= 2:
            continue
        far = probe_value(animator, k, far=True)
        values = [far / 2, far] + ([-far / 2, -far] if FAPS[k - 1].bidirectional else [])
        fit_worst = export_worst = live_worst = 0.0
        rows = np.zeros((len(values), len(FAPS)))
        rows[:, k - 1] = values
        # The values as a stream sending FAP k alone, against the stream's own poses.
        one = FapStream.from_values(rows, rows != 0, fps=25.0, name=f"FAP {k}")
        exported = fit_stream(rig, one)
        for f, pose in enumerate(animator.frames(one)):
            y = rig.stacked(pose.parts)
            export_worst = max(export_worst, float(np.linalg.norm(exported.rig.play(exported[f]) - y, axis=1).max()))
        for v in rows:
            y = rig.stacked(animator.pose(v).parts)
            fitted = rig.fit(animator.pose(v).parts)
            fit_worst = max(fit_worst, float(np.linalg.norm(rig.play(fitted) - y, axis=1).max()))
            live = FrameFit(fitted.joints, live_weights(rig, v))
            live_worst = max(live_worst, float(np.linalg.norm(rig.play(live) - y, axis=1).max()))
        shown = f"±{far:.0f}" if FAPS[k - 1].bidirectional else f"0..{far:.0f}"
        print(f"{k:3d} {FAPS[k - 1].name:22s} {shown:>16s} {10 * fit_worst:6.2f} {10 * export_worst:6.2f} "
              f"{10 * live_worst:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
