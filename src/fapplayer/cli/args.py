"""What the command line's arguments mean: the face options, expressions, batch items from manifests."""
from __future__ import annotations

import argparse

from ..errors import FapplayerError
from ..options import BACKEND_NAMES, COLOR_NAMES, VIEWS, parse_color, parse_size


def add_face_arguments(parser) -> None:
    """--face MESH and --fdp FDP, which every command that poses a face takes."""
    parser.add_argument("--face", metavar="MESH", help="face mesh (VRML, OBJ, PLY, GLB); default the built-in head")
    parser.add_argument("--fdp", metavar="FDP", help="feature points of --face (Xface .fdp or JSON)")


def add_render_arguments(parser, default_size: str) -> None:
    """The face and picture options `fapplayer play` and `sheet` share."""
    add_face_arguments(parser)
    parser.add_argument("--size", default=default_size, metavar="WxH", help=f"picture size (default {default_size})")
    parser.add_argument("--view", choices=tuple(VIEWS), default="front")
    parser.add_argument("--background", default="studio", metavar="COLOUR",
                        help="#rrggbb, R,G,B (0-255) or a name: " + ", ".join(COLOR_NAMES) + " (default studio)")
    parser.add_argument("--backend", choices=BACKEND_NAMES, help="offscreen GL (default $FAPPLAYER_BACKEND or egl)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary line")


def port_number(text: str) -> int:
    """An argparse type: a TCP port, 0 (a free one) to 65535."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 0-65535 (0: a free one), found {text!r}")
    return port


def check_face_args(mesh: str | None, fdp: str | None) -> None:
    """--fdp describes the feature points of --face: alone it is an error."""
    if fdp and not mesh:
        raise FapplayerError("--fdp needs --face MESH")


def face_from_args(mesh: str | None, fdp: str | None):
    """The face of --face MESH (+ --fdp FDP), or the default head."""
    from ..heads import default_face
    from ..face.io import load_face

    check_face_args(mesh, fdp)
    return default_face() if mesh is None else load_face(mesh, fdp)


def face_inputs(mesh: str | None, fdp: str | None) -> dict[str, str | None]:
    """The files --face MESH (+ --fdp FDP, or the FDP found beside the mesh) reads, for check_outputs
    before the face is loaded (FaceModel.input_files has the rest: its MTL, textures, buffers)."""
    from ..face.io.load import fdp_beside

    beside = fdp_beside(mesh) if mesh is not None and fdp is None else None
    return {"--face": mesh, "--fdp": fdp if fdp is not None else beside}


def parse_expression(text: str) -> tuple[int, float]:
    """"joy:0.6" (an MPEG-4 expression name or number, an intensity 0..1) -> (1, 0.6)."""
    from ..mpeg4 import EXPRESSIONS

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


class ItemOptionParser(argparse.ArgumentParser):
    """Parses the options of one manifest row; a mistake is an error of that row, not an exit."""

    def error(self, message: str):
        raise FapplayerError(message)


def item_option_parser(args: argparse.Namespace) -> argparse.ArgumentParser:
    """The options a manifest row may give, defaulting to the batch's own."""
    p = ItemOptionParser(prog="options", add_help=False)
    p.add_argument("--face", default=args.face)
    p.add_argument("--fdp", default=args.fdp)
    p.add_argument("--size", default=args.size)
    p.add_argument("--view", choices=tuple(VIEWS), default=args.view)
    p.add_argument("--background", default=args.background)
    p.add_argument("--fps", type=float, default=args.fps)
    return p


def batch_settings(ns: argparse.Namespace) -> dict:
    """Typed item settings from parsed options."""
    from pathlib import Path

    check_face_args(ns.face, ns.fdp)
    return dict(face=Path(ns.face) if ns.face else None, fdp=Path(ns.fdp) if ns.fdp else None,
                size=parse_size(ns.size), view=ns.view, background=parse_color(ns.background),
                fps=ns.fps)


def batch_items(args: argparse.Namespace) -> list:
    """The items of `fapplayer batch INPUTS... -o OUTDIR` (manifests and streams, in the order given)."""
    from pathlib import Path

    from .. import batch

    outdir = Path(args.output)
    options = item_option_parser(args)
    own = item_option_parser(argparse.Namespace(**{**vars(args), "face": None, "fdp": None}))
    defaults = batch_settings(options.parse_args([]))
    items = []
    for text in args.inputs:
        if batch.is_manifest(text):
            for row in batch.read_manifest(text):
                try:
                    settings = batch_settings(options.parse_args(row.options))
                except FapplayerError as exc:
                    raise FapplayerError(f"options: {exc.reason}", text, row.line) from None
                given = own.parse_args(row.options)  # what the row itself says, without the batch's defaults
                for key in ("face", "fdp"):  # a row's relative paths are the manifest's, in its options too
                    value = getattr(given, key)
                    if value is not None and not Path(value).is_absolute():
                        settings[key] = Path(text).parent / value
                items.append(batch.item_from_row(row, outdir, Path(text), **settings))
            continue
        for stream, name in batch.find_streams([text]):
            items.append(batch.BatchItem(stream, outdir / name, batch.audio_beside(stream), **defaults))
    return items


def read_text_argument(text: str) -> str:
    """The text to say: the argument, or standard input for "-" (UTF-8, or UTF-16 with its BOM); bad bytes are one error."""
    import sys

    from ..errors import MAX_INPUT_BYTES, SpeechError

    where = "the text"
    if text == "-":
        data = sys.stdin.buffer.read(MAX_INPUT_BYTES + 1)
        if len(data) > MAX_INPUT_BYTES:
            raise SpeechError(f"too long for a text to say: over {MAX_INPUT_BYTES // 2 ** 20} MiB", "<stdin>")
        where = "standard input"
        encoding = "utf-16" if data.startswith((b"\xff\xfe", b"\xfe\xff")) else "utf-8-sig"
        try:
            return data.decode(encoding)
        except UnicodeDecodeError as exc:
            line = data.count(b"\n", 0, exc.start) + 1
            raise SpeechError(f"expected UTF-8 text (or UTF-16 with a byte-order mark), found byte "
                              f"0x{data[exc.start]:02x} at byte {exc.start + 1}", "<stdin>", line) from None
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:  # bytes that were not UTF-8 reach argv as lone surrogates
        raise SpeechError(f"{where} is not UTF-8: character {exc.start + 1} of it cannot be read") from None
    return text
