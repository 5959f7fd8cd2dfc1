"""glTF export (fapplayer.export): the file plays within 3 mm of the Animator, is valid glTF 2.0,
keeps each part's vertices findable, puts frame k at k / fps, and never loses data."""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from conftest import PROJECT, shared_path
from fapplayer.export.animation import audio_beside, export_animation, export_face, fit_stream, glb_bytes
from fapplayer.export.document import METRES_PER_UNIT, key_times, split_seams
from fapplayer.export.gltf import read_glb
from fapplayer.export.sample import sample_meshes
from fapplayer.stream import FapStream

#: The issue's bar: every vertex of every frame within 3 mm of the Animator (the built-in head is in cm).
LIMIT_CM = 0.3
REAL_STREAMS = ("crystal_basic_emotion.fap", "greta_au_interpolation_2.fap", "vreng_anger.fap", "vreng_eyes.fap",
                "xface_anger.fap", "xface_joy.fap", "xface_test.fap")


@pytest.fixture(scope="module")
def rig(face_and_animator):
    from fapplayer.export.animation import rig_for

    return rig_for(animator=face_and_animator[1])


def worst_miss(glb, animator, stream) -> tuple[float, str]:
    """The farthest any vertex of the file, sampled at each frame's time, is from the Animator's pose (face units)."""
    worst, where = 0.0, ""
    for pose in animator.frames(stream):
        shown = sample_meshes(glb, pose.time)
        for name, vertices in shown.items():
            truth = pose.parts[name]
            miss = float(np.linalg.norm(vertices[: len(truth)] / METRES_PER_UNIT - truth, axis=1).max())
            if miss > worst:
                worst, where = miss, f"{name} in frame {pose.frame_number}"
    return worst, where


def small_stream(frames: int = 6, fps: float = 25.0) -> FapStream:
    """A stream that moves the jaw, a lid, a brow, the head and an eye, differently in every frame."""
    v = np.zeros((frames, 68))
    ramp = np.linspace(0.0, 1.0, frames)
    v[:, 2] = 600 * ramp  # open_jaw
    v[:, 18] = 900 * ramp  # close_t_l_eyelid
    v[:, 30] = -300 * ramp  # raise_l_i_eyebrow (down)
    v[:, 48] = 20000 * ramp  # head_yaw
    v[:, 22] = 30000 * ramp  # yaw_l_eyeball
    v[:, 5] = 200 * ramp  # stretch_l_cornerlip
    return FapStream.from_values(v, fps=fps, name="small")


@pytest.mark.parametrize("name", REAL_STREAMS)
def test_real_streams_play_within_3mm_of_the_animator(name, rig, face_and_animator):
    # The regression check of the linearisation: the file, played as glTF defines it, against
    # the Animator that `fapplayer play` renders, on every frame of every shared real stream.
    from fapplayer import read_fap

    stream = read_fap(shared_path("streams", name))
    fits = fit_stream(rig, stream)
    glb = read_glb(glb_bytes(rig, stream, fits))
    worst, where = worst_miss(glb, face_and_animator[1], stream)
    assert worst <= LIMIT_CM, f"{name}: {10 * worst:.2f} mm off at {where}"
    # ... and within the bound the stream's residual targets hold every frame to (1 mm here).
    assert worst <= fits.bound + 1e-5 and np.all(fits.after <= fits.bound + 1e-9), where
    assert fits.bound < LIMIT_CM / 2


def test_a_basis_missing_whole_faps_still_plays_within_the_bound(face_and_animator):
    # The bound holds by construction, not by the basis being good: a basis of the jaw alone
    # misses the lips, brows and lids of a real stream (6.6 mm in xface_test), and the stream's
    # residual targets (export/residual.py) still bring every frame within the bound.
    from fapplayer import read_fap
    from fapplayer.export.linear import build_linear_rig

    animator = face_and_animator[1]
    poor = build_linear_rig(animator, faps=[3])
    stream = read_fap(shared_path("streams", "xface_test.fap"))
    fits = fit_stream(poor, stream)
    assert fits.before.max() > 2 * LIMIT_CM  # the basis alone is far off
    assert fits.shared > 0  # the misses are shared between frames, not all keyed
    glb = read_glb(glb_bytes(poor, stream, fits))
    worst, where = worst_miss(glb, animator, stream)
    assert worst <= fits.bound + 1e-5, f"{10 * worst:.2f} mm off at {where}"


