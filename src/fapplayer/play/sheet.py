"""Picture sheets: cells (expressions, visemes, a FAP sweep, frames of a stream) posed, rendered
with one renderer and laid out in a labelled grid (labels drawn with Pillow)."""
from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..animate import Animator
from ..errors import FapplayerError
from ..heads import default_face
from ..mpeg4 import EXPRESSIONS, FULL, N_FAPS, VISEMES, fap_info
from ..options import DEFAULT_BACKGROUND
from ..render import Renderer
from ..stream import as_stream
from ..files import check_outputs
from ..images import save_png

MAX_CELLS = 400  # pictures on one sheet: a readable page, a bounded render
MAX_SIDE = 16384  # pixels per side of the sheet (about 0.8 GB of RGB at the most)
PAD = 8  # pixels between cells and around the sheet
LABEL_SIZE = 15  # font size of the cell labels
TITLE_SIZE = 20


def _font(size: int) -> ImageFont.ImageFont:
    """Pillow's bundled font at `size` (a scalable one when Pillow has FreeType)."""
    return ImageFont.load_default(size=size)


def _text_height(font, text: str = "Ag") -> int:
    box = font.getbbox(text)
    return int(box[3] - box[1])


def _fit(draw: ImageDraw.ImageDraw, text: str, font, width: int) -> str:
    """`text`, shortened with an ellipsis to fit `width` pixels."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…"


def _columns(n: int, w: int, h: int) -> int:
    """Cells per row: near a 4:3 sheet, preferring rows without gaps (4 cells: 4 or 2, not 3+1)."""
    target = max(1, math.ceil(math.sqrt(n * h / w * 4 / 3)))
    options = [c for c in (target - 1, target, target + 1) if 1 <= c <= n] or [min(target, n)]
    return min(options, key=lambda c: (math.ceil(n / c) * c - n, abs(c - target), -c))


def make_sheet(
    images: Sequence[np.ndarray],
    labels: Sequence[str],
    *,
    columns: int | None = None,
    title: str | None = None,
    background: tuple[int, int, int] = (255, 255, 255),
    ink: tuple[int, int, int] = (30, 30, 30),
) -> np.ndarray:
    """A grid of equal-sized (h, w, 3) uint8 images, each labelled below; (H, W, 3) uint8."""
    if not images:
        raise ValueError("a sheet needs at least one image")
    if len(labels) != len(images):
        raise ValueError(f"{len(images)} images but {len(labels)} labels")
    h, w = images[0].shape[:2]
    if any(im.shape[:2] != (h, w) for im in images):
        raise ValueError("all images of a sheet must have the same size")
    n = len(images)
    columns = layout(n, columns, (w, h))
    rows = math.ceil(n / columns)
    label_font, title_font = _font(LABEL_SIZE), _font(TITLE_SIZE)
    label_h = _text_height(label_font) + 8
    title_h = _text_height(title_font) + 2 * PAD if title else 0
    sheet = Image.new("RGB", (PAD + columns * (w + PAD), title_h + PAD + rows * (h + label_h + PAD)), background)
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((PAD, PAD), _fit(draw, title, title_font, sheet.width - 2 * PAD), font=title_font, fill=ink)
    for k, (image, label) in enumerate(zip(images, labels)):
        r, c = divmod(k, columns)
        x = PAD + c * (w + PAD)
        y = title_h + PAD + r * (h + label_h + PAD)
        sheet.paste(Image.fromarray(np.ascontiguousarray(image[..., :3])), (x, y))
        text = _fit(draw, label, label_font, w)
        tx = x + (w - draw.textlength(text, font=label_font)) / 2
        draw.text((tx, y + h + 3), text, font=label_font, fill=ink)
    return np.asarray(sheet)


def layout(n: int, columns: int | None, size: tuple[int, int]) -> int:
    """Cells per row for `n` cells of `size` (w, h): `columns` (at most n) or a 4:3 choice; refuses
    what no sheet should be (no columns, too many cells, too many pixels)."""
    if columns is not None and columns < 1:
        raise FapplayerError(f"--columns must be at least 1, found {columns}")
    if n < 1:
        raise FapplayerError("a sheet needs at least one picture")
    if n > MAX_CELLS:
        raise FapplayerError(f"a sheet holds at most {MAX_CELLS} pictures, {n} asked for")
    w, h = size
    columns = min(columns, n) if columns is not None else _columns(n, w, h)
    rows = math.ceil(n / columns)
    width, height = PAD + columns * (w + PAD), rows * (h + 4 * PAD)
    if max(width, height) > MAX_SIDE:
        raise FapplayerError(f"the sheet would be about {width}x{height} pixels, beyond {MAX_SIDE} a side: "
                             "use fewer cells, fewer --columns or a smaller --size")
    return columns


@dataclass
class SheetCell:
    """One picture of a sheet: a label and the FAP values (68,) and FAP 1/2 fields to pose."""

    label: str
    values: np.ndarray
    highlevel: Mapping[str, int] | None = None


def expression_cells() -> list[SheetCell]:
    """Neutral and the six MPEG-4 expressions at full intensity (FAP 2)."""
    return [
        SheetCell(e.name, np.zeros(N_FAPS), {"expression_select1": e.number, "expression_intensity1": FULL})
        for e in EXPRESSIONS
    ]


def viseme_cells() -> list[SheetCell]:
    """The 15 MPEG-4 visemes at full blend (FAP 1)."""
    cells = []
    for v in VISEMES:
        label = f"{v.number} {v.name}" + (f" ({'/'.join(v.phonemes)})" if v.phonemes else "")
        cells.append(SheetCell(label, np.zeros(N_FAPS), {"viseme_select1": v.number, "viseme_select2": v.number, "viseme_blend": FULL}))
    return cells


def sweep_cells(fap: int, values: Sequence[float]) -> list[SheetCell]:
    """One low-level FAP at each of `values` (its own units), every other FAP at 0."""
    try:
        info = fap_info(fap)
    except KeyError as exc:
        raise FapplayerError(f"bad --fap {fap}: {exc.args[0]}") from None
    if info.kind == "highlevel":
        raise FapplayerError(f"FAP {info.number} ({info.name}) is high level: sweep a low-level FAP (3-68)")
    cells = []
    for value in values:
        v = np.zeros(N_FAPS)
        v[info.number - 1] = value
        cells.append(SheetCell(f"{info.name} = {value:g}", v))
    return cells


@dataclass
class StreamFrames:
    """Frames picked from a stream for a sheet (posed through `Animator.frames`, so with its fills)."""

    stream: object
    picks: np.ndarray  # frame indices, increasing

    @property
    def labels(self) -> list[str]:
        """"frame N (t s)" per pick."""
        times = self.stream.frame_times()
        return [f"frame {int(self.stream.frame_numbers[f])} ({times[f]:.2f} s)" for f in self.picks]


def stream_cells(stream, n_frames: int) -> StreamFrames:
    """`n_frames` frames sampled evenly over a stream (path or FapStream)."""
    stream = as_stream(stream)
    if n_frames < 1:
        raise FapplayerError(f"--frames must be at least 1, got {n_frames}")
    if stream.n_frames == 0:
        raise FapplayerError("the stream has no frames", getattr(stream, "source", None))
    picks = np.unique(np.linspace(0, stream.n_frames - 1, min(n_frames, stream.n_frames)).round().astype(int))
    return StreamFrames(stream, picks)


def _poses(animator, cells):
    """The poses of sheet cells, or of the picked frames of a stream."""
    if isinstance(cells, StreamFrames):
        yield from animator.frames(cells.stream, only=cells.picks)
        return
    for cell in cells:
        yield animator.pose(cell.values, cell.highlevel)


def render_cells(
    cells: Sequence[SheetCell] | StreamFrames,
    *,
    face=None,
    size: tuple[int, int] = (200, 240),
    view: str = "front",
    background: tuple[float, float, float] = DEFAULT_BACKGROUND,
    backend: str | None = None,
) -> tuple[list[np.ndarray], list[str]]:
    """Render each cell's pose with one renderer; returns the images and the animator's warnings."""
    face = face if face is not None else default_face()
    animator = Animator(face)
    images = []
    with Renderer(face, size, view=view, background=background, backend=backend) as renderer:
        for pose in _poses(animator, cells):
            images.append(renderer.render(pose.parts))
    return images, list(face.warnings) + list(animator.warnings)


def render_sheet(cells: Sequence[SheetCell] | StreamFrames, output: str | os.PathLike, *, title: str | None = None,
                 columns: int | None = None, **render_options) -> tuple[Path, list[str]]:
    """Render cells into a labelled grid PNG at `output`; returns its path and the warnings."""
    if Path(output).suffix.lower() != ".png":
        raise FapplayerError("a sheet is written as .png", output)
    face = render_options.get("face")
    check_outputs({"the sheet": output}, face.input_files() if face is not None else {})
    layout(len(cells.picks) if isinstance(cells, StreamFrames) else len(cells), columns,
           render_options.get("size", (200, 240)))  # before rendering: a bad layout fails fast
    images, warnings = render_cells(cells, **render_options)
    bg = tuple(int(round(c * 255)) for c in render_options.get("background", DEFAULT_BACKGROUND))
    labels = cells.labels if isinstance(cells, StreamFrames) else [c.label for c in cells]
    sheet = make_sheet(images, labels, columns=columns, title=title, background=bg)
    return save_png(sheet, output), warnings


def mouth_box(face, size: tuple[int, int], view: str = "front") -> tuple[slice, slice]:
    """Rows and columns of a (width, height) picture of `face` that show its mouth, where the
    renderer's camera sees the lip corners and the outer lip midpoints (2.4, 2.5, 8.1, 8.2)."""
    from ..render.camera import frame_points, project
    from ..render.renderer import framing_points

    width, height = size
    lips = [face.feature_points[p].position for p in ("2.4", "2.5", "8.1", "8.2") if p in face.feature_points]
    if len(lips) < 2:
        raise FapplayerError("the face has no lip feature points (2.4, 2.5, 8.1, 8.2) to find its mouth", face.name)
    pose, _ = frame_points(framing_points(face), view, width / height)
    pixels = project(np.array(lips, float), pose, size)
    (left, top), (right, bottom) = pixels.min(axis=0), pixels.max(axis=0)
    half = int(0.8 * (right - left))  # the box is 1.6 mouth widths wide and 1.25 x 0.8 high
    col, row = int((left + right) / 2), int((top + bottom) / 2)
    top, left = min(max(row - int(0.45 * half), 0), height - half), min(max(col - half, 0), width - 2 * half)
    return slice(top, top + half + half // 4), slice(left, left + 2 * half)


def render_mouth_sheet(cells: Sequence[SheetCell], output: str | os.PathLike, *, face=None, title: str | None = None,
                       size: tuple[int, int] = (640, 768), backend: str | None = None) -> tuple[Path, list[str]]:
    """Render cells (front view) and lay out close-ups of the mouth in one row at `output` (.png)."""
    if Path(output).suffix.lower() != ".png":
        raise FapplayerError("a sheet is written as .png", output)
    face = face if face is not None else default_face()
    images, warnings = render_cells(cells, face=face, size=size, backend=backend)
    rows, cols = mouth_box(face, size)
    bg = tuple(int(round(c * 255)) for c in DEFAULT_BACKGROUND)
    strip = make_sheet([np.ascontiguousarray(im[rows, cols]) for im in images], [c.label for c in cells],
                       columns=len(cells), title=title, background=bg)
    return save_png(strip, output), warnings
