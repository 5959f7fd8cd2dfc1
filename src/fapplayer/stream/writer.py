"""Writing MPEG-4 `.fap` streams in the standard form."""
from __future__ import annotations

from os import PathLike

import numpy as np

from ..files import write_text
from ..mpeg4.faps import N_FAPS
from .model import EXPRESSION_FIELDS, VISEME_FIELDS, FapStream
from .numbers import format_number, format_numbers


def write_fap(stream: FapStream, path: str | PathLike) -> None:
    """Write a stream in the standard form: 68 flags, FAP 1 as 4 fields, FAP 2 as 6, LF line ends."""
    write_text(path, format_fap(stream))


def format_fap(stream: FapStream) -> str:
    """The text `write_fap` writes."""
    mask = np.asarray(stream.mask, dtype=bool)
    values = np.asarray(stream.values, dtype=float)
    n = stream.n_frames
    if mask.shape != (n, N_FAPS) or values.shape != (n, N_FAPS):
        raise ValueError(f"mask and values must be ({n}, {N_FAPS})")
    version = str(stream.version)
    if len(version.split()) != 1 or version.strip() != version:
        raise ValueError(f"the version must be one token, not {version!r}")
    name = str(stream.name)
    if "\n" in name or "\r" in name or any(t.startswith("#") for t in name.split()) or name != name.strip():
        raise ValueError(f"the name {name!r} would not read back (line break, '#' comment, outer blanks)")
    sent = values[:, 2:][mask[:, 2:]]
    if not np.isfinite(sent).all():
        raise ValueError("values of sent FAPs must be finite")
    fields = []
    for fap, names in ((1, VISEME_FIELDS), (2, EXPRESSION_FIELDS)):
        block = np.stack([np.asarray(stream.highlevel[k], dtype=np.int64) for k in names], axis=1)
        fields.append(np.where(mask[:, fap - 1 : fap], block, 0))
    header = " ".join(t for t in (version, name, format_number(stream.fps), str(n)) if t)
    # Mask lines are built as bytes in one go: "0 1 ... 1\n".
    chars = np.full((n, 2 * N_FAPS), ord(" "), dtype=np.uint8)
    chars[:, 0::2] = mask.astype(np.uint8) + ord("0")
    chars[:, -1] = ord("\n")
    mask_lines = chars.tobytes().decode("ascii").split("\n")
    counts = mask[:, 2:].sum(axis=1)
    numbers = format_numbers(sent)
    ends = np.cumsum(counts).tolist()
    out = [header]
    begin = 0
    for k in range(n):
        line = [str(int(stream.frame_numbers[k]))]
        if mask[k, 0]:
            line.extend(map(str, fields[0][k].tolist()))
        if mask[k, 1]:
            line.extend(map(str, fields[1][k].tolist()))
        line.extend(numbers[begin : ends[k]])
        begin = ends[k]
        out.append(mask_lines[k])
        out.append(" ".join(line))
    return "\n".join(out) + "\n"