def test_frames_that_miss_alike_share_their_residual_target(rig, face_and_animator):
    # A pose the basis misses, held for eight frames: one residual target for all of them.
    values = np.repeat(small_stream().values[-1:], 8, axis=0)
    stream = FapStream.from_values(values, fps=25.0, name="held")
    fits = fit_stream(rig, stream)
    assert fits.before.max() > fits.bound  # the basis misses it
    added = fits.rig.n_targets - rig.n_targets
    assert 1 <= added <= 2 and fits.shared + fits.keyed == added
    assert all(t.kind == "residual" for t in fits.rig.target_list[rig.n_targets:])
    np.testing.assert_array_equal(fits[0].weights, fits[7].weights)
    worst, where = worst_miss(read_glb(glb_bytes(rig, stream, fits)), face_and_animator[1], stream)
    assert worst <= fits.bound + 1e-5, where


def test_a_10_s_real_stream_makes_at_most_6_mb(rig, face_and_animator):
    # The issue's size goal, held here because the bound is held by the stream's residual
    # targets: a rig that the basis follows less well makes a bigger file, never a worse one.
    from fapplayer import read_fap

    parts = [read_fap(shared_path("streams", name)) for name in ("xface_joy.fap", "xface_anger.fap", "xface_test.fap")]
    stream = FapStream.from_values(np.concatenate([p.values for p in parts]), np.concatenate([p.mask for p in parts]),
                                   fps=25.0, name="ten seconds")
    assert stream.duration >= 10.0
    fits = fit_stream(rig, stream)
    data = glb_bytes(rig, stream, fits)
    assert len(data) <= 6_000_000
    worst, where = worst_miss(read_glb(data), face_and_animator[1], stream)  # the file, played, holds the bound
    assert worst <= fits.bound + 1e-5, f"{10 * worst:.2f} mm off at {where}"


def test_blender_file_keeps_weights_in_0_1_and_plays_the_same(rig, face_and_animator):
    stream = small_stream()
    fits = fit_stream(rig, stream)
    assert min(f.weights.min() for f in fits) < -1e-3  # the fit does use negative weights
    glb = read_glb(glb_bytes(rig, stream, fits, blender=True))
    for channel, sampler in ((c, glb.json["animations"][0]["samplers"][c["sampler"]])
                             for c in glb.json["animations"][0]["channels"]):
        if channel["target"]["path"] == "weights":
            w = glb.accessor(sampler["output"])
            assert w.min() >= 0.0 and w.max() <= 1.0
    names = glb.json["extras"]["fapplayer"]["targets"]
    assert any(t["kind"] == "residual" for t in names)  # the stream's own targets are split too
    worst, where = worst_miss(glb, face_and_animator[1], stream)
    assert worst <= LIMIT_CM and worst <= fits.bound + 1e-5, where
    default, _ = worst_miss(read_glb(glb_bytes(rig, stream, fits)), face_and_animator[1], stream)
    assert abs(worst - default) < 1e-4  # the split is the same geometry


def test_each_part_is_one_mesh_with_its_vertices_first_in_their_own_order(rig, face_and_animator):
    face = face_and_animator[0]
    glb = read_glb(glb_bytes(rig))
    nodes = {n["name"]: n for n in glb.json["nodes"] if "mesh" in n}
    drawn = [name for name, part in face.parts.items() if part.role != "hidden"]
    assert list(nodes) == drawn
    for name in drawn:
        part = face.parts[name]
        mesh = glb.json["meshes"][nodes[name]["mesh"]]
        assert mesh["name"] == name and len(mesh["primitives"]) == 1
        positions = glb.accessor(mesh["primitives"][0]["attributes"]["POSITION"])
        n = len(part.vertices)
        np.testing.assert_array_equal(positions[:n], part.vertices.astype(np.float32))
        seams = mesh.get("extras", {}).get("seam_vertices", [])
        assert len(positions) == n + len(seams)
        np.testing.assert_array_equal(positions[n:], part.vertices[seams].astype(np.float32))
        faces = glb.accessor(mesh["primitives"][0]["indices"]).reshape(-1, 3)
        mapped = np.concatenate([np.arange(n), np.asarray(seams, int)])[faces]
        np.testing.assert_array_equal(mapped, part.faces)  # the same triangles of the same vertices
    assert glb.json["extras"]["fapplayer"]["targets"]


