"""The built-in heads, by name: ICT-FaceKit's (the default) and the symmetric test head.

`default_face()` is the one answer to "which face when none is given" (`play`, `sheet`, `fit`,
`demo`, `say`). Each head is built on first use (and the ICT head cached on disk), so importing
this package loads neither.
"""
from __future__ import annotations

from importlib import import_module

from ..face.model import FaceModel

#: Head name -> "module:function" that returns a new FaceModel of it.
HEADS = {"ict": "fapplayer.heads.ict.build:ict_head", "symmetric": "fapplayer.heads.symmetric.head:symmetric_head"}
DEFAULT_HEAD = "ict"


def head(name: str) -> FaceModel:
    """A new copy of the built-in head `name` (one of HEADS)."""
    if name not in HEADS:
        raise KeyError(f"no built-in head {name!r} (heads: {', '.join(HEADS)})")
    module, function = HEADS[name].split(":")
    return getattr(import_module(module), function)()


def default_face() -> FaceModel:
    """The face used when none is given: the ICT-FaceKit head."""
    return head(DEFAULT_HEAD)
