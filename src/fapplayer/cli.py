"""The `fapplayer` command: play | batch | sheet | info | fit | compare | say | visemes | export | view | demo.

Each sub-command is one small function that turns arguments into calls of the library. Errors a
user can fix arrive as `FapplayerError` and are printed as one line; nothing prints a traceback
unless FAPPLAYER_DEBUG=1 is set.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence

from .errors import FaceFormatError, FapplayerError

# ---------------------------------------------------------------------------- arguments
# "studio" is the renderer's own background (render.DEFAULT_BACKGROUND), looked up when asked
# for: importing the renderer here would make every command, `info` too, load numba.
COLOR_NAMES = {"white": (1.0, 1.0, 1.0), "black": (0.0, 0.0, 0.0), "grey": (0.5, 0.5, 0.5), "gray": (0.5, 0.5, 0.5),
               "studio": None, "blue": (0.16, 0.22, 0.32), "green": (0.0, 0.69, 0.25)}


def parse_size(text: str) -> tuple[int, int]:
    """"640x480" -> (640, 480)."""
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = None
    if not sep or size is None or min(size) < 16 or max(size) > 8192:
        raise FapplayerError(f"bad size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480 (16 to 8192 pixels)")
    return size


def parse_color(text: str) -> tuple[float, float, float]:
    """"#rrggbb", "r,g,b" (0-255, or 0-1 when all are ≤ 1 with a decimal point) or a name -> floats 0..1."""
    t = text.strip().lower()
    if t == "studio":
        from .render import DEFAULT_BACKGROUND

        return DEFAULT_BACKGROUND
    if t in COLOR_NAMES:
        return COLOR_NAMES[t]
    try:
        if t.startswith("#") and len(t) == 7:
            return tuple(int(t[k:k + 2], 16) / 255.0 for k in (1, 3, 5))
        parts = [float(p) for p in t.split(",")]
        if len(parts) == 3:
            unit = "." in t and all(0 <= p <= 1 for p in parts)
            rgb = tuple(p if unit else p / 255.0 for p in parts)
            if all(0 <= c <= 1 for c in rgb):
                return rgb
    except ValueError:
        pass
    raise FapplayerError(f"bad colour {text!r}: expected #rrggbb, R,G,B (0-255) or one of {', '.join(COLOR_NAMES)}")


MAX_FAP_VALUE = 1e6  # beyond any FAP's range (rotations in 1e-5 rad reach about 3e5)


def parse_values(text: str) -> list[float]:
    """"0,256,512" -> [0.0, 256.0, 512.0] (finite, within ±MAX_FAP_VALUE)."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or not all(abs(v) <= MAX_FAP_VALUE for v in values):
        raise FapplayerError(f"bad --values {text!r}: expected numbers within ±{MAX_FAP_VALUE:g} separated by "
                             "commas, e.g. 0,256,512,1024")
    return values


def add_face_arguments(parser) -> None:
    """--face MESH and --fdp FDP, which every command that poses a face takes."""
    parser.add_argument("--face", metavar="MESH", help="face mesh (VRML, OBJ, PLY, GLB); default the built-in head")
    parser.add_argument("--fdp", metavar="FDP", help="feature points of --face (Xface .fdp or JSON)")


def add_render_arguments(parser, default_size: str) -> None:
    """The face and picture options `fapplayer play` and `sheet` share."""
    from .render import VIEWS
    from .render.backend import BACKENDS

    add_face_arguments(parser)
    parser.add_argument("--size", default=default_size, metavar="WxH", help=f"picture size (default {default_size})")
    parser.add_argument("--view", choices=tuple(VIEWS), default="front")
    parser.add_argument("--background", default="studio", metavar="COLOUR",
                        help="#rrggbb, R,G,B (0-255) or a name: " + ", ".join(COLOR_NAMES) + " (default studio)")
    parser.add_argument("--backend", choices=tuple(BACKENDS), help="offscreen GL (default $FAPPLAYER_BACKEND or egl)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary line")


def check_face_args(mesh: str | None, fdp: str | None) -> None:
    """--fdp describes the feature points of --face: alone it is an error."""
    if fdp and not mesh:
        raise FapplayerError("--fdp needs --face MESH")


def face_from_args(mesh: str | None, fdp: str | None):
    """The face of --face MESH (+ --fdp FDP), or the default head."""
    from .face import default_face, load_face

    check_face_args(mesh, fdp)
    return default_face() if mesh is None else load_face(mesh, fdp)


def face_inputs(mesh: str | None, fdp: str | None) -> dict[str, str | None]:
    """The files --face MESH (+ --fdp FDP, or the FDP found beside the mesh) reads, for check_outputs."""
    from .face.load import fdp_beside

    beside = fdp_beside(mesh) if mesh is not None and fdp is None else None
    return {"--face": mesh, "--fdp": fdp if fdp is not None else beside}


