"""The demonstration reel (`fapplayer demo`, `make demo`): videos and the README's pictures."""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from .. import speech
from ..animate.fap_numbers import CLOSE_T_L_EYELID, HEAD_YAW
from ..files import check_outputs
from ..heads import default_face
from ..images import save_png
from ..mpeg4 import VISEMES
from ..mpeg4.faps import fap_values
from ..render import Renderer
from ..stream.demo import demo_stream
from .player import play
from .sheet import SheetCell, StreamFrames, expression_cells, render_mouth_sheet, render_sheet

#: What the demo head says about itself (renders/say.mp4).
SAY_DEMO_TEXT = ("Hello. I am the fapplayer head, and I speak with eSpeak. My lips meet on every p, b and m, "
                 "and for f and v my lower lip touches my upper teeth.")
#: Twenty characters of Mandarin (renders/say_cmn.mp4): "Hello, I am a talking head; I blink and nod."
SAY_CMN_TEXT = "你好，我是一个会说话的头像，我会眨眼也会点头。"
#: Visemes the demo's frame strip shows, each at the middle of its first phone in the text.
SAY_DEMO_VISEMES = (1, 2, 10, 14, 12, 7, 13, 8)
#: Every file the reel writes into its folder.
OUTPUTS = ("demo.mp4", "expressions.png", "demo_frames.png", "anatomy.png", "ict_neutral.png",
           "ict_three_quarter.png", "say.mp4", "say_cmn.mp4", "say_frames.png", "say_life.png")


def render_demo(out: str | Path, backend: str | None = None, quiet: bool = False) -> None:
    """Write the reel into folder `out`: demo.mp4 and its frames, the expressions, anatomy, the head at rest, say.mp4."""
    out = Path(out)
    check_outputs({f"--out's {name}": out / name for name in OUTPUTS})
    # The stream comes from code, not from streams/, so the demo works from any directory.
    stream = demo_stream()
    result = play(stream, out / "demo.mp4", size=(640, 480), backend=backend, progress=not quiet)
    print(f"wrote {result.output}: {result.frames_written} frames at {result.fps:g} fps, "
          f"rendered at {result.frames_per_second:.1f} frames/s")
    sheet, _ = render_sheet(expression_cells(), out / "expressions.png", title="MPEG-4 expressions (FAP 2)",
                            backend=backend)
    print(f"wrote {sheet}")
    # In each quarter of the demo, the frame where its expressions are strongest (not the
    # neutral start and end an even sampling would show).
    held = stream.held_highlevel()
    strength = held["expression_intensity1"] + held["expression_intensity2"]
    picks = np.array([w[0] + int(np.argmax(strength[w])) for w in np.array_split(np.arange(stream.n_frames), 4)])
    frames, _ = render_sheet(StreamFrames(stream, picks), out / "demo_frames.png", title="Frames of demo.mp4",
                             columns=4, backend=backend)
    print(f"wrote {frames}")
    # Anatomy (the README's picture): the jaw about its hinge, a smile, a blink, a head turn.
    anatomy = [SheetCell("open jaw", fap_values({3: 900})),
               SheetCell("smile", fap_values({}), {"expression_select1": 1, "expression_intensity1": 63}),
               SheetCell("blink", fap_values({19: 1024, 20: 1024, 21: 100, 22: 100})),
               SheetCell("head turn", fap_values({49: -35000, 48: -6000}))]
    picture, _ = render_sheet(anatomy, out / "anatomy.png", columns=4, size=(180, 216), view="three-quarter",
                              backend=backend)
    print(f"wrote {picture}")
    # The README's first pictures: the built-in head at rest, from the front and three-quarter.
    for view, name in (("front", "ict_neutral.png"), ("three-quarter", "ict_three_quarter.png")):
        with Renderer(default_face(), (480, 360), view=view, backend=backend) as renderer:
            print(f"wrote {save_png(renderer.render(), out / name)}")
    if speech.available():
        render_say_demo(out, backend, quiet)
    else:
        print("skipped say.mp4: eSpeak NG is not installed (`make setup` installs espeak-ng)", file=sys.stderr)


def render_say_demo(out: Path, backend: str | None, quiet: bool) -> None:
    """renders/say.mp4 and say_cmn.mp4 (the default head speaking English and Mandarin), say_frames.png
    (mouth close-ups) and say_life.png (a blink and a head turn)."""
    face = default_face()
    with tempfile.TemporaryDirectory(prefix="fapplayer-demo-") as tmp:
        # English first: eSpeak NG's timings depend a little on what the process said before.
        said = {}
        for text, name in ((SAY_DEMO_TEXT, "say.mp4"), (SAY_CMN_TEXT, "say_cmn.mp4")):
            wav = Path(tmp) / "say.wav"
            said[name] = speech.text_stream(text, wav, life=0)
            result = play(said[name][0], out / name, face=face, audio=wav, size=(640, 480), backend=backend,
                          progress=not quiet)
            print(f"wrote {result.output}: {said[name][1].duration:.2f} s of speech ({said[name][1].language}), "
                  f"{result.frames_written} frames")
    stream, spoken = said["say.mp4"]
    segments = speech.to_segments(spoken.phones, spoken.alphabet)
    held, highlevel = stream.held_values(), stream.held_highlevel()
    mouth = held.copy()
    mouth[:, [k - 1 for k in speech.LIFE_FAPS]] = 0.0  # close-ups of the mouth, at rest otherwise
    cells = []
    for viseme in SAY_DEMO_VISEMES:
        seg = next((s for s in segments if s.viseme == viseme), None)
        if seg is None:
            continue
        f = min(int(round(seg.centre * stream.fps)), stream.n_frames - 1)
        cells.append((f, SheetCell(f"{f / stream.fps:.2f} s /{seg.label}/ {VISEMES[viseme].name}", mouth[f],
                                   {k: int(v[f]) for k, v in highlevel.items()})))
    cells.sort(key=lambda c: c[0])
    sheet, _ = render_mouth_sheet([c for _, c in cells], out / "say_frames.png", face=face, backend=backend,
                                  title=f"Frames of say.mp4: \"{SAY_DEMO_TEXT[:48]}...\"")
    print(f"wrote {sheet}")
    life_strip(stream, out / "say_life.png", face, backend)


def life_strip(stream, output: Path, face, backend: str | None) -> None:
    """A strip of frames of a `say` stream: before, in the middle of and after a blink, and the head
    turned furthest each way."""
    held, highlevel = stream.held_values(), stream.held_highlevel()
    closed = held[:, CLOSE_T_L_EYELID - 1]
    middle = int(np.argmax(closed))
    yaw = np.degrees(held[:, HEAD_YAW - 1] * 1e-5)
    picks = [(max(middle - 3, 0), "before the blink"), (middle, "blink, lids shut"),
             (min(middle + 4, stream.n_frames - 1), "after it"),
             (int(np.argmax(yaw)), "head turned left"), (int(np.argmin(yaw)), "head turned right")]
    cells = [SheetCell(f"{f / stream.fps:.2f} s {what}" + (f" {abs(yaw[f]):.1f}°" if "head" in what else ""),
                       held[f], {k: int(v[f]) for k, v in highlevel.items()}) for f, what in sorted(picks)]
    picture, _ = render_sheet(cells, output, columns=len(cells), size=(200, 240), view="three-quarter", face=face,
                              backend=backend, title="Frames of say.mp4: a blink, the gaze and the head's turn")
    print(f"wrote {picture}")
