"""VRML97 syntax for the subset face models are written in: tokens, the node table, the parser.

`Parser(text, path).parse()` gives the scene's root `Node`s, each typed by the node table
(`NODES`); anything outside the subset is a FaceFormatError naming the file, the line and what
was found. vrml.py turns the nodes into parts.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import FaceFormatError

_TOKEN = re.compile(
    r"""(?P<skip>(?:[\s,]+|\#[^\n\r]*)+)
      | (?P<string>"(?:[^"\\]|\\.)*")
      | (?P<punct>[{}\[\]])
      | (?P<word>[^\s,{}\[\]"\#]+)""",
    re.VERBOSE,
)
_COMMENT = re.compile(r"#[^\n\r]*")

# Field types of the supported nodes (VRML97 spec names).
NODES: dict[str, dict[str, str]] = {
    "Transform": {
        "children": "MFNode", "translation": "SFVec3f", "rotation": "SFRotation", "scale": "SFVec3f",
        "scaleOrientation": "SFRotation", "center": "SFVec3f", "bboxCenter": "SFVec3f", "bboxSize": "SFVec3f",
    },
    "Group": {"children": "MFNode", "bboxCenter": "SFVec3f", "bboxSize": "SFVec3f"},
    "Shape": {"appearance": "SFNode", "geometry": "SFNode"},
    "Appearance": {"material": "SFNode", "texture": "SFNode"},
    "Material": {
        "diffuseColor": "SFColor", "ambientIntensity": "SFFloat", "specularColor": "SFColor",
        "emissiveColor": "SFColor", "shininess": "SFFloat", "transparency": "SFFloat",
    },
    "ImageTexture": {"url": "MFString", "repeatS": "SFBool", "repeatT": "SFBool"},
    "IndexedFaceSet": {
        "coord": "SFNode", "coordIndex": "MFInt32", "texCoord": "SFNode", "texCoordIndex": "MFInt32",
        "normal": "SFNode", "normalIndex": "MFInt32", "normalPerVertex": "SFBool", "ccw": "SFBool",
        "solid": "SFBool", "convex": "SFBool", "creaseAngle": "SFFloat",
    },
    "Coordinate": {"point": "MFVec3f"},
    "TextureCoordinate": {"point": "MFVec2f"},
    "Normal": {"vector": "MFVec3f"},
}
# Nodes that hold no geometry: skipped whole.
_SKIPPED = {"Viewpoint", "NavigationInfo", "WorldInfo", "Background", "Fog", "DirectionalLight", "PointLight", "SpotLight"}
# Which node types a node-valued field may hold.
_ALLOWED_CHILD = {
    "children": {"Transform", "Group", "Shape"} | _SKIPPED,
    "appearance": {"Appearance"},
    "geometry": {"IndexedFaceSet"},
    "material": {"Material"},
    "texture": {"ImageTexture"},
    "coord": {"Coordinate"},
    "texCoord": {"TextureCoordinate"},
    "normal": {"Normal"},
}
_ARITY = {"SFVec3f": 3, "SFColor": 3, "SFRotation": 4, "MFVec3f": 3, "MFVec2f": 2, "MFInt32": 1}
# Nodes nested deeper than this are refused: a hostile file must not exhaust the stack (face
# models nest a few levels).
MAX_DEPTH = 100


@dataclass
class Node:
    type: str
    line: int
    name: str | None = None  # its DEF name
    fields: dict[str, object] = field(default_factory=dict)
    field_lines: dict[str, int] = field(default_factory=dict)


class Parser:
    """Recursive descent over the token stream, typed by the node table above."""

    def __init__(self, text: str, path: Path):
        self.text = text
        self.path = path
        self.pos = 0
        self.defs: dict[str, Node] = {}
        self.open: list[Node] = []  # the nodes being read, outermost first

    # -- tokens ---------------------------------------------------------------------------
    def line_at(self, pos: int) -> int:
        return self.text.count("\n", 0, pos) + 1

    def error(self, reason: str, pos: int | None = None) -> FaceFormatError:
        return FaceFormatError(reason, self.path, self.line_at(self.pos if pos is None else pos))

    def _skip(self) -> None:
        m = _TOKEN.match(self.text, self.pos)
        if m and m.lastgroup == "skip":
            self.pos = m.end()

    def peek(self) -> tuple[str, str, int] | None:
        """(kind, text, start) of the next token without consuming it; None at the end."""
        self._skip()
        m = _TOKEN.match(self.text, self.pos)
        if m is None:
            return None
        return m.lastgroup, m.group(), m.start()

    def next(self, what: str) -> tuple[str, str, int]:
        tok = self.peek()
        if tok is None:
            raise self.error(f"expected {what}, found the end of the file")
        self.pos = tok[2] + len(tok[1])
        return tok

    def expect(self, value: str, what: str | None = None) -> None:
        kind, text, start = self.next(what or repr(value))
        if text != value:
            raise self.error(f"expected {what or repr(value)}, found {text!r}", start)

    # -- nodes ----------------------------------------------------------------------------
    def scene(self) -> list[Node]:
        nodes = []
        while self.peek() is not None:
            nodes.append(self.node("children"))
        return nodes

    def node(self, field_name: str) -> Node:
        kind, text, start = self.next("a node")
        name = None
        if text == "USE":
            _, ref, rstart = self.next("a name after USE")
            if ref not in self.defs:
                raise self.error(f"USE {ref}: no node was DEFined with that name before", rstart)
            node = self.defs[ref]
            if any(n is node for n in self.open):
                raise self.error(f"USE {ref} inside the node {ref} itself (a cycle: the scene would never end)", rstart)
            self._check_allowed(field_name, node.type, rstart)
            return node
        if text == "DEF":
            _, name, _ = self.next("a name after DEF")
            kind, text, start = self.next("a node type after DEF " + name)
        if kind != "word":
            raise self.error(f"expected a node type, found {text!r}", start)
        if text in ("PROTO", "EXTERNPROTO", "ROUTE", "Script", "Inline"):
            raise self.error(f"{text} is not supported (this reader takes plain IndexedFaceSet scenes)", start)
        if text not in NODES and text not in _SKIPPED:
            raise self.error(f"node type {text} is not supported (supported: {', '.join(sorted(NODES))})", start)
        self._check_allowed(field_name, text, start)
        node = Node(text, self.line_at(start), name)
        if name is not None:
            self.defs[name] = node
        self.expect("{", f"'{{' after {text}")
        if text in _SKIPPED:
            self._skip_body(start)
            return node
        if len(self.open) >= MAX_DEPTH:
            raise self.error(f"nodes nested more than {MAX_DEPTH} deep (a face model needs a few levels)", start)
        schema = NODES[text]
        self.open.append(node)
        while True:
            kind, ftext, fstart = self.next(f"a field of {text} or '}}'")
            if ftext == "}":
                self.open.pop()
                return node
            if ftext not in schema:
                raise self.error(
                    f"field {ftext!r} of {text} is not supported (supported: {', '.join(schema)})", fstart
                )
            node.field_lines[ftext] = self.line_at(fstart)
            node.fields[ftext] = self.value(schema[ftext], ftext, text)

    def _check_allowed(self, field_name: str, node_type: str, pos: int) -> None:
        allowed = _ALLOWED_CHILD[field_name]
        if node_type not in allowed:
            raise self.error(
                f"{node_type} is not supported as {field_name} (expected {' or '.join(sorted(allowed))})", pos
            )

    def _skip_body(self, start: int) -> None:
        depth = 1
        while depth:
            _, text, _ = self.next("'}' closing the node that starts on line %d" % self.line_at(start))
            if text in ("{", "["):
                depth += 1
            elif text in ("}", "]"):
                depth -= 1

    # -- values ---------------------------------------------------------------------------
    def value(self, ftype: str, fname: str, owner: str):
        if ftype == "SFNode":
            tok = self.peek()
            if tok is not None and tok[1] == "NULL":
                self.next("NULL")
                return None
            return self.node(fname)
        if ftype == "MFNode":
            tok = self.peek()
            if tok is not None and tok[1] == "[":
                self.next("[")
                nodes = []
                while True:
                    tok = self.peek()
                    if tok is not None and tok[1] == "]":
                        self.next("]")
                        return nodes
                    nodes.append(self.node(fname))
            return [self.node(fname)]
        if ftype == "SFBool":
            _, text, start = self.next(f"TRUE or FALSE for {owner}.{fname}")
            if text not in ("TRUE", "FALSE"):
                raise self.error(f"{owner}.{fname}: expected TRUE or FALSE, found {text!r}", start)
            return text == "TRUE"
        if ftype == "MFString":
            tok = self.peek()
            if tok is not None and tok[1] == "[":
                self.next("[")
                strings = []
                while True:
                    kind, text, start = self.next(f"a string or ']' in {owner}.{fname}")
                    if text == "]":
                        return strings
                    strings.append(self._string(kind, text, start, owner, fname))
            kind, text, start = self.next(f"a string for {owner}.{fname}")
            return [self._string(kind, text, start, owner, fname)]
        if ftype.startswith("MF"):
            return self._numbers_list(ftype, fname, owner)
        count = _ARITY.get(ftype, 1)
        values = []
        for _ in range(count):
            _, text, start = self.next(f"a number for {owner}.{fname}")
            try:
                values.append(float(text))
            except ValueError:
                raise self.error(f"{owner}.{fname}: expected {count} number(s), found {text!r}", start) from None
            if not np.isfinite(values[-1]):
                raise self.error(f"{owner}.{fname}: expected finite numbers, found {text!r}", start)
        return values[0] if count == 1 else np.array(values)

    def _string(self, kind: str, text: str, start: int, owner: str, fname: str) -> str:
        if kind != "string":
            raise self.error(f"{owner}.{fname}: expected a quoted string, found {text!r}", start)
        return re.sub(r"\\(.)", r"\1", text[1:-1])

    def _numbers_list(self, ftype: str, fname: str, owner: str) -> np.ndarray:
        """An MF numeric field read in one numpy call (the big arrays of a face model)."""
        arity = _ARITY[ftype]
        dtype = np.int64 if ftype == "MFInt32" else np.float64
        tok = self.peek()
        if tok is None or tok[1] != "[":  # a single value without brackets
            start = self.pos
            words = [self.next(f"a number for {owner}.{fname}")[1] for _ in range(arity)]
            body, body_start = " ".join(words), start
        else:
            self.next("[")
            body_start = self.pos
            end = self.text.find("]", body_start)
            if end < 0:
                raise self.error(f"{owner}.{fname}: '[' is never closed", tok[2])
            body = self.text[body_start:end]
            self.pos = end + 1
            if "#" in body:
                body = _COMMENT.sub(" ", body)
        words = body.replace(",", " ").split()
        try:
            values = np.array(words, dtype=np.float64)
        except ValueError:
            bad = next(w for w in words if not is_number(w))
            where = self.text.find(bad, body_start)
            raise self.error(f"{owner}.{fname}: expected numbers, found {bad!r}", where) from None
        if not np.isfinite(values).all() and (owner, fname) != ("Normal", "vector"):  # normals are ignored
            bad = words[int(np.argmin(np.isfinite(values)))]
            where = self.text.find(bad, body_start)
            raise self.error(f"{owner}.{fname}: expected finite numbers, found {bad!r}", where)
        if dtype is np.int64:
            if not np.all(values == np.round(values)):
                raise self.error(f"{owner}.{fname}: expected integers, found a fraction", body_start)
            if len(values) and np.abs(values).max() >= 2 ** 31:
                bad = words[int(np.argmax(np.abs(values)))]
                raise self.error(f"{owner}.{fname}: expected 32-bit integers, found {bad!r}",
                                 self.text.find(bad, body_start))
            values = values.astype(np.int64)
        if len(values) % arity:
            raise self.error(
                f"{owner}.{fname}: expected a multiple of {arity} numbers, found {len(values)}", body_start
            )
        return values.reshape(-1, arity) if arity > 1 else values


def is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


#: The most a gzipped VRML file may unpack to: far above any face, far below a gzip bomb.