# ---------------------------------------------------------------------------- commands

def _cmd_info(args: argparse.Namespace) -> int:
    """fapplayer info STREAM [--json]."""
    import json

    from .mpeg4 import EXPRESSIONS, VISEMES
    from .stream import read_fap

    info = read_fap(args.stream, clamp=args.clamp).summary()
    if args.json:
        print(json.dumps(info, ensure_ascii=False))
        return 0
    frames = info["frames"]
    numbers = " (frame numbers {}..{})".format(*info["frame_numbers"]) if frames else ""
    used = info["faps_used"]
    out = [f"stream    {info['source']}", f"version   {info['version']}", f"name      {info['name']}",
           f"fps       {info['fps']:g}", f"frames    {frames}{numbers}", f"duration  {info['duration_s']:.3f} s",
           f"FAPs used {len(used)}" + (": " + " ".join(map(str, used)) if used else "")]
    for f in info["faps"]:
        out.append(f"  {f['number']:3d} {f['name']:22s} {f['fapu']:5s} {f['min']:>10} .. {f['max']:<10} "
                   f"in {f['frames']} frame(s)")
    names = {"viseme": {v.number: v.name for v in VISEMES}, "expression": {e.number: e.name for e in EXPRESSIONS}}
    for key, fap in (("viseme", 1), ("expression", 2)):
        use = info["highlevel"].get(key)
        if use is None:
            out.append(f"FAP {fap} {key}: not sent")
            continue
        chosen = ", ".join(f"{v} {names[key].get(v, '?')}" for v in use["selected"])
        ranges = ", ".join(f"{n} {r['min']}..{r['max']}" for n, r in use["fields"].items())
        out.append(f"FAP {fap} {key}: in {use['frames']} frame(s); {key}s {chosen}; {ranges}")
    out.append(f"warnings  {len(info['warnings'])}")
    out.extend(f"  - {w}" for w in info["warnings"])
    print("\n".join(out))
    return 0


def _cmd_play(args: argparse.Namespace) -> int:
    """fapplayer play STREAM -o OUT."""
    from . import player
    from .output.files import check_outputs

    check_outputs({"-o": args.output}, {"STREAM": args.stream, "--audio": args.audio,
                                        **face_inputs(args.face, args.fdp)})
    size, background = parse_size(args.size), parse_color(args.background)
    face = face_from_args(args.face, args.fdp)
    result = player.play(args.stream, args.output, face=face, audio=args.audio, size=size, view=args.view,
                         background=background, backend=args.backend, fps=args.fps,
                         progress=False if args.quiet else None, max_seconds=args.max_seconds)
    for message in result.warnings:
        print(f"warning: {message}", file=sys.stderr)
    if not args.quiet:
        print(f"wrote {result.output}: {result.frames_written} frames at {result.fps:g} fps "
              f"({result.frames_written / result.fps:.2f} s), rendered at {result.frames_per_second:.1f} frames/s",
              file=sys.stderr)
    return 0


# ---------------------------------------------------------------------------- batch
class _ItemOptionParser(argparse.ArgumentParser):
    """Parses the options of one manifest row; a mistake is an error of that row, not an exit."""

    def error(self, message: str):
        raise FapplayerError(message)


def _item_option_parser(args: argparse.Namespace) -> argparse.ArgumentParser:
    """The options a manifest row may give, defaulting to the batch's own."""
    from .render import VIEWS

    p = _ItemOptionParser(prog="options", add_help=False)
    p.add_argument("--face", default=args.face)
    p.add_argument("--fdp", default=args.fdp)
    p.add_argument("--size", default=args.size)
    p.add_argument("--view", choices=tuple(VIEWS), default=args.view)
    p.add_argument("--background", default=args.background)
    p.add_argument("--fps", type=float, default=args.fps)
    return p


def _batch_settings(ns: argparse.Namespace) -> dict:
    """Typed item settings from parsed options."""
    from pathlib import Path

    check_face_args(ns.face, ns.fdp)
    return dict(face=Path(ns.face) if ns.face else None, fdp=Path(ns.fdp) if ns.fdp else None,
                size=parse_size(ns.size), view=ns.view, background=parse_color(ns.background),
                fps=ns.fps)


def batch_items(args: argparse.Namespace) -> list:
    """The items of `fapplayer batch INPUTS... -o OUTDIR` (manifests and streams, in the order given)."""
    from pathlib import Path

    from . import batch

    outdir = Path(args.output)
    options = _item_option_parser(args)
    defaults = _batch_settings(options.parse_args([]))
    items = []
    for text in args.inputs:
        if batch.is_manifest(text):
            for row in batch.read_manifest(text):
                try:
                    settings = _batch_settings(options.parse_args(row.options))
                except FapplayerError as exc:
                    raise FapplayerError(f"options: {exc.reason}", text, row.line) from None
                items.append(batch.item_from_row(row, outdir, Path(text), **settings))
            continue
        for stream, name in batch.find_streams([text]):
            items.append(batch.BatchItem(stream, outdir / name, batch.audio_beside(stream), **defaults))
    return items


