"""Copy the three.js files the viewer uses from node_modules/three into the package (see
src/fapplayer/web/VENDOR.md). Run after `npm ci` (package.json pins the version):

    python tools/vendor_three.py

The files are copied unchanged, with three's LICENSE; the version copied is written to
src/fapplayer/web/static/three/VERSION, which the tests compare with package.json.
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "node_modules" / "three"
TARGET = ROOT / "src" / "fapplayer" / "web" / "static" / "three"
#: What the viewer imports, and what those files import in turn (paths inside the npm package).
FILES = (
    "LICENSE",
    "build/three.module.js",
    "build/three.core.js",
    "examples/jsm/loaders/GLTFLoader.js",
    "examples/jsm/utils/BufferGeometryUtils.js",
    "examples/jsm/utils/SkeletonUtils.js",
    "examples/jsm/controls/OrbitControls.js",
)


def main() -> int:
    """Copy FILES and write VERSION; exit 1 when node_modules/three is missing or is not the pinned version."""
    package = SOURCE / "package.json"
    if not package.is_file():
        print(f"{SOURCE} is missing: run `npm ci` first", file=sys.stderr)
        return 1
    version = json.loads(package.read_text())["version"]
    pinned = json.loads((ROOT / "package.json").read_text())["devDependencies"]["three"]
    if version != pinned:
        print(f"node_modules has three {version}, package.json pins {pinned}: run `npm ci`", file=sys.stderr)
        return 1
    if TARGET.exists():
        shutil.rmtree(TARGET)
    for name in FILES:
        out = TARGET / name
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(SOURCE / name, out)
    (TARGET / "VERSION").write_text(version + "\n")
    print(f"copied three {version}: {len(FILES)} files into {TARGET.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
