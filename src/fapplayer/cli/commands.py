"""One function a sub-command: arguments in, calls of the library, a summary out (exit status returned).

Each imports what it needs when it runs, so that `fapplayer --help` and `fapplayer info` load
neither numba nor OpenGL.
"""
from __future__ import annotations

import argparse
import os
import sys

from ..errors import FaceFormatError, FapplayerError
from ..options import check_fps, parse_color, parse_size, parse_values
from .args import batch_items, face_from_args, face_inputs, parse_expression, read_text_argument

#: Seconds a save of the `fit --interactive` page may take to unwind after Ctrl-C (within the
#: command's stop deadline, cli.STOP_DEADLINES): its partial files go before the process ends.
SAVE_UNWIND = 8.0


def info(args: argparse.Namespace) -> int:
    """fapplayer info STREAM [--json]."""
    from ..mpeg4 import EXPRESSIONS, VISEMES
    from ..stream import read_fap

    info = read_fap(args.stream, clamp=args.clamp).summary()
    if args.json:
        import json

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


def play(args: argparse.Namespace) -> int:
    """fapplayer play STREAM -o OUT."""
    from ..play import player
    from ..files import check_outputs

    check_outputs({"-o": args.output}, {"STREAM": args.stream, "--audio": args.audio,
                                        **face_inputs(args.face, args.fdp)})
    size, background = parse_size(args.size), parse_color(args.background)
    face = face_from_args(args.face, args.fdp)  # play checks its files against the output
    result = player.play(args.stream, args.output, face=face, audio=args.audio, size=size, view=args.view,
                         background=background, backend=args.backend, fps=args.fps,
                         progress=False if args.quiet else None, max_seconds=args.max_seconds,
                         interpolate=args.interpolate)
    for message in result.warnings:
        print(f"warning: {message}", file=sys.stderr)
    if not args.quiet:
        print(f"wrote {result.output}: {result.frames_written} frames at {result.fps:g} fps "
              f"({result.frames_written / result.fps:.2f} s), rendered at {result.frames_per_second:.1f} frames/s",
              file=sys.stderr)
    return 0


def batch(args: argparse.Namespace) -> int:
    """fapplayer batch INPUTS... -o OUTDIR."""
    from .. import batch

    items = batch_items(args)
    try:
        statuses = batch.render_many(items, args.output, jobs=args.jobs, threads=args.threads,
                                     scheduler=args.scheduler, force=args.force, backend=args.backend,
                                     progress=False if args.quiet else None, shared=False if args.copy_back else None)
    except batch.BatchInterrupted as stop:
        done = sum(1 for s in stop.statuses if s.status != "pending")
        print(f"interrupted: {done} of {len(stop.statuses)} items done, no partial file left; run the same "
              f"command again to render the rest (see {os.path.join(args.output, batch.REPORT_NAME)})", file=sys.stderr)
        return 128 + stop.signum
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


def sheet(args: argparse.Namespace) -> int:
    """fapplayer sheet -o OUT.png."""
    from ..play import sheet
    from ..files import check_outputs

    check_outputs({"-o": args.output}, {"--stream": args.stream, **face_inputs(args.face, args.fdp)})
    face = face_from_args(args.face, args.fdp)
    check_outputs({"-o": args.output}, face.input_files())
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


def compare(args: argparse.Namespace) -> int:
    """fapplayer compare A.png B.png."""
    from ..output.compare import Tolerance, compare_images, diff_heatmap, load_rgb
    from ..files import check_outputs
    from ..images import save_png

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


