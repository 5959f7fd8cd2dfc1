"""Build the packaged ICT-FaceKit head (src/fapplayer/heads/ict/data/ict_head.npz) from its OBJ.

    python tools/make_ict_head.py [../shared/faces/ict]

Reads ICT-FaceKit's generic_neutral_mesh.obj, vertex_indices.json and identity_modes_30.npz
(MIT, see ICT-FaceKit-LICENSE.txt) and writes, keeping ICT's vertex and face numbering:
  ict_head.npz           vertices (26719, 3) float32 cm; quads (26384, 4) int32 (-1 in the 4th
                         corner of a triangle); uv (28911, 2) float32; uv_quads (26384, 4) int32;
                         landmarks (68,) int32 (iBUG order); rigid (1487,) int32 (ICT's skull-rigid
                         vertices)
  ict_identity_modes_30.npz  modes (30, 26719, 3) float16 cm, as ICT ships them
The mesh's material blocks are not stored: the part ranges are fixed by ICT's numbering
(fapplayer.heads.ict.mesh.ICT_PIECES). Output files are written to a temporary name, then renamed.
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "src" / "fapplayer" / "heads" / "ict" / "data"
sys.path.insert(0, str(HERE.parent / "src"))

from fapplayer.files import atomic_path  # noqa: E402


def read_obj(path: Path):
    """Positions, uvs and (quad, uv quad) corner lists of an OBJ with `f v/vt` polygons of 3-4 corners."""
    v, vt, quads, uv_quads = [], [], [], []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            w = line.split()
            if not w:
                continue
            if w[0] == "v":
                v.append([float(x) for x in w[1:4]])
            elif w[0] == "vt":
                vt.append([float(x) for x in w[1:3]])
            elif w[0] == "f":
                corners = [c.split("/") for c in w[1:]]
                if len(corners) not in (3, 4):
                    raise SystemExit(f"{path}: a face of {len(corners)} corners")
                q = [int(c[0]) - 1 for c in corners] + [-1] * (4 - len(corners))
                t = [int(c[1]) - 1 for c in corners] + [-1] * (4 - len(corners))
                quads.append(q)
                uv_quads.append(t)
    return (np.array(v, np.float32), np.array(vt, np.float32), np.array(quads, np.int32),
            np.array(uv_quads, np.int32))


def save_npz(path: Path, **arrays) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def main(source: Path) -> None:
    v, vt, quads, uv_quads = read_obj(source / "generic_neutral_mesh.obj")
    index = json.loads((source / "vertex_indices.json").read_text())
    DATA.mkdir(parents=True, exist_ok=True)
    save_npz(DATA / "ict_head.npz", vertices=v, quads=quads, uv=vt, uv_quads=uv_quads,
             landmarks=np.array(index["idx_to_landmark_verts"], np.int32),
             rigid=np.array(index["idx_to_rigid_verts"], np.int32))
    with np.load(source / "identity_modes_30.npz") as modes:
        save_npz(DATA / "ict_identity_modes_30.npz", modes=modes["modes"].astype(np.float16))
    shutil.copyfile(source / "LICENSE", DATA / "ICT-FaceKit-LICENSE.txt")
    print(f"wrote {DATA}/ict_head.npz, ict_identity_modes_30.npz, ICT-FaceKit-LICENSE.txt")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parent.parent / "shared" / "faces" / "ict")