def test_the_rigs_skin_weights_are_the_files(rig):
    # The fit (and the residual check of residual.py) must see the joint weights a player
    # blends with: four joints a vertex, normalized uint16, not the Animator's shares as floats.
    from fapplayer.export.linear import JOINTS

    glb = read_glb(glb_bytes(rig))
    for layout in rig.parts:
        mesh = next(m for m in glb.json["meshes"] if m["name"] == layout.name)
        attributes = mesh["primitives"][0]["attributes"]
        n = layout.stop - layout.start
        joints = glb.accessor(attributes["JOINTS_0"])[:n].astype(np.int64)
        weights = glb.accessor(attributes["WEIGHTS_0"])[:n]
        stored = np.zeros((n, len(JOINTS)))
        np.add.at(stored, (np.arange(n)[:, None], joints), weights)
        np.testing.assert_allclose(stored, rig.skin[layout.start:layout.stop], rtol=0, atol=1e-12)


def test_seam_split_gives_each_mesh_vertex_one_uv(face_and_animator):
    part = face_and_animator[0].parts["skin"]
    split = split_seams(part)
    arrays = part.render_arrays()
    assert len(split.vertex_of) == len(arrays.vertex_index)
    np.testing.assert_array_equal(split.vertex_of[: len(part.vertices)], np.arange(len(part.vertices)))
    # Every triangle corner keeps its own (vertex, uv) pair.
    uv = split.uv.copy()
    uv[:, 1] = 1.0 - uv[:, 1]
    corner_uv = np.asarray(part.uv)[np.asarray(part.uv_faces)]
    np.testing.assert_allclose(uv[split.faces], corner_uv, atol=1e-12)


@pytest.mark.parametrize("fps", [25.0, 30.0, 29.97, 24.0, 2.0, 1000.0 / 3.0, 0.1])
def test_step_keys_show_frame_k_at_exactly_k_over_fps(fps):
    times = np.arange(20000) / fps
    keys = key_times(times).astype(np.float64)
    assert np.all(keys <= times)  # never after its frame: a STEP player at k / fps finds frame k
    assert np.all(keys[1:] > times[:-1])  # and after the frame before it


def test_float32_rounding_up_a_key_time_happens_at_25_fps():
    times = np.arange(100) / 25.0
    late = times.astype(np.float32).astype(np.float64) > times
    assert late.any()  # e.g. 3 / 25: the case key_times guards against is real


def test_a_player_sampling_at_k_over_fps_shows_frame_k(rig):
    stream = small_stream(frames=8, fps=30.0)
    fits = fit_stream(rig, stream)
    glb = read_glb(glb_bytes(rig, stream, fits))
    skin = rig.part("skin")
    for k in range(stream.n_frames):
        shown = sample_meshes(glb, k / 30.0)["skin"][: skin.stop - skin.start] / METRES_PER_UNIT
        expected = fits.rig.play(fits[k])[skin]
        assert np.abs(shown - expected).max() < 1e-3, k
    anim = glb.json["animations"][0]
    end = glb.accessor(anim["samplers"][0]["input"])[-1]
    assert end == pytest.approx(stream.duration)  # a last key holds the last frame to the stream's end


def test_face_only_has_the_basis_and_no_animation(tmp_path, rig, face_and_animator):
    out = tmp_path / "head.glb"
    result = export_face(out, rig=rig)
    glb = read_glb(out.read_bytes())
    assert "animations" not in glb.json and result.frames == 0
    extras = glb.json["extras"]["fapplayer"]
    assert result.targets == len(extras["targets"]) > 60
    assert {t["fap"] for t in extras["targets"]} >= {3, 4, 5, 19, 20, 31, 51, 61}
    skin_mesh = next(m for m in glb.json["meshes"] if m["name"] == "skin")
    assert len(skin_mesh["extras"]["targetNames"]) == len(skin_mesh["primitives"][0]["targets"])
    # At rest the file shows the neutral face.
    face = face_and_animator[0]
    for name, vertices in sample_meshes(glb, 0.0, animation=None).items():
        n = len(face.parts[name].vertices)
        assert np.abs(vertices[:n] / METRES_PER_UNIT - face.parts[name].vertices).max() < 1e-4