def fit(args: argparse.Namespace) -> int:
    """fapplayer fit TARGETS -o OUT, or fapplayer fit --front F [--side S] -o OUT."""
    from ..face.io import load_face
    from ..files import check_outputs
    from ..fit import fit_person, read_targets
    from ..fit.personalise import FitOutputs
    from ..heads import default_face

    if args.side and not args.front:
        raise FapplayerError("--side needs --front: the front photo gives x and y, the side only adds depth")
    if args.targets is None and args.front is None:
        raise FapplayerError("expected what to fit the face to: TARGETS.json (measured feature points) or "
                             "--front PHOTO [--side PHOTO], found neither")
    if not args.output:
        raise FapplayerError("expected -o OUT, the fitted face to write (.glb, .gltf or .obj), found none")
    # The points found on a photo are written beside the output, to be corrected and given back
    # with --front-landmarks / --side-landmarks; points given that way are not written again.
    # The page saves both photos' points, moved or not (so --X-landmarks must not name them).
    views = [view for view, photo, given in (("front", args.front, args.front_landmarks),
                                             ("side", args.side, args.side_landmarks))
             if photo and (args.interactive or not given)]
    outputs = FitOutputs.beside(args.output, args.fdp_out, views)
    check_outputs(outputs.files(),
                  {"TARGETS": args.targets, "--front": args.front, "--side": args.side,
                   "--front-landmarks": args.front_landmarks, "--side-landmarks": args.side_landmarks,
                   **face_inputs(args.face, args.fdp)})
    if args.front_landmarks and not args.front:
        raise FapplayerError("--front-landmarks needs --front (the photo they are on)")
    if args.side_landmarks and not args.side:
        raise FapplayerError("--side-landmarks needs --side (the photo they are on)")
    if args.targets is not None and args.front is not None:
        raise FapplayerError("give either TARGETS.json or --front PHOTO (and --side PHOTO), not both")
    if args.interactive and args.targets is not None:
        raise FapplayerError("--interactive adjusts points on photos: give --front PHOTO (and --side PHOTO), "
                             "not TARGETS.json")
    face = load_face(args.face, args.fdp) if args.face else default_face()
    check_outputs(outputs.files(), face.input_files())
    notes = list(face.warnings)
    # The built-in head has identity modes: the fit finds the person's shape before DFFD.
    modes = None
    if not args.face and not args.no_identity:
        from ..fit import ict_identity_modes_100
        modes = ict_identity_modes_100()
    points: dict[str, dict] = {}
    if args.targets is not None:
        targets = read_targets(args.targets)
        try:
            fit = fit_person(face, targets, modes=modes)
        except FaceFormatError as exc:
            if exc.path is not None:
                raise
            raise FaceFormatError(exc.reason, args.targets) from None  # a bad target: name the file it came from
        fitted = fit.face
        notes += fitted.warnings
        summary = f"fitted {len(targets)} feature points of {face.name!r}"
    elif args.interactive:
        return _fit_interactive(args, face, modes, notes, outputs)
    else:
        from ..fit.personalise import personalise

        photos = _photo_points(args)
        result = personalise(photos, face=face, modes=modes, head_outline=args.head_outline)
        notes += result.warnings
        fitted = result.face
        points = {view: result.points_json(view) for view in outputs.points}
        summary = f"fitted {len(result.fit.measured)} feature points of {face.name!r} from photos"
    mesh, fdp, *_ = outputs.write(fitted, points)  # the head and the points found for it: all new, or none
    if args.front:
        _print_found(photos.front, photos.side, result.fit, outputs.points)
    for note in dict.fromkeys(notes):
        print(f"warning: {note}", file=sys.stderr)
    print(f"{summary}: wrote {mesh} and {fdp}")
    print(f"play it with: fapplayer play STREAM.fap --face {mesh} --fdp {fdp}")
    return 0


def _photo_points(args: argparse.Namespace):
    """The photos of `fit --front [--side]` with their points: found, or read from --X-landmarks."""
    from ..fit.personalise import find_points, read_photo, read_points

    return find_points(read_photo(args.front), read_photo(args.side) if args.side else None,
                       front_path=args.front, side_path=args.side,
                       front_given=read_points(args.front_landmarks) if args.front_landmarks else None,
                       side_given=read_points(args.side_landmarks) if args.side_landmarks else None)


