"""Measure what `say` promises (issue 25's goals) and print each figure.

    PYTHONPATH=src .venv/bin/python tools/measure_say.py [--seeds 50] [--song ../shared/faces/song]

- Mandarin: the demo's 20 characters are spoken with no language mark in eSpeak NG's phoneme
  events, and give the same phonemes and visemes as the same sentence typed in pinyin;
- life on 20 s of English (the test's text, seed 0): the blinks, the inner-lid distance at each
  blink's middle on the built-in head (and the Song head when given), the head's largest turn,
  the lips at every p, b and m against the mouth-only stream, the frame count against the audio;
- over --seeds seeds: the spread of the blink count and of the head's largest turn.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

from fapplayer import speech  # noqa: E402
from fapplayer.animate import Animator  # noqa: E402
from fapplayer.face.io import load_face  # noqa: E402
from fapplayer.heads import default_face  # noqa: E402
from fapplayer.speech import chinese, life  # noqa: E402
from test_speech_chinese import SENTENCE, SENTENCE_PINYIN, sounds, visemes  # noqa: E402
from test_speech_life import TWENTY_SECONDS  # noqa: E402


def blink_middles(stream) -> list[int]:
    closed = np.flatnonzero(stream.values[:, 18] >= life.BLINK_TOP)
    runs = np.split(closed, np.flatnonzero(np.diff(closed) > 1) + 1) if len(closed) else []
    return [int(r[len(r) // 2]) for r in runs]


def lid_gaps(face, stream, frames) -> list[float]:
    animator = Animator(face)
    irisd0 = face.fapu.IRISD * 1024
    out = []
    for pose in animator.frames(stream, only=frames):
        out.append(max((np.linalg.norm(pose.feature_point(a) - pose.feature_point(b)) / irisd0,
                        abs(pose.feature_point(a)[1] - pose.feature_point(b)[1]) / irisd0)
                       for a, b in (("3.1", "3.3"), ("3.2", "3.4"))))
    return out


def head_max(stream) -> float:
    return float(life.head_turn_degrees(np.degrees(stream.values[:, [48, 47, 49]] / 1e5)).max())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--song", help="folder of song.WRL and song.fdp")
    args = parser.parse_args()

    spoken = speech.synthesize_parts(chinese.plan(SENTENCE, "cmn"), voice="cmn")
    typed = speech.synthesize(SENTENCE_PINYIN, voice="cmn-latn-pinyin")
    marks = [name for _, name in spoken.events if name.startswith("(")]
    print(f"Mandarin, {sum(chinese.has_han(c) for c in SENTENCE)} characters: {len(sounds(spoken))} phonemes, "
          f"language marks {marks or 'none'}; same phonemes as the pinyin: {sounds(spoken) == sounds(typed)}, "
          f"same visemes: {visemes(spoken) == visemes(typed)}")

    stream, said = speech.text_stream(TWENTY_SECONDS, life=0)
    segments = speech.to_segments(said.phones, said.alphabet)
    middles = blink_middles(stream)
    print(f"English, {said.duration:.2f} s, {stream.n_frames} frames (ceil(audio x fps) = "
          f"{math.ceil(said.duration * stream.fps - 1e-9)}): {len(middles)} blinks at "
          + ", ".join(f"{m / stream.fps:.2f}" for m in middles) + " s")
    faces = [("built-in head", default_face())]
    if args.song:
        folder = Path(args.song)
        faces.append(("Song head", load_face(folder / "song.WRL", folder / "song.fdp")))
    for name, face in faces:
        gaps = lid_gaps(face, stream, middles)
        print(f"  inner-lid distance at the blinks' middles on the {name}: max {max(g for g, _ in gaps):.3f} "
              f"IRISD (vertically {max(v for _, v in gaps):.3f}; at rest {lid_gaps(face, stream, [0])[0][0]:.3f})")
    head = np.degrees(stream.values[:, [48, 47, 49]] / 1e5)
    print(f"  head: largest turn from rest {head_max(stream):.2f} deg; yaw {head[:, 0].min():.2f} .. "
          f"{head[:, 0].max():.2f} deg, pitch {head[:, 1].min():.2f} .. {head[:, 1].max():.2f}, roll "
          f"{head[:, 2].min():.2f} .. {head[:, 2].max():.2f}")
    face = faces[0][1]
    animator = Animator(face)
    mns0 = face.fapu.MNS * 1024
    still = speech.speech_stream(segments, stream.fps, duration=said.duration)
    bilabials = [p for p in said.phones if p.label in ("p", "b", "m")]
    worst, moved = 0.0, 0.0
    for p in bilabials:
        m = round(0.5 * (p.start + p.end) * stream.fps)
        near = [f for f in (m - 1, m, m + 1) if 0 <= f < stream.n_frames]
        g = [np.linalg.norm(q.feature_point("2.2") - q.feature_point("2.3")) / mns0
             for q in animator.frames(stream, only=near)]
        h = [np.linalg.norm(q.feature_point("2.2") - q.feature_point("2.3")) / mns0
             for q in animator.frames(still, only=near)]
        worst = max(worst, min(g))
        moved = max(moved, max(abs(a - b) for a, b in zip(g, h)))
    print(f"  lips at {len(bilabials)} p/b/m: the closest frame within one of each middle at most {worst:.3f} MNS0 "
          f"apart; largest difference from the mouth-only stream {moved:.1e} MNS0")

    segs_cues = speech.speech_cues(segments, said.duration, clause_ends=said.clause_ends)
    counts, turns = [], []
    for seed in range(args.seeds):
        drawn = life.make_life(segs_cues, stream.fps, stream.n_frames, seed)
        counts.append(len(drawn.blinks))
        turns.append(float((life.head_turn_degrees(np.stack(
            [drawn.values[49], drawn.values[48], drawn.values[50]], 1) / life.AU_PER_DEGREE)).max()))
    print(f"over {args.seeds} seeds (cues without the audio's pitch): blinks {min(counts)}..{max(counts)} "
          f"(histogram {np.bincount(counts).tolist()}), largest head turn {min(turns):.2f}..{max(turns):.2f} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