def _cmd_batch(args: argparse.Namespace) -> int:
    """fapplayer batch INPUTS... -o OUTDIR."""
    from . import batch

    items = batch_items(args)
    try:
        statuses = batch.render_many(items, args.output, jobs=args.jobs, threads=args.threads,
                                     scheduler=args.scheduler, force=args.force, backend=args.backend,
                                     progress=False if args.quiet else None, shared=False if args.copy_back else None)
    except batch.BatchInterrupted as stop:
        done = sum(1 for s in stop.statuses if s.status != "pending")
        print(f"interrupted: {done} of {len(stop.statuses)} items done, no partial file left; run the same "
              f"command again to render the rest (see {os.path.join(args.output, batch.REPORT_NAME)})", file=sys.stderr)
        return 130
    counts = {k: sum(1 for s in statuses if s.status == k) for k in ("ok", "failed", "skipped")}
    for s in statuses:
        if s.status == "failed":
            print(f"failed: {s.error if s.error and s.error.startswith(s.stream) else s.stream + ': ' + str(s.error)}",
                  file=sys.stderr)
    if not args.quiet:
        frames = sum(s.frames or 0 for s in statuses if s.status == "ok")
        warned = sum(1 for s in statuses if s.status == "ok" and s.warnings)
        print(f"batch: {counts['ok']} ok, {counts['failed']} failed, {counts['skipped']} skipped (complete); "
              f"{frames} frames written" + (f"; {warned} with warnings" if warned else "")
              + f"; see {os.path.join(args.output, batch.REPORT_NAME)}", file=sys.stderr)
    return 1 if counts["failed"] else 0


def _cmd_sheet(args: argparse.Namespace) -> int:
    """fapplayer sheet -o OUT.png."""
    from .output import sheet
    from .output.files import check_outputs

    check_outputs({"-o": args.output}, {"--stream": args.stream, **face_inputs(args.face, args.fdp)})
    face = face_from_args(args.face, args.fdp)
    if args.fap is not None:
        cells = sheet.sweep_cells(args.fap, parse_values(args.values or "0,256,512,1024"))
        title = f"FAP {args.fap} sweep"
    elif args.stream is not None:
        cells = sheet.stream_cells(args.stream, args.frames)
        title = f"{os.path.basename(args.stream)}: {len(cells.picks)} frames"
    elif args.set == "visemes":
        cells, title = sheet.viseme_cells(), "MPEG-4 visemes (FAP 1)"
    else:
        cells, title = sheet.expression_cells(), "MPEG-4 expressions (FAP 2, full intensity)"
    out, warnings = sheet.render_sheet(
        cells, args.output, title=f"{title} - {face.name}", columns=args.columns, face=face,
        size=parse_size(args.size), view=args.view, background=parse_color(args.background),
        backend=args.backend)
    for message in warnings:
        print(f"warning: {message}", file=sys.stderr)
    if not args.quiet:
        print(f"wrote {out}", file=sys.stderr)
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    """fapplayer compare A.png B.png."""
    from .output.compare import Tolerance, compare_images, diff_heatmap, load_rgb
    from .output.files import check_outputs, save_png

    check_outputs({"--diff": args.diff}, {"A": args.a, "B": args.b})
    tolerance = Tolerance.parse(args.tolerance)
    a, b = load_rgb(args.a), load_rgb(args.b)
    if a.shape != b.shape:
        print(f"{args.a} and {args.b}: sizes differ ({a.shape[1]}x{a.shape[0]} vs {b.shape[1]}x{b.shape[0]})")
        return 1
    result = compare_images(a, b)
    if args.diff:
        save_png(diff_heatmap(a, b), args.diff)
    passes = result.passes(tolerance)
    verdict = "within tolerance" if passes else "BEYOND tolerance: " + "; ".join(result.failures(tolerance))
    print(f"{result.summary()} -> {verdict}")
    return 0 if passes else 1


