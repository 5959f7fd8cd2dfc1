"""The viewer's page: static/index.html with its import map, its configuration and viewer.js
(and the personalisation page, static/studio.html and studio.js, served only).

Two forms, one page:
- **served** (`fapplayer view`): modules load from the server's /static/, the scene and the
  audio from /scene.glb and /audio, and a dropped .fap goes to the server (POST /stream), which
  reads it with `fapplayer.read_fap`, so every dialect Python reads plays, with Python's values.
- **self-contained** (`fapplayer view --html out.html`): one file that opens from disk. A browser
  will not load ES modules from file:// URLs, so each module is a data: URL in the import map;
  their relative imports (three.module.js imports ./three.core.js) are rewritten to bare names
  the map resolves, since a data: URL has no base to resolve a relative name against. The scene
  and the audio are embedded (base64). Dropping a .wav works; a .fap needs the server.
"""
from __future__ import annotations

import base64
import json
import posixpath
import re
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..animate import Animator
    from ..export.linear import LinearRig
    from ..face import FaceModel
    from ..stream import FapStream

#: The vendored modules (paths under static/three/) and the bare names the viewer imports them by.
MODULES = {
    "build/three.module.js": "three",
    "build/three.core.js": None,
    "examples/jsm/loaders/GLTFLoader.js": "three/addons/loaders/GLTFLoader.js",
    "examples/jsm/controls/OrbitControls.js": "three/addons/controls/OrbitControls.js",
    "examples/jsm/utils/BufferGeometryUtils.js": "three/addons/utils/BufferGeometryUtils.js",
    "examples/jsm/utils/SkeletonUtils.js": "three/addons/utils/SkeletonUtils.js",
}
_RELATIVE_IMPORT = re.compile(r"""((?:\bfrom|\bimport)\s*\(?\s*)(['"])(\.{1,2}/[^'"]+)\2""")


def static_dir() -> Path:
    """The folder of the page, viewer.js and the vendored three.js."""
    return Path(str(resources.files("fapplayer.web") / "static"))


def bare_name(path: str) -> str:
    """The bare module name of a vendored file in the self-contained page."""
    return MODULES.get(path) or f"three-vendored/{path}"


def rewrite_imports(source: str, path: str) -> str:
    """`source` of vendored module `path` with its relative imports turned into bare names."""
    folder = posixpath.dirname(path)

    def bare(match: re.Match) -> str:
        target = posixpath.normpath(posixpath.join(folder, match.group(3)))
        if target not in MODULES:
            raise ValueError(f"{path} imports {match.group(3)}, which is not vendored (web/page.py MODULES)")
        return f"{match.group(1)}{match.group(2)}{bare_name(target)}{match.group(2)}"

    return _RELATIVE_IMPORT.sub(bare, source)


def _data_url(kind: str, data: bytes) -> str:
    return f"data:{kind};base64," + base64.b64encode(data).decode("ascii")


def _template(name: str = "index.html") -> str:
    return (static_dir() / name).read_text(encoding="utf-8")


def _script_json(data: dict) -> str:
    # "</" would end the script element early: JSON lets "\/" stand for "/".
    return json.dumps(data, separators=(",", ":")).replace("</", "<\\/")


def _fill(importmap: dict, config: dict, viewer: str, template: str = "index.html") -> str:
    page = _template(template)
    page = page.replace("<!--fapplayer:importmap-->",
                        f'<script type="importmap">{_script_json({"imports": importmap})}</script>')
    page = page.replace("<!--fapplayer:config-->",
                        f'<script type="application/json" id="fapplayer-config">{_script_json(config)}</script>')
    return page.replace("<!--fapplayer:viewer-->", viewer)


SERVED_IMPORTS = {"three": "./static/three/build/three.module.js", "three/addons/": "./static/three/examples/jsm/"}


def served_page(*, audio: bool) -> str:
    """The page `fapplayer view` serves: modules, scene and audio from the server."""
    config = {"scene": "scene.glb", "audio": "audio" if audio else None, "drop": True}
    return _fill(SERVED_IMPORTS, config, '<script type="module" src="./static/viewer.js"></script>')


def studio_page() -> str:
    """The personalisation page `fapplayer fit --interactive` serves (studio.html, studio.js, the same three.js)."""
    return _fill(SERVED_IMPORTS, {"session": "session.json"},
                 '<script type="module" src="./static/studio.js"></script>', template="studio.html")


def self_contained_page(glb: bytes, audio: bytes | None = None, audio_type: str = "audio/wav") -> str:
    """One HTML file holding the viewer, three.js, the scene and the audio (`fapplayer view --html`)."""
    root = static_dir() / "three"
    imports = {}
    for path in MODULES:
        source = rewrite_imports((root / path).read_text(encoding="utf-8"), path)
        imports[bare_name(path)] = _data_url("text/javascript", source.encode("utf-8"))
    viewer = (static_dir() / "viewer.js").read_text(encoding="utf-8")
    if "</script" in viewer.lower():
        raise ValueError("viewer.js must not contain '</script' (it is inlined)")
    config = {"scene": None, "sceneData": base64.b64encode(glb).decode("ascii"),
              "audio": None if audio is None else _data_url(audio_type, audio),
              "drop": False}
    return _fill(imports, config, f'<script type="module">\n{viewer}\n</script>')


def write_page(output: str | PathLike, stream: FapStream | str | PathLike | None = None, *,
               face: FaceModel | None = None, animator: Animator | None = None,
               audio: str | PathLike | None = None, rig: LinearRig | None = None) -> tuple[Path, list[str]]:
    """Write the self-contained viewer of a face (animated by `stream`, with `audio`) to `output`
    (`fapplayer view --html`); returns the path and the warnings."""
    import os

    from ..files import atomic_path, check_outputs
    from ..export.animation import fit_stream, glb_bytes, rig_for
    from ..stream import as_stream

    source = stream if isinstance(stream, (str, os.PathLike)) else getattr(stream, "source", None)
    out = Path(output)
    check_outputs({"--html": out}, {"STREAM": source, "--audio": audio})
    sound = None
    if audio is not None:
        from ..output.video import audio_duration

        audio_duration(audio)  # refuses what is no readable sound
        sound = Path(audio).read_bytes()
    rig = rig or rig_for(face, animator)
    rig.animator.clear_warnings()
    notes: list[str] = []
    if stream is None:
        glb = glb_bytes(rig)
    else:
        from ..errors import FapplayerError

        stream = as_stream(stream)
        if stream.n_frames == 0:
            raise FapplayerError("the stream has no frames", source)
        extras = None if audio is None else {"uri": Path(audio).name, "offset": 0.0}
        glb = glb_bytes(rig, stream, fit_stream(rig, stream), audio=extras)
        notes = list(stream.warnings)
    kind = {".mp3": "audio/mpeg", ".ogg": "audio/ogg", ".flac": "audio/flac", ".m4a": "audio/mp4"}.get(
        Path(audio).suffix.lower(), "audio/wav") if audio is not None else "audio/wav"
    html = self_contained_page(glb, sound, kind)
    with atomic_path(out) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return out, notes + list(rig.warnings) + list(rig.animator.warnings)
