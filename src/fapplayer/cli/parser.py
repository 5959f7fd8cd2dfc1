"""The argument parser of every sub-command (it imports no numpy, numba or OpenGL)."""
from __future__ import annotations

import argparse
import re
import sys

from ..options import BACKEND_NAMES
from . import commands
from .args import add_face_arguments, add_render_arguments, port_number

#: Each sub-command and its one-line help, in the order `fapplayer --help` lists them.
COMMANDS = {
    "info": "what is in a .fap stream, and what is wrong with it",
    "play": "render a .fap stream to video",
    "batch": "render many .fap streams on every core, or on a Dask cluster",
    "sheet": "a labelled picture grid of expressions, visemes, a FAP sweep or frames",
    "compare": "compare two images (PSNR, SSIM), exit 1 beyond tolerance",
    "fit": "personalise the generic head to measured feature points, or to photos",
    "say": "speak a text with eSpeak NG: a talking-head video with the speech muxed in",
    "visemes": "phoneme timings (MBROLA .pho, Praat TextGrid) -> a .fap stream",
    "export": "a .fap stream on a face as glTF 2.0 animation (.glb) for Blender or three.js",
    "view": "the head in your browser: orbit, a timeline, a stream with its sound, drop files",
    "demo": "render the built-in demonstration (what `make demo` runs)",
}


def _info_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stream")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--clamp", action="store_true", help="report values as clamped into the standard ranges")


def _play_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stream")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="OUT.mp4, OUT.gif or frames/%%05d.png")
    p.add_argument("--audio", metavar="WAV", help="sound track muxed as AAC (mp4 only)")
    add_render_arguments(p, default_size="640x480")
    p.add_argument("--fps", type=float, help="output frame rate (default: the stream's)")
    p.add_argument("--interpolate", action="store_true",
                   help="with --fps: FAP values linearly between the stream's frames (default: each frame held "
                        "until the next, showing only values the stream sent)")
    p.add_argument("--max-seconds", type=float, metavar="S",
                   help="longest video allowed (default: 10x the stream's frames at its frame rate, at least 60)")


def _batch_arguments(p: argparse.ArgumentParser) -> None:
    p.description = ("Render many streams: one video per stream in OUTDIR, and OUTDIR/batch.json with each "
                     "item's status. Rerunning skips the items whose videos are complete. Exit 1 when an item failed.")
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


def _sheet_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="OUT.png")
    p.add_argument("--set", choices=("expressions", "visemes"), default="expressions", help="what to show (default expressions)")
    p.add_argument("--fap", type=int, metavar="N", help="sweep low-level FAP N instead (see --values)")
    p.add_argument("--values", metavar="V,V,...", help="FAP values of the sweep (default 0,256,512,1024)")
    p.add_argument("--stream", metavar="S", help="show frames sampled from stream S instead (see --frames)")
    p.add_argument("--frames", type=int, default=8, metavar="N", help="frames sampled from --stream (default 8)")
    p.add_argument("--columns", type=int, metavar="N", help="cells per row")
    add_render_arguments(p, default_size="200x240")


def _compare_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("a", metavar="A.png")
    p.add_argument("b", metavar="B.png")
    p.add_argument("--diff", metavar="D.png", help="write a difference heat-map")
    p.add_argument("--tolerance", metavar="SPEC", help="lowest scores accepted, e.g. psnr=30,ssim=0.95,patch=0.5 (these are the defaults)")


def _fit_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("targets", nargs="?", help='JSON {"2.1": [x, y, z], ...} (or use --front [--side])')
    # checked by the command, after what to fit to: with nothing given, that is what to say first
    p.add_argument("-o", "--output", help="the fitted face: .glb, .gltf or .obj (+ .mtl, .png); required")
    p.add_argument("--fdp-out", help="its JSON FDP (default: beside the output as STEM.fdp.json)")
    p.add_argument("--face", help="the face to fit (default: the built-in head)")
    p.add_argument("--fdp", help="the FDP file of --face")
    p.add_argument("--front", help="front photo: its feature points are found (photos extra) and written to "
                                   "STEM.front.json")
    p.add_argument("--front-landmarks", help='JSON {"2.1": [u, v], ...}: pixels on the front photo, instead of '
                                             "finding them")
    p.add_argument("--side", help="side photo (a 90-degree profile on a plain background): its profile points "
                                  "are found and written to STEM.side.json")
    p.add_argument("--side-landmarks", help='JSON {"2.1": [u, v], ...}: pixels on the side photo, instead of '
                                            "finding them")
    p.add_argument("--no-identity", action="store_true",
                   help="fit the built-in head by DFFD alone, without its identity modes")
    p.add_argument("--head-outline", action="store_true",
                   help="the photos show the head's whole outline (short or no hair, a plain background): "
                        "fit it all round, not the face's profile alone")
    p.add_argument("--interactive", action="store_true",
                   help="open a page on 127.0.0.1 showing the photos' points, draggable, and the fitted head; "
                        "its Save writes the outputs and both point files")
    p.add_argument("--port", type=port_number, default=0, help="with --interactive: the port (default: a free one)")
    p.add_argument("--no-browser", action="store_true",
                   help="with --interactive: print the page's address without opening a browser")