def _cmd_fit(args: argparse.Namespace) -> int:
    """fapplayer fit TARGETS -o OUT."""
    from .face import default_face, fit_face, load_face, write_face
    from .face import photos
    from .face.export import face_files
    from .face.fit import read_targets
    from .output.files import check_outputs

    outputs = {("-o" if what == "the mesh" else "--fdp-out" if what == "the FDP" else what): path
               for what, path in face_files(args.output, args.fdp_out).items()}
    check_outputs(outputs, {"TARGETS": args.targets, "--front": args.front, "--side": args.side,
                            "--front-landmarks": args.front_landmarks, "--side-landmarks": args.side_landmarks,
                            **face_inputs(args.face, args.fdp)})

    photo_args = (args.front, args.front_landmarks, args.side, args.side_landmarks)
    if any(photo_args) and not all(photo_args):
        raise FapplayerError("--front, --front-landmarks, --side and --side-landmarks go together")
    if (args.targets is None) == (not any(photo_args)):
        raise FapplayerError("give either TARGETS.json or the two photos with their landmarks, not both")
    face = load_face(args.face, args.fdp) if args.face else default_face()
    notes = list(face.warnings)
    pair = None
    if args.targets is not None:
        targets = read_targets(args.targets)
    else:
        targets, pair, found = photos.photo_targets(
            face, photos.read_landmarks(args.front_landmarks), photos.read_landmarks(args.side_landmarks))
        notes += found
    # The built-in head has identity modes: the fit finds the person's shape before DFFD.
    modes = None
    if not args.face and not args.no_identity:
        from .face.ict import ict_identity_modes
        modes = ict_identity_modes()
    try:
        fitted = fit_face(face, targets, modes=modes)
    except FaceFormatError as exc:
        if exc.path is not None or args.targets is None:
            raise
        raise FaceFormatError(exc.reason, args.targets) from None  # a bad target: name the file it came from
    if pair is not None:
        fitted = photos.photo_texture(fitted, pair, photos.read_photo(args.front), photos.read_photo(args.side))
    mesh, fdp = write_face(fitted, args.output, args.fdp_out)
    for note in notes + fitted.warnings:
        print(f"warning: {note}", file=sys.stderr)
    print(f"fitted {len(targets)} feature points of {face.name!r}: wrote {mesh} and {fdp}")
    print(f"play it with: fapplayer play STREAM.fap --face {mesh} --fdp {fdp}")
    return 0


# ---------------------------------------------------------------------------- speech (say, visemes)
def parse_expression(text: str) -> tuple[int, float]:
    """"joy:0.6" (an MPEG-4 expression name or number, an intensity 0..1) -> (1, 0.6)."""
    from .mpeg4 import EXPRESSIONS

    name, sep, amount = text.partition(":")
    names = {e.name: e.number for e in EXPRESSIONS}
    number = names.get(name.strip().lower())
    if number is None and name.strip().isdigit() and int(name) < len(EXPRESSIONS):
        number = int(name)
    try:
        intensity = float(amount) if sep else 1.0
    except ValueError:
        intensity = float("nan")
    if number is None or not 0.0 <= intensity <= 1.0:
        raise FapplayerError(f"bad --expression {text!r}: expected NAME:INTENSITY with NAME one of "
                             f"{', '.join(names)} and INTENSITY 0 to 1, e.g. joy:0.6")
    return number, intensity


def _cmd_say(args: argparse.Namespace) -> int:
    """fapplayer say TEXT -o OUT.mp4."""
    import tempfile
    from contextlib import ExitStack
    from pathlib import Path

    from . import speech
    from .output.files import atomic_path, check_outputs
    from .output.video import check_fps, output_kind
    from .player import play
    from .stream import write_fap

    text = sys.stdin.read() if args.text == "-" else args.text
    check_outputs({"-o": args.output, "--fap": args.fap, "--wav": args.wav}, face_inputs(args.face, args.fdp))
    muxed = output_kind(args.output) == "mp4"  # GIFs and PNG frames carry no sound (keep it with --wav)
    expression = parse_expression(args.expression) if args.expression else None
    size, background = parse_size(args.size), parse_color(args.background)
    check_fps(args.fps, "--fps")
    with ExitStack() as keep:
        # --wav is renamed into place only when the video is done; otherwise it is a temporary file.
        if args.wav:
            wav = keep.enter_context(atomic_path(args.wav))
        else:
            wav = Path(keep.enter_context(tempfile.TemporaryDirectory(prefix="fapplayer-say-"))) / "speech.wav"
        # Speech first: it is quick, and a bad text or voice should not wait for the face.
        stream, spoken = speech.text_stream(text, wav, voice=args.voice, rate=args.rate, fps=args.fps,
                                            expression=expression)
        face = face_from_args(args.face, args.fdp)
        result = play(stream, args.output, face=face, audio=wav if muxed else None, size=size, view=args.view,
                      background=background, backend=args.backend, progress=False if args.quiet else None)
        if args.fap:
            write_fap(stream, args.fap)
    for message in result.warnings:
        print(f"warning: {message}", file=sys.stderr)
    if not args.quiet:
        kept = "".join(f", {p}" for p in (args.fap, args.wav) if p)
        print(f"wrote {result.output}{kept}: {spoken.duration:.2f} s of speech ({spoken.language}, "
              f"{len(spoken.phones)} phones), {result.frames_written} frames at {result.fps:g} fps", file=sys.stderr)
    return 0


