"""Inputs are regular files within a size cap, and what cannot be read is one `error:` line, exit 2
(issue 28, groups 7, 9, 10): /dev/zero behind a stream, a .pho or an MTL, a pipe, a 30000x30000
texture or photo, a glTF index out of range; a bad input leaves no folder made for an output."""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

from conftest import source_env
from fapplayer.cli import main

STREAMS = Path(__file__).resolve().parents[1] / "streams"


def one_error(argv, capsys) -> str:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, (code, err)
    return err


def bomb_png(path: Path, width: int, height: int) -> Path:
    """A grey PNG of width x height pixels that is a few hundred kB on disk (zeros compress)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    z = zlib.compressobj(9)
    row = bytes(width + 1)
    data = b"".join(z.compress(row) for _ in range(height)) + z.flush()
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
                     + chunk(b"IDAT", data) + chunk(b"IEND", b""))
    return path


OBJ = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl skin\nf 1/1 2/2 3/3\n"


def test_what_links_to_dev_zero_is_refused_unread(tmp_path, capsys):
    zero = tmp_path / "zero"
    zero.symlink_to("/dev/zero")
    for name in ("s.fap", "t.pho", "m.mtl"):
        (tmp_path / name).symlink_to("/dev/zero")
    (tmp_path / "m.obj").write_text(OBJ)
    out = tmp_path / "new" / "o.gif"
    assert "not a regular file" in one_error(["play", tmp_path / "s.fap", "-o", out], capsys)
    assert "not a regular file" in one_error(["visemes", tmp_path / "t.pho", "-o", tmp_path / "new" / "t.fap"], capsys)
    assert "not a regular file" in one_error(["sheet", "--face", tmp_path / "m.obj", "-o", tmp_path / "new" / "s.png"],
                                             capsys)
    assert not (tmp_path / "new").exists()  # no folder left for outputs that were never written


def test_a_pipe_is_refused_without_waiting_for_a_writer(tmp_path, capsys):
    fifo = tmp_path / "s.fap"
    os.mkfifo(fifo)
    assert "not a regular file" in one_error(["info", fifo], capsys)


def test_a_file_past_a_readers_cap_is_refused_unread(tmp_path, capsys, monkeypatch):
    from fapplayer.face.io import obj

    (tmp_path / "m.obj").write_text(OBJ)
    (tmp_path / "m.mtl").write_text("newmtl skin\n" + "# padding\n" * 20)
    monkeypatch.setattr(obj, "MAX_MTL_BYTES", 100)
    err = one_error(["sheet", "--face", tmp_path / "m.obj", "-o", tmp_path / "s.png"], capsys)
    assert "too large" in err and "m.mtl" in err


def test_a_huge_texture_or_photo_is_one_error(tmp_path, capsys):
    big = bomb_png(tmp_path / "big.png", 15000, 15000)  # past Pillow's own bomb limit (2 x 89 M pixels)
    (tmp_path / "m.obj").write_text(OBJ)
    (tmp_path / "m.mtl").write_text("newmtl skin\nmap_Kd big.png\n")
    assert "too large" in one_error(["sheet", "--face", tmp_path / "m.obj", "-o", tmp_path / "s.png"], capsys)
    assert "too large" in one_error(["fit", "--front", big, "-o", tmp_path / "me.glb"], capsys)


def test_a_gltf_whose_triangles_index_past_its_vertices_is_one_error(tmp_path, capsys):
    import numpy as np

    from fapplayer.face import FaceModel, FacePart
    from fapplayer.face.io import write_face

    part = FacePart("skin", "skin", np.eye(3), np.array([[0, 1, 2]]))
    mesh, _ = write_face(FaceModel("tri", {"skin": part}, {}, fapu=None), tmp_path / "g.gltf")
    doc = json.loads(mesh.read_text())
    indices = doc["accessors"][doc["meshes"][0]["primitives"][0]["indices"]]
    view = doc["bufferViews"][indices["bufferView"]]
    buffer = tmp_path / doc["buffers"][view["buffer"]]["uri"]
    data = bytearray(buffer.read_bytes())
    struct.pack_into("<I", data, view.get("byteOffset", 0) + indices.get("byteOffset", 0) + 8, 7)
    buffer.write_bytes(bytes(data))
    assert "out of range" in one_error(["sheet", "--face", mesh, "-o", tmp_path / "s.png"], capsys)


def test_a_batch_into_a_file_or_past_a_broken_lock_file(tmp_path, capsys):
    """An OS error on the batch's lock exited 3; the lock is now the folder's own, and .batch.lock is not used."""
    (tmp_path / "s.fap").write_bytes((STREAMS / "expressions.fap").read_bytes())
    (tmp_path / "file").write_text("a file, not a folder")
    one_error(["batch", tmp_path / "s.fap", "-o", tmp_path / "file"], capsys)
    out = tmp_path / "out"
    (out / ".batch.lock").mkdir(parents=True)  # what an older run, or a user, left: not a file
    assert main(["batch", str(tmp_path / "s.fap"), "-o", str(out), "--size", "32x24", "--fps", "2", "--quiet"]) == 0
    assert (out / ".batch.lock").is_dir() and (out / "s.mp4").is_file()


def test_say_needs_no_temporary_folder(tmp_path):
    from fapplayer import speech

    if not speech.available():
        pytest.skip("eSpeak NG is not installed")
    r = subprocess.run([sys.executable, "-m", "fapplayer", "say", "Hi", "-o", str(tmp_path / "o.mp4"), "--size", "32x24",
                        "--quiet"], env=dict(source_env(), TMPDIR=str(tmp_path / "no" / "such" / "folder")),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.mp4"]