def _fit_interactive(args: argparse.Namespace, face, modes, notes: list[str], outputs) -> int:
    """fapplayer fit --interactive: the points found (or given) shown on a page to adjust; Save writes `outputs`."""
    import signal
    from pathlib import Path

    from ..web.studio import Studio, StudioServer

    photos = _photo_points(args)
    notes += photos.warnings
    studio = Studio(face, photos, {"front": Path(args.front), "side": args.side and Path(args.side)}, outputs,
                    modes=modes, head_outline=args.head_outline)
    _print_found(photos.front, photos.side, None, {})
    for note in dict.fromkeys(notes):
        print(f"warning: {note}", file=sys.stderr)
    try:
        server = StudioServer(studio, args.port)
    except OSError as exc:
        raise FapplayerError(f"cannot listen on 127.0.0.1:{args.port}: {exc.strerror or exc}") from None
    studio.on_save = lambda result: print(f"saved: wrote {', '.join(result['written'])}", flush=True)
    print(f"fapplayer fit --interactive: {server.url} (Save writes {outputs.mesh}; Ctrl-C stops it)", flush=True)
    if not args.no_browser:
        import webbrowser

        webbrowser.open(server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt as exc:  # Ctrl-C is how the page's server ends; other stop signals report as usual
        if getattr(exc, "signum", signal.SIGINT) != signal.SIGINT:
            raise
        if studio.unsaved():
            print("warning: the points were changed on the page since the last save and are not written",
                  file=sys.stderr)
        print("fapplayer fit --interactive: stopped", file=sys.stderr)
        return 0
    finally:
        server.server_close()
        # A save under way stops at its next file (the stop is remembered) and removes its partial
        # file; the process must not exit before it has.
        if not studio.finish(timeout=SAVE_UNWIND):
            from ..stopping import hard_stop

            print(f"warning: a save did not end within {SAVE_UNWIND:.0f} s of the stop", file=sys.stderr)
            hard_stop(signal.SIGINT)  # its partial files go with the process (the clean-ups), nothing after
    return 0


def _print_found(front, side, result, written: dict[str, os.PathLike]) -> None:
    """Which points each photo gave (and how sure), which the identity prior placed, and where
    each photo's points were written (`written`: view -> path)."""
    def listing(points):
        return ", ".join(f"{k} ({points.confidence.get(k, '?')})" for k in sorted(points.points, key=_fp_order))

    origin = "found" if front.confidence and "given" not in front.confidence.values() else "given"
    print(f"front photo: {len(front.points)} points {origin} (face score {front.score:.2f}, turned "
          f"{abs(front.turn):.0f} degrees): {listing(front)}")
    if side is not None:
        origin = "found" if "given" not in side.confidence.values() else "given"
        print(f"side photo: {len(side.points)} points {origin} on the profile: {listing(side)}")
    if result is not None and result.from_prior:
        print(f"from the identity prior ({len(result.from_prior)}): {', '.join(sorted(result.from_prior, key=_fp_order))}")
    for view, path in written.items():
        print(f"wrote the {view} photo's points to {path} (correct them and give them back with --{view}-landmarks)")


def _fp_order(fp: str) -> tuple[int, int]:
    group, _, index = fp.partition(".")
    return int(group), int(index)


def say(args: argparse.Namespace) -> int:
    """fapplayer say TEXT -o OUT.mp4."""
    from contextlib import ExitStack
    from pathlib import Path

    from .. import speech
    from ..files import atomic_path, check_outputs, is_pattern
    from ..partials import claim_partial, drop_partial
    from ..output.video import output_kind
    from ..play.player import play
    from ..speech.espeak import check_voice
    from ..stream.writer import format_fap

    outputs = {"-o": args.output, "--fap": args.fap, "--wav": args.wav}
    check_outputs(outputs, face_inputs(args.face, args.fdp))
    text = read_text_argument(args.text)
    muxed = output_kind(args.output) == "mp4"  # GIFs and PNG frames carry no sound (keep it with --wav)
    expression = parse_expression(args.expression) if args.expression else None
    size, background = parse_size(args.size), parse_color(args.background)
    check_fps(args.fps, "--fps")
    if args.voice is not None:  # None: chosen for the text's script
        check_voice(args.voice)  # before the library sees it: it opens any path as a voice file
    face = face_from_args(args.face, args.fdp)
    check_outputs(outputs, face.input_files())  # its MTL, textures, buffers too
    output = Path(args.output)
    with ExitStack() as keep:
        # One transaction: --wav and --fap are written to partial names first and moved into
        # place just after the video, so that a failure leaves none of the three; once the video
        # is in place they follow it even after a stop.
        if args.wav:
            wav = keep.enter_context(atomic_path(args.wav, after_stop=True))
        else:  # the speech for the video alone: a partial beside it, gone with it (and after a kill)
            wav = claim_partial((output.parent / "speech.wav") if is_pattern(output) else output.with_suffix(".wav"))
            keep.callback(drop_partial, wav)
        stream, spoken = speech.text_stream(text, wav, voice=args.voice, rate=args.rate, fps=args.fps,
                                            expression=expression, life=None if args.still else args.seed)
        if args.fap:
            fap = keep.enter_context(atomic_path(args.fap, after_stop=True))
            fap.write_text(format_fap(stream), encoding="utf-8", newline="\n")
        result = play(stream, args.output, face=face, audio=wav if muxed else None, size=size, view=args.view,
                      background=background, backend=args.backend, progress=False if args.quiet else None)
    for message in result.warnings:
        print(f"warning: {message}", file=sys.stderr)
    if not args.quiet:
        kept = "".join(f", {p}" for p in (args.fap, args.wav) if p)
        print(f"wrote {result.output}{kept}: {spoken.duration:.2f} s of speech ({spoken.language}, "
              f"{len(spoken.phones)} phones), {result.frames_written} frames at {result.fps:g} fps", file=sys.stderr)
    return 0


def visemes(args: argparse.Namespace) -> int:
    """fapplayer visemes TIMINGS -o OUT.fap."""
    from .. import speech
    from ..speech.coarticulation import check_length
    from ..files import check_outputs
    from ..stream import write_fap

    check_outputs({"-o": args.output}, {"TIMINGS": args.timings})
    check_fps(args.fps, "--fps")
    expression = parse_expression(args.expression) if args.expression else None
    phones = speech.read_phones(args.timings, tier=args.tier)
    check_length(phones, max_seconds=args.max_seconds, source=args.timings)  # before anything is allocated
    alphabet = args.alphabet or speech.guess_alphabet(p.label for p in phones)
    stream = speech.phones_stream(phones, args.fps, alphabet=alphabet, expression=expression,
                                  life=args.seed if args.life else None, max_seconds=args.max_seconds)
    write_fap(stream, args.output)
    for message in stream.warnings:
        print(f"warning: {message}", file=sys.stderr)
    if not args.quiet:
        print(f"wrote {args.output}: {stream.n_frames} frames at {stream.fps:g} fps ({stream.duration:.2f} s, "
              f"{len(phones)} phones read as {alphabet})", file=sys.stderr)
    return 0


def export(args: argparse.Namespace) -> int:
    """fapplayer export STREAM -o OUT.glb | export --face-only -o OUT.glb."""
    from ..export import export_animation, export_face
    from ..export.animation import audio_copy
    from ..files import check_outputs

    if args.face_only == (args.stream is not None):
        raise FapplayerError("give a STREAM to export, or --face-only for the rigged face alone (not both)")
    if args.face_only and (args.audio or args.blender):
        raise FapplayerError("--audio and --blender need a STREAM (--face-only writes no animation)")
    if os.path.splitext(args.output)[1].lower() != ".glb":
        raise FapplayerError(f"bad output {args.output!r}: expected a .glb file (binary glTF 2.0)")
    check_outputs({"-o": args.output, "the audio copy": audio_copy(args.output, args.audio) if args.audio else None},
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
        own = f" ({result.residual} of them the stream's residual targets)" if result.residual else ""
        print(f"wrote {result.output}: {what}{result.targets} morph targets{own}, {result.bytes / 1e6:.2f} MB{beside}",
              file=sys.stderr)
    return 0


def view(args: argparse.Namespace) -> int:
    """fapplayer view [STREAM] [--html OUT.html]: the head in the browser."""
    import signal

    from ..files import check_outputs

    inputs = {"STREAM": args.stream, "--audio": args.audio, **face_inputs(args.face, args.fdp)}
    if args.html:
        from ..web.page import write_page

        check_outputs({"--html": args.html}, inputs)
        out, warnings = write_page(args.html, args.stream, face=face_from_args(args.face, args.fdp), audio=args.audio)
        for message in warnings:
            print(f"warning: {message}", file=sys.stderr)
        print(f"wrote {out}: open it in a browser (it needs no server)", file=sys.stderr)
        return 0
    from ..output.video import audio_duration
    from ..stream import read_fap
    from ..web.server import Viewer, ViewServer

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


def demo(args: argparse.Namespace) -> int:
    """fapplayer demo --out renders: what `make demo` runs."""
    from ..play.reel import render_demo

    render_demo(args.out, args.backend, args.quiet)
    return 0