def _cmd_visemes(args: argparse.Namespace) -> int:
    """fapplayer visemes TIMINGS -o OUT.fap."""
    from . import speech
    from .output.files import check_outputs
    from .output.video import check_fps
    from .stream import write_fap

    check_outputs({"-o": args.output}, {"TIMINGS": args.timings})
    check_fps(args.fps, "--fps")
    expression = parse_expression(args.expression) if args.expression else None
    phones = speech.read_phones(args.timings, tier=args.tier)
    alphabet = args.alphabet or speech.guess_alphabet(p.label for p in phones)
    stream = speech.phones_stream(phones, args.fps, alphabet=alphabet, expression=expression)
    write_fap(stream, args.output)
    for message in stream.warnings:
        print(f"warning: {message}", file=sys.stderr)
    if not args.quiet:
        print(f"wrote {args.output}: {stream.n_frames} frames at {stream.fps:g} fps ({stream.duration:.2f} s, "
              f"{len(phones)} phones read as {alphabet})", file=sys.stderr)
    return 0


#: What the demo head says about itself (renders/say.mp4).
SAY_DEMO_TEXT = ("Hello. I am the fapplayer head, and I speak with eSpeak. My lips meet on every p, b and m, "
                 "and for f and v my lower lip touches my upper teeth.")
#: Visemes the demo's frame strip shows, each at the middle of its first phone in the text.
SAY_DEMO_VISEMES = (1, 2, 10, 14, 12, 7, 13, 8)


def _say_demo(out, backend: str | None, quiet: bool) -> None:
    """renders/say.mp4 (the default head saying SAY_DEMO_TEXT) and say_frames.png (a frame strip)."""
    import tempfile
    from pathlib import Path

    from . import speech
    from .face import default_face
    from .mpeg4 import VISEMES
    from .output.sheet import SheetCell, render_mouth_sheet
    from .player import play

    face = default_face()
    with tempfile.TemporaryDirectory(prefix="fapplayer-demo-") as tmp:
        wav = Path(tmp) / "say.wav"
        stream, spoken = speech.text_stream(SAY_DEMO_TEXT, wav)
        result = play(stream, out / "say.mp4", face=face, audio=wav, size=(640, 480), backend=backend,
                      progress=not quiet)
    print(f"wrote {result.output}: {spoken.duration:.2f} s of speech, {result.frames_written} frames")
    segments = speech.to_segments(spoken.phones, spoken.alphabet)
    held, highlevel = stream.held_values(), stream.held_highlevel()
    cells = []
    for viseme in SAY_DEMO_VISEMES:
        seg = next((s for s in segments if s.viseme == viseme), None)
        if seg is None:
            continue
        f = min(int(round(seg.centre * stream.fps)), stream.n_frames - 1)
        cells.append((f, SheetCell(f"{f / stream.fps:.2f} s /{seg.label}/ {VISEMES[viseme].name}", held[f],
                                   {k: int(v[f]) for k, v in highlevel.items()})))
    cells.sort(key=lambda c: c[0])
    sheet, _ = render_mouth_sheet([c for _, c in cells], out / "say_frames.png", face=face, backend=backend,
                                  title=f"Frames of say.mp4: \"{SAY_DEMO_TEXT[:48]}...\"")
    print(f"wrote {sheet}")


