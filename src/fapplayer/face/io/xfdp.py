"""Xface (XfaceEd) FDP files: XML `<xfdp>` with FAPU, placement and per-point vertex indices.

    <fapu ES0="35.3" IRISD0="5.66" ENS0="25.6" MNS0="13.9" MW0="24.9" />   neutral distances
    <translation x="0" y="0" z="-2500" />   where Xface's viewer puts the head (not applied)
    <fdp name="2.2" index="18" affects="song_head-FACES">   vertex 18 of that mesh
        <indices>...</indices> <influence weight="0.1" fap="16" type="..."/>   Xface's own
    </fdp>                                    deformation zone (fap is zero-based), kept only
"""
from __future__ import annotations

from pathlib import Path
from xml.parsers import expat

import numpy as np

from ...errors import FaceFormatError, read_input
from .fdp import FdpEntry, FdpSpec, fapu_from_distances


#: An Xface FDP names a few hundred vertices.
MAX_FDP_BYTES = 64 << 20


def read_xfdp(path: str | Path) -> FdpSpec:
    """Read an Xface .fdp file (errors name the file and line)."""
    path = Path(path)
    data = read_input(path, FaceFormatError, "an FDP file", limit=MAX_FDP_BYTES)
    spec = FdpSpec(path=path, entries=[])
    parser = expat.ParserCreate()
    stack: list[str] = []
    current: list[FdpEntry] = []
    text: list[str] = []

    def line() -> int:
        return parser.CurrentLineNumber

    def number(attrs, key, element, kind=float):
        if key not in attrs:
            raise FaceFormatError(f"<{element}> has no {key} attribute", path, line())
        try:
            return kind(attrs[key])
        except ValueError:
            raise FaceFormatError(f"<{element}> {key}={attrs[key]!r} is not a number", path, line()) from None

    def start(tag, attrs):
        if not stack and tag != "xfdp":
            raise FaceFormatError(f"expected an Xface <xfdp> document, found <{tag}>", path, line())
        stack.append(tag)
        text.clear()
        if tag == "fapu":
            spec.fapu = fapu_from_distances(attrs, path=f"{path}:{line()}", item="<fapu>")
        elif tag == "translation" and "head" in stack:
            spec.placement["translation"] = np.array([number(attrs, k, tag) for k in ("x", "y", "z")])
        elif tag == "rotation" and "head" in stack:
            keys = ("axis_x", "axis_y", "axis_z", "axis_angle")
            spec.placement["rotation"] = np.array([number(attrs, k, tag) for k in keys])
        elif tag == "mesh" and "source" in stack and spec.mesh is None:
            spec.mesh = attrs.get("file")
        elif tag == "fdp":
            for key in ("name", "index", "affects"):
                if key not in attrs:
                    raise FaceFormatError(f"<fdp> has no {key} attribute", path, line())
            current.append(FdpEntry(
                name=attrs["name"].strip(), part=attrs["affects"].strip(),
                vertex=number(attrs, "index", "fdp", int), where=f"line {line()}",
            ))
        elif tag == "influence" and current:
            current[-1].influences.append(
                (number(attrs, "fap", tag, int) + 1, number(attrs, "weight", tag), attrs.get("type", ""))
            )

    def end(tag):
        stack.pop()
        if tag == "indices" and current:
            try:
                current[-1].zone = np.array(" ".join(text).split(), dtype=np.int64)
            except ValueError:
                raise FaceFormatError("<indices> must hold vertex numbers", path, line()) from None
        elif tag == "fdp":
            spec.entries.append(current.pop())
        text.clear()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = text.append
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise FaceFormatError(f"not well-formed XML ({expat.errors.messages[exc.code]})", path, exc.lineno) from None
    if not spec.entries:
        raise FaceFormatError("no <fdp> feature points in the file", path)
    return spec