def test_audio_goes_beside_the_glb_named_in_its_extras(tmp_path, rig):
    wav = shared_path("streams", "xface_sample.wav")
    out = tmp_path / "sub" / "anim.glb"
    result = export_animation(small_stream(), out, audio=wav, rig=rig)
    copy = tmp_path / "sub" / "anim.wav"
    assert result.audio == copy and copy.read_bytes() == wav.read_bytes()
    audio = read_glb(out.read_bytes()).json["extras"]["fapplayer"]["audio"]
    assert audio["uri"] == "anim.wav" and audio["offset"] == 0.0
    # An audio file already beside the output is named, not copied.
    local = tmp_path / "sub" / "voice.wav"
    shutil.copyfile(wav, local)
    export_animation(small_stream(), out, audio=local, rig=rig)
    assert read_glb(out.read_bytes()).json["extras"]["fapplayer"]["audio"]["uri"] == "voice.wav"
    assert audio_beside(out, local) == local


def test_the_output_cannot_be_the_stream(tmp_path, rig):
    from fapplayer.errors import OutputError
    from fapplayer.stream import write_fap

    stream = tmp_path / "s.fap"
    write_fap(small_stream(), stream)
    before = stream.read_bytes()
    with pytest.raises(OutputError):
        export_animation(stream, stream, rig=rig)
    assert stream.read_bytes() == before


def test_fits_are_written_with_the_rig_they_were_made_on(rig):
    """A stream's fits carry the rig with its targets; another face's rig beside them is refused."""
    from fapplayer.export.animation import rig_for
    from fapplayer.heads.symmetric import symmetric_head

    stream = small_stream()
    fits = fit_stream(rig, stream)
    assert len(glb_bytes(rig, stream, fits)) > 0
    with pytest.raises(ValueError, match="another face's rig"):
        glb_bytes(rig_for(symmetric_head()), stream, fits)


@pytest.mark.parametrize("where", ["fit", "audio copy"])
def test_a_failure_leaves_nothing_behind(tmp_path, rig, monkeypatch, where):
    import shutil as shutil_module

    from fapplayer.export import animation

    def broken(*args, **kwargs):
        raise RuntimeError("disk on fire")

    # while the file is made, or while it and the audio's copy are being written
    monkeypatch.setattr(*((animation, "fit_stream", broken) if where == "fit" else (shutil_module, "copyfile", broken)))
    with pytest.raises(RuntimeError):
        export_animation(small_stream(), tmp_path / "out" / "a.glb", audio=shared_path("streams", "xface_sample.wav"),
                         rig=rig)
    assert os.listdir(tmp_path) == []  # not even the folder made for them


def validator() -> list[str]:
    """The command that runs the Khronos glTF validator, or skip saying what is missing."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed (Debian nodejs): the glTF validator needs it")
    if not (PROJECT / "node_modules" / "gltf-validator").is_dir():
        pytest.skip("npm gltf-validator is not installed: run `npm ci` in the project (make setup does)")
    return [node, str(PROJECT / "tests" / "js" / "validate_gltf.mjs")]


@pytest.mark.parametrize("kind", ["animation", "blender", "face-only"])
def test_the_khronos_validator_finds_no_errors_or_warnings(kind, tmp_path, rig):
    command = validator()
    out = tmp_path / "x.glb"
    if kind == "face-only":
        export_face(out, rig=rig)
    else:
        export_animation(small_stream(), out, rig=rig, blender=kind == "blender",
                         audio=shared_path("streams", "xface_sample.wav"))
    run = subprocess.run(command + [str(out)], capture_output=True, text=True, cwd=PROJECT, timeout=120)
    assert run.returncode == 0, run.stderr
    issues = json.loads(run.stdout)["issues"]
    problems = [m for m in issues["messages"] if m["severity"] <= 1]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, problems[:5]