def _cmd_export(args: argparse.Namespace) -> int:
    """fapplayer export STREAM -o OUT.glb | export --face-only -o OUT.glb."""
    from .export import export_animation, export_face
    from .export.animation import audio_beside
    from .output.files import check_outputs

    if args.face_only == (args.stream is not None):
        raise FapplayerError("give a STREAM to export, or --face-only for the rigged face alone (not both)")
    if args.face_only and (args.audio or args.blender):
        raise FapplayerError("--audio and --blender need a STREAM (--face-only writes no animation)")
    if os.path.splitext(args.output)[1].lower() != ".glb":
        raise FapplayerError(f"bad output {args.output!r}: expected a .glb file (binary glTF 2.0)")
    copy = audio_beside(args.output, args.audio) if args.audio else None
    check_outputs({"-o": args.output, "the audio copy": copy if copy is not None and str(copy) != args.audio else None},
                  {"STREAM": args.stream, "--audio": args.audio, **face_inputs(args.face, args.fdp)})
    face = face_from_args(args.face, args.fdp)
    if args.face_only:
        result = export_face(args.output, face=face)
    else:
        result = export_animation(args.stream, args.output, face=face, audio=args.audio, blender=args.blender)
    for message in result.warnings:
        print(f"warning: {message}", file=sys.stderr)
    if not args.quiet:
        what = f"{result.frames} frames, " if result.frames else "the face at rest, "
        beside = f"; the audio beside it: {result.audio}" if result.audio is not None else ""
        print(f"wrote {result.output}: {what}{result.targets} morph targets, {result.bytes / 1e6:.2f} MB{beside}",
              file=sys.stderr)
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    """fapplayer view [STREAM] [--html OUT.html]: the head in the browser."""
    from .output.files import check_outputs

    inputs = {"STREAM": args.stream, "--audio": args.audio, **face_inputs(args.face, args.fdp)}
    if args.html:
        from .web.page import write_page

        check_outputs({"--html": args.html}, inputs)
        out, warnings = write_page(args.html, args.stream, face=face_from_args(args.face, args.fdp), audio=args.audio)
        for message in warnings:
            print(f"warning: {message}", file=sys.stderr)
        print(f"wrote {out}: open it in a browser (it needs no server)", file=sys.stderr)
        return 0
    from .output.video import audio_duration
    from .stream import read_fap
    from .web.server import Viewer, ViewServer

    stream = read_fap(args.stream) if args.stream else None
    if args.audio:
        audio_duration(args.audio)  # a missing or unreadable sound is an error now, not in the page
    viewer = Viewer(face=face_from_args(args.face, args.fdp), stream=stream, audio=args.audio)
    for message in viewer.warnings:
        print(f"warning: {message}", file=sys.stderr)
    try:
        server = ViewServer(viewer, args.port)
    except OSError as exc:
        raise FapplayerError(f"cannot listen on 127.0.0.1:{args.port}: {exc.strerror or exc}") from None
    print(f"fapplayer view: {server.url} (Ctrl-C stops it)", flush=True)
    if not args.no_browser:
        import webbrowser

        webbrowser.open(server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt as exc:  # Ctrl-C is how a viewer ends; other stop signals report as usual
        if getattr(exc, "signum", signal.SIGINT) != signal.SIGINT:
            raise
        print("fapplayer view: stopped", file=sys.stderr)
        return 0
    finally:
        server.server_close()
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    """fapplayer demo --out renders: what `make demo` runs."""
    from pathlib import Path

    import numpy as np

    from .demostreams import demo_stream
    from .output.sheet import StreamFrames, expression_cells, render_sheet
    from .output.files import check_outputs
    from .player import play

    out = Path(args.out)
    names = ("demo.mp4", "expressions.png", "demo_frames.png", "anatomy.png", "ict_neutral.png",
             "ict_three_quarter.png", "say.mp4", "say_frames.png")
    check_outputs({f"--out's {name}": out / name for name in names})
    # The stream comes from code, not from streams/, so the demo works from any directory.
    stream = demo_stream()
    result = play(stream, out / "demo.mp4", size=(640, 480), backend=args.backend, progress=not args.quiet)
    print(f"wrote {result.output}: {result.frames_written} frames at {result.fps:g} fps, "
          f"rendered at {result.frames_per_second:.1f} frames/s")
    sheet, _ = render_sheet(expression_cells(), out / "expressions.png", title="MPEG-4 expressions (FAP 2)",
                            backend=args.backend)
    print(f"wrote {sheet}")
    # In each quarter of the demo, the frame where its expressions are strongest (not the
    # neutral start and end an even sampling would show).
    held = stream.held_highlevel()
    strength = held["expression_intensity1"] + held["expression_intensity2"]
    picks = np.array([w[0] + int(np.argmax(strength[w])) for w in np.array_split(np.arange(stream.n_frames), 4)])
    frames, _ = render_sheet(StreamFrames(stream, picks), out / "demo_frames.png", title="Frames of demo.mp4",
                             columns=4, backend=args.backend)
    print(f"wrote {frames}")
    # Anatomy (the README's picture): the jaw about its hinge, a smile, a blink, a head turn.
    from .mpeg4.faps import fap_values
    from .output.sheet import SheetCell

    anatomy = [SheetCell("open jaw", fap_values({3: 900})),
               SheetCell("smile", fap_values({}), {"expression_select1": 1, "expression_intensity1": 63}),
               SheetCell("blink", fap_values({19: 1024, 20: 1024, 21: 100, 22: 100})),
               SheetCell("head turn", fap_values({49: -35000, 48: -6000}))]
    picture, _ = render_sheet(anatomy, out / "anatomy.png", columns=4, size=(180, 216), view="three-quarter",
                              backend=args.backend)
    print(f"wrote {picture}")
    # The README's first pictures: the built-in head at rest, from the front and three-quarter.
    from .face import default_face
    from .output.files import save_png
    from .render import Renderer

    for view, name in (("front", "ict_neutral.png"), ("three-quarter", "ict_three_quarter.png")):
        with Renderer(default_face(), (480, 360), view=view, backend=args.backend) as renderer:
            print(f"wrote {save_png(renderer.render(), out / name)}")
    from . import speech

    if speech.available():
        _say_demo(out, args.backend, args.quiet)
    else:
        print("skipped say.mp4: eSpeak NG is not installed (`make setup` installs espeak-ng)", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(prog="fapplayer", description="Play and render MPEG-4 facial animation streams.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("info", help="what is in a .fap stream, and what is wrong with it")
    p.add_argument("stream")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--clamp", action="store_true", help="report values as clamped into the standard ranges")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("play", help="render a .fap stream to video")
    p.add_argument("stream")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="OUT.mp4, OUT.gif or frames/%%05d.png")
    p.add_argument("--audio", metavar="WAV", help="sound track muxed as AAC (mp4 only)")
    add_render_arguments(p, default_size="640x480")
    p.add_argument("--fps", type=float, help="output frame rate (default: the stream's)")
    p.add_argument("--max-seconds", type=float, metavar="S",
                   help="longest video allowed (default: 10x the stream's frames at its frame rate, at least 60)")
    p.set_defaults(func=_cmd_play)

    p = sub.add_parser("batch", help="render many .fap streams on every core, or on a Dask cluster",
                       description="Render many streams: one video per stream in OUTDIR, and OUTDIR/batch.json "
                                   "with each item's status. Rerunning skips the items whose videos are complete. "
                                   "Exit 1 when an item failed.")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help=".fap files, folders, globs, or manifests (.csv, .jsonl: stream,audio,face,fdp,output,options)")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder for the videos and batch.json")
    add_render_arguments(p, default_size="640x480")
    p.add_argument("--fps", type=float, help="output frame rate (default: each stream's)")
    p.add_argument("--jobs", type=int, metavar="N", help="worker processes (default: one for every two cores)")
    p.add_argument("--threads", type=int, metavar="T", help="rasteriser threads a process (LP_NUM_THREADS; default: the cores left over)")
    p.add_argument("--scheduler", metavar="ADDR", help="run on Dask: tcp://host:8786 (an existing cluster) or local "
                                                      "(a LocalCluster); needs the 'cluster' extra")
    p.add_argument("--copy-back", action="store_true", help="with --scheduler: send the videos back to this "
                                                            "machine instead of workers writing into OUTDIR")
    p.add_argument("--force", action="store_true", help="render every item again, complete or not")
    p.set_defaults(func=_cmd_batch)

    p = sub.add_parser("sheet", help="a labelled picture grid of expressions, visemes, a FAP sweep or frames")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png")
    p.add_argument("--set", choices=("expressions", "visemes"), default="expressions", help="what to show (default expressions)")
    p.add_argument("--fap", type=int, metavar="N", help="sweep low-level FAP N instead (see --values)")
    p.add_argument("--values", metavar="V,V,...", help="FAP values of the sweep (default 0,256,512,1024)")
    p.add_argument("--stream", metavar="S", help="show frames sampled from stream S instead (see --frames)")
    p.add_argument("--frames", type=int, default=8, metavar="N", help="frames sampled from --stream (default 8)")
    p.add_argument("--columns", type=int, metavar="N", help="cells per row")
    add_render_arguments(p, default_size="200x240")
    p.set_defaults(func=_cmd_sheet)

    p = sub.add_parser("compare", help="compare two images (PSNR, SSIM), exit 1 beyond tolerance")
    p.add_argument("a", metavar="A.png")
    p.add_argument("b", metavar="B.png")
    p.add_argument("--diff", metavar="D.png", help="write a difference heat-map")
    p.add_argument("--tolerance", metavar="SPEC", help="lowest scores accepted, e.g. psnr=30,ssim=0.95,patch=0.5 (these are the defaults)")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("fit", help="personalise the generic head to measured feature points")
    p.add_argument("targets", nargs="?", help='JSON {"2.1": [x, y, z], ...} (or use the four photo options)')
    p.add_argument("-o", "--output", required=True, help="the fitted face: .glb, .gltf or .obj (+ .mtl, .png)")
    p.add_argument("--fdp-out", help="its JSON FDP (default: beside the output as STEM.fdp.json)")
    p.add_argument("--face", help="the face to fit (default: the built-in head)")
    p.add_argument("--fdp", help="the FDP file of --face")
    p.add_argument("--front", help="front photo")
    p.add_argument("--front-landmarks", help='JSON {"2.1": [u, v], ...}: pixels on the front photo')
    p.add_argument("--side", help="side photo (profile)")
    p.add_argument("--side-landmarks", help='JSON {"2.1": [u, v], ...}: pixels on the side photo')
    p.add_argument("--no-identity", action="store_true",
                   help="fit the built-in head by DFFD alone, without its identity modes")
    p.set_defaults(func=_cmd_fit)

    p = sub.add_parser("say", help="speak a text with eSpeak NG: a talking-head video with the speech muxed in")
    p.add_argument("text", help='what to say (- reads it from standard input)')
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="OUT.mp4, OUT.gif or frames/%%05d.png")
    p.add_argument("--voice", default="en-us", help="an eSpeak NG voice or language: en-us, en-gb, de, fr, zh... "
                   "(`espeak-ng --voices`; default en-us)")
    p.add_argument("--rate", type=int, default=175, metavar="WPM", help="words per minute, 80-450 (default 175)")
    p.add_argument("--expression", metavar="NAME:INTENSITY", help="an expression held under the speech (FAP 2), "
                   "e.g. joy:0.6")
    add_render_arguments(p, default_size="640x480")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate of the stream and the video (default 25)")
    p.add_argument("--fap", metavar="OUT.fap", help="keep the FAP stream")
    p.add_argument("--wav", metavar="OUT.wav", help="keep the speech audio")
    p.set_defaults(func=_cmd_say)

    p = sub.add_parser("visemes", help="phoneme timings (MBROLA .pho, Praat TextGrid) -> a .fap stream")
    p.add_argument("timings", help="a .pho or .TextGrid file")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fap")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate (default 25)")
    p.add_argument("--alphabet", choices=("sampa", "arpabet", "ipa", "espeak-en"),
                   help="how the phonemes are written (default: guessed from the labels)")
    p.add_argument("--tier", help="the TextGrid tier of phones (default: the one named phones, or the only one)")
    p.add_argument("--expression", metavar="NAME:INTENSITY", help="an expression held under the speech, e.g. joy:0.6")
    p.add_argument("--quiet", action="store_true", help="no summary line")
    p.set_defaults(func=_cmd_visemes)

    p = sub.add_parser("export", help="a .fap stream on a face as glTF 2.0 animation (.glb) for Blender or three.js",
                       description="Write the face, its FAP morph targets, its jaw, neck, head and eye joints and "
                                   "the stream as a glTF animation (docs/gltf.md).")
    p.add_argument("stream", nargs="?", help="the .fap stream (not with --face-only)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.glb")
    p.add_argument("--audio", metavar="WAV", help="the stream's sound: copied beside OUT.glb, named in its extras")
    add_face_arguments(p)
    p.add_argument("--blender", action="store_true",
                   help="morph targets split by sign with weights in 0..1 (Blender clamps negative shape-key weights)")
    p.add_argument("--face-only", action="store_true", help="the rigged face and its FAP morph basis, no animation")
    p.add_argument("--quiet", action="store_true", help="no summary line")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("view", help="the head in your browser: orbit, a timeline, a stream with its sound, drop files",
                       description="Serve a local page on 127.0.0.1 that plays the face (and STREAM with --audio) "
                                   "in three.js; drop a .fap or a .wav on it. --html writes one file instead.")
    p.add_argument("stream", nargs="?", help="a .fap stream to play (or drop one on the page)")
    p.add_argument("--audio", metavar="WAV", help="the stream's sound (the page's clock)")
    add_face_arguments(p)
    p.add_argument("--html", metavar="OUT.html", help="write one self-contained page that opens from disk, and exit")
    p.add_argument("--port", type=int, default=0, help="the port on 127.0.0.1 (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="print the page's address without opening a browser")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("demo", help="render the built-in demonstration (what `make demo` runs)")
    p.add_argument("--out", default="renders", help="folder for demo.mp4 and expressions.png (default renders)")
    from .render.backend import BACKENDS

    p.add_argument("--backend", choices=tuple(BACKENDS), help="offscreen GL (default $FAPPLAYER_BACKEND or egl)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_demo)
    return parser


_caches_said: list[str] = []  # an unwritable cache is said once a run, whichever cache found it


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A Python warning (the caches, numpy) as one `warning:` line, like the program's own."""
    from .dffd import CacheWarning

    if issubclass(category, CacheWarning):
        if _caches_said:
            return
        _caches_said.append(str(message))
    print(f"warning: {message}", file=sys.stderr)


def _report_stop(signum: int) -> int:
    print("error: interrupted" if signum == signal.SIGINT else f"error: stopped by {signal.Signals(signum).name}",
          file=sys.stderr)
    return 128 + signum


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (2 for bad input, 128 + N after signal N)."""
    import warnings

    from .stopping import Stopped, stopped_by, watch

    with watch():
        try:
            args = build_parser().parse_args(argv)
            with warnings.catch_warnings():
                warnings.showwarning = _show_warning
                _caches_said.clear()
                return int(args.func(args) or 0)
        except FapplayerError as exc:
            if stopped_by() is not None:  # the stop broke something half-way (an import): not the input's fault
                return _report_stop(stopped_by())
            print(f"error: {exc.user_message()}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as exc:  # Ctrl-C, or a stop signal (stopping.Stopped)
            return _report_stop(exc.signum if isinstance(exc, Stopped) else signal.SIGINT)
        except BrokenPipeError:
            # `fapplayer info x.fap | head`: the reader left, which is not an error of ours.
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        except Exception as exc:  # a bug of ours: still one line, the traceback on request
            if stopped_by() is not None:
                return _report_stop(stopped_by())
            if os.environ.get("FAPPLAYER_DEBUG"):
                raise
            print(f"error: internal error: {type(exc).__name__}: {exc} (set FAPPLAYER_DEBUG=1 for the traceback)",
                  file=sys.stderr)
            return 3
