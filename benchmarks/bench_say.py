"""`fapplayer say`'s real-time factor: seconds of speech per second of wall time (run by hand).

    .venv/bin/python benchmarks/bench_say.py [--size 640x480] [--rounds 3] [--face MESH --fdp FDP]

Each round speaks SENTENCE (about 10 s with eSpeak NG's en-us voice at 175 words/min) the way
`fapplayer say` does, on the default face, to an mp4 with the speech muxed in, and times:
- synthesis: eSpeak NG's samples (to a WAV file) and phoneme events, phones -> visemes ->
  coarticulation -> FapStream;
- play: `player.play` from the stream to the finished mp4 (face set-up included), and within it
  the animation (FAP values -> vertices, its own thread), the render (normals, light, upload,
  draw, read-back) and the encode (writer thread and ffmpeg, overlapped with the rest).
The target is real time itself: the factor is audio seconds / wall seconds of synthesis +
play (target > 1, faster than real time). `say` adds life (blinks, gaze, head motion) by
default: each round also says the sentence with `--still`'s stream, just before, and the ratio
of the two wall times is life's cost on the same machine load. The baseline measured in the same round, just before,
is bench_play's bare pyrender loop drawing the same face as many times at the same size: its
frame rate / the stream's fps is the ceiling of any real-time factor on the machine as loaded
now, and say's frame rate over the bare loop's is what `say` costs beyond drawing. The face is loaded once, before the rounds, as a
long-running user would have it; its DFFD matrices come from the cache. The machine is shared
with other work, so rounds differ: the median round is printed, with the spread.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from fapplayer import speech  # noqa: E402
from fapplayer.cli.args import face_from_args  # noqa: E402
from fapplayer.options import parse_size  # noqa: E402
from fapplayer.play.player import play  # noqa: E402
from fapplayer.render import select_backend  # noqa: E402
from bench_play import bare_loop  # noqa: E402

SENTENCE = ("MPEG-4 facial animation was made for talking heads driven by text to speech. The synthesiser "
            "reports the phonemes with their timings, they become visemes, and the face speaks in sync "
            "with the audio, on any machine.")


def one_round(face, size, out: Path, life: int | None = 0) -> dict:
    """Time one `say` of SENTENCE (life: its seed, None for --still); returns the seconds of each stage."""
    wav = out.with_suffix(".wav")
    t0 = time.perf_counter()
    stream, spoken = speech.text_stream(SENTENCE, wav, life=life)
    t1 = time.perf_counter()
    result = play(stream, out, face=face, audio=wav, size=size, progress=False)
    t2 = time.perf_counter()
    render = result.update_seconds + result.upload_seconds + result.render_seconds + result.readback_seconds
    return {"audio": spoken.duration, "synthesis": t1 - t0, "play": t2 - t1, "animation": result.deform_seconds,
            "render": render, "encode": result.encode_seconds, "frames": result.frames_written,
            "total": t2 - t0}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--face")
    parser.add_argument("--fdp")
    args = parser.parse_args()
    if not speech.available():
        print("eSpeak NG is not installed (libespeak-ng.so.1): `make setup` installs espeak-ng")
        return 1
    size = parse_size(args.size)
    select_backend()  # before the bare loop imports pyrender
    face = face_from_args(args.face, args.fdp)
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            bare = bare_loop(face, size, 150)
            still = one_round(face, size, Path(tmp) / f"still{k}.mp4", life=None)
            r = one_round(face, size, Path(tmp) / f"say{k}.mp4")
            r["bare_fps"], r["say_fps"] = bare, r["frames"] / r["total"]
            r["life_cost"] = r["total"] / still["total"]
            rounds.append(r)
            print(f"round {k + 1}: {r['audio']:.2f} s of speech in {r['total']:.2f} s: "
                  f"real-time factor {r['audio'] / r['total']:.2f} ({r['audio'] / still['total']:.2f} with "
                  f"--still); say {r['say_fps']:.1f} frames/s, bare loop {bare:.1f} frames/s "
                  f"(ratio {r['say_fps'] / bare:.2f})")
    factors = sorted(r["audio"] / r["total"] for r in rounds)
    median = sorted(rounds, key=lambda r: r["audio"] / r["total"])[len(rounds) // 2]
    print(f"\nsay at {size[0]}x{size[1]} on {face.name!r}, {median['audio']:.2f} s of speech (eSpeak NG "
          f"{speech.espeak.version()}), {median['frames']} frames, {len(rounds)} round(s)")
    print(f"real-time factor (speech s / wall s): median {statistics.median(factors):.2f}, "
          f"range {factors[0]:.2f}-{factors[-1]:.2f} (target > 1)")
    costs = sorted(r["life_cost"] for r in rounds)
    print(f"wall time with life / with --still: median {statistics.median(costs):.2f}, "
          f"range {costs[0]:.2f}-{costs[-1]:.2f}")
    ratios = sorted(r["say_fps"] / r["bare_fps"] for r in rounds)
    print(f"say's frame rate / the bare loop's: median {statistics.median(ratios):.2f}; the bare loop's "
          f"ceiling on the real-time factor now: {median['bare_fps'] / 25:.2f}")
    print("split of the median round (s; animation and encode run alongside the render):")
    for key in ("synthesis", "play", "animation", "render", "encode"):
        print(f"  {key:10s} {median[key]:7.2f}  ({median[key] / median['audio']:.2f} s per s of speech)")
    print("the machine is shared with other work: figures move by tens of per cent between runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