def _say_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("text", help='what to say (- reads it from standard input)')
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="OUT.mp4, OUT.gif or frames/%%05d.png")
    p.add_argument("--voice", help="an eSpeak NG voice or language: en-us, en-gb, de, fr, cmn, yue... "
                   "(`espeak-ng --voices`; default cmn for Chinese characters, else en-us)")
    p.add_argument("--rate", type=int, default=175, metavar="WPM", help="words per minute, 80-450 (default 175)")
    p.add_argument("--expression", metavar="NAME:INTENSITY", help="an expression held under the speech (FAP 2), "
                   "e.g. joy:0.6")
    add_render_arguments(p, default_size="640x480")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate of the stream and the video (default 25)")
    p.add_argument("--fap", metavar="OUT.fap", help="keep the FAP stream")
    p.add_argument("--wav", metavar="OUT.wav", help="keep the speech audio")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="draw of the blinks, gaze and head motion "
                   "(default 0; the same N gives the same stream)")
    p.add_argument("--still", action="store_true", help="the mouth only: no blinks, gaze or head motion")


def _visemes_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("timings", help="a .pho or .TextGrid file")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fap")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate (default 25)")
    p.add_argument("--alphabet", choices=("sampa", "arpabet", "ipa", "espeak-en"),
                   help="how the phonemes are written (default: guessed from the labels)")
    p.add_argument("--tier", help="the TextGrid tier of phones (default: the one named phones, or the only one)")
    p.add_argument("--expression", metavar="NAME:INTENSITY", help="an expression held under the speech, e.g. joy:0.6")
    p.add_argument("--life", action="store_true", help="add blinks, gaze, head motion and brow raises")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="draw of --life's motions (default 0)")
    p.add_argument("--max-seconds", type=float, metavar="S",
                   help="longest stream allowed (default: 10x the phones, each counted at most 1 s, at least 60)")
    p.add_argument("--quiet", action="store_true", help="no summary line")


def _export_arguments(p: argparse.ArgumentParser) -> None:
    p.description = ("Write the face, its FAP morph targets, its jaw, neck, head and eye joints and the stream "
                     "as a glTF animation (docs/gltf.md).")
    p.add_argument("stream", nargs="?", help="the .fap stream (not with --face-only)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.glb")
    p.add_argument("--audio", metavar="WAV", help="the stream's sound: copied beside OUT.glb, named in its extras")
    add_face_arguments(p)
    p.add_argument("--blender", action="store_true",
                   help="morph targets split by sign with weights in 0..1 (Blender clamps negative shape-key weights)")
    p.add_argument("--face-only", action="store_true", help="the rigged face and its FAP morph basis, no animation")
    p.add_argument("--quiet", action="store_true", help="no summary line")


def _view_arguments(p: argparse.ArgumentParser) -> None:
    p.description = ("Serve a local page on 127.0.0.1 that plays the face (and STREAM with --audio) in three.js; "
                     "drop a .fap or a .wav on it. --html writes one file instead.")
    p.add_argument("stream", nargs="?", help="a .fap stream to play (or drop one on the page)")
    p.add_argument("--audio", metavar="WAV", help="the stream's sound (the page's clock)")
    add_face_arguments(p)
    p.add_argument("--html", metavar="OUT.html", help="write one self-contained page that opens from disk, and exit")
    p.add_argument("--port", type=port_number, default=0, help="the port on 127.0.0.1 (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="print the page's address without opening a browser")


def _demo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", "--out", dest="out", default="renders", metavar="FOLDER",
                   help="folder for demo.mp4 and expressions.png (default renders)")
    p.add_argument("--backend", choices=BACKEND_NAMES, help="offscreen GL (default $FAPPLAYER_BACKEND or egl)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


#: Each sub-command's arguments, added only for the command being run: building every
#: sub-command's options took a fifth of `fapplayer info`'s own time.
ARGUMENTS = {"info": _info_arguments, "play": _play_arguments, "batch": _batch_arguments, "sheet": _sheet_arguments,
             "compare": _compare_arguments, "fit": _fit_arguments, "say": _say_arguments,
             "visemes": _visemes_arguments, "export": _export_arguments, "view": _view_arguments,
             "demo": _demo_arguments}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of sub-command `command` (None: of all of them, as `fapplayer --help` lists them)."""
    parser = argparse.ArgumentParser(prog="fapplayer", description="Play and render MPEG-4 facial animation streams.")
    parser.add_argument("--version", action="version", version=f"fapplayer {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_line in COMMANDS.items():
        if command is None or command == name:  # each sub-parser costs a millisecond to make
            p = sub.add_parser(name, help=help_line)
            ARGUMENTS[name](p)
            p.set_defaults(func=getattr(commands, name))
    return parser


def version() -> str:
    """The package's version (fapplayer.__version__)."""
    # Read from the loaded package, not imported: the package's root stands above the command
    # line in the floor plan (layers.py), and is always loaded before fapplayer.cli.
    return str(getattr(sys.modules.get(__name__.partition(".")[0]), "__version__", "unknown"))


#: Options whose value is a list of numbers, which may start with a minus sign.
NUMBER_LISTS = ("--values",)
_NUMBERS = re.compile(r"-[0-9.][0-9.eE+-]*(,\s*-?[0-9.][0-9.eE+-]*)*")


def join_number_lists(argv: list[str]) -> list[str]:
    """`--values -1,0,1` as `--values=-1,0,1`: argparse takes a word starting with '-' for an option."""
    out = []
    k = 0
    while k < len(argv):
        word = argv[k]
        if word in NUMBER_LISTS and k + 1 < len(argv) and _NUMBERS.fullmatch(argv[k + 1]):
            out.append(f"{word}={argv[k + 1]}")
            k += 2
            continue
        out.append(word)
        k += 1
    return out


def command_of(argv: list[str]) -> str | None:
    """The sub-command `argv` names (its first word that is one), or None."""
    return next((word for word in argv if word in COMMANDS), None)
