"""`play` end to end on the Song head: frames follow the stream's time, failures leave nothing."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_path

from fapplayer.cli import main
from fapplayer.play.player import play
from fapplayer.stream import FapStream

SIZE = (160, 120)


@pytest.fixture(scope="module")
def song():
    from fapplayer.face.io import load_face

    d = shared_path("faces", "song")
    return load_face(d / "song.WRL", d / "song.fdp")


def jaw_stream(frame_numbers) -> FapStream:
    """open_jaw rising 0 -> 600 over the given frame numbers (25 fps)."""
    n = len(frame_numbers)
    values = np.zeros((n, 68))
    values[:, 2] = np.linspace(0, 600, n)
    mask = np.zeros((n, 68), bool)
    mask[:, 2] = True
    return FapStream.from_values(values, mask=mask, fps=25.0, frame_numbers=np.asarray(frame_numbers))


def read_frames(path) -> list[np.ndarray]:
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    w, h = next(gen)["size"]
    return [np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in gen]


def test_play_renders_the_motion_and_holds_skipped_frames(tmp_path, song):
    out = tmp_path / "jaw.mp4"
    result = play(jaw_stream([0, 1, 2, 6]), out, face=song, size=SIZE, progress=False)
    assert result.frames_rendered == 4
    assert result.frames_written == 7  # frame 2 is held until frame 6 arrives
    frames = read_frames(out)
    assert len(frames) == 7
    diff = [np.abs(frames[k].astype(int) - frames[0]).mean() for k in range(7)]
    assert diff[1] > 0.05 and diff[2] > diff[1]  # the jaw opens: pictures change
    # Frames 3-5 repeat frame 2 (up to H.264 noise), frame 6 is new again.
    assert all(np.abs(frames[k].astype(int) - frames[2]).mean() < 0.5 for k in (3, 4, 5))
    assert np.abs(frames[6].astype(int) - frames[5]).mean() > 0.3
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]


def test_play_gif_and_fps_override(tmp_path, song):
    from PIL import Image

    out = tmp_path / "jaw.gif"
    result = play(jaw_stream(range(6)), out, face=song, size=SIZE, fps=50, progress=False)
    assert result.fps == 50 and result.frames_written == 12  # each 25 fps frame shown twice
    im = Image.open(out)
    assert im.n_frames == 6 and im.info["duration"] == 40


def test_a_failed_play_leaves_no_file(tmp_path, song, monkeypatch):
    from fapplayer.errors import BackendError
    from fapplayer.render import Renderer

    calls = {"n": 0}
    original = Renderer.draw  # where play's frames are drawn (Renderer.drawings)

    def failing(self, slot):
        calls["n"] += 1
        if calls["n"] == 3:
            raise BackendError("simulated GL failure")
        return original(self, slot)

    monkeypatch.setattr(Renderer, "draw", failing)
    out = tmp_path / "v.mp4"
    with pytest.raises(BackendError, match="simulated"):
        play(jaw_stream(range(6)), out, face=song, size=SIZE, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_cli_play_errors_are_one_line(tmp_path, capsys):
    assert main(["play", str(tmp_path / "missing.fap"), "-o", str(tmp_path / "v.mp4"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "missing.fap" in err and len(err.strip().splitlines()) == 1
    assert main(["play", str(tmp_path / "x.fap"), "-o", str(tmp_path / "v.avi"), "--size", "12"]) == 2
    assert "bad size" in capsys.readouterr().err


def test_cli_play_quiet_in_a_pipe(tmp_path, capsys):
    stream = shared_path("streams", "vreng_anger.fap")
    song = shared_path("faces", "song")
    out = tmp_path / "a.mp4"
    code = main(["play", str(stream), "-o", str(out), "--face", str(song / "song.WRL"), "--fdp", str(song / "song.fdp"),
                 "--size", "160x120", "--quiet"])
    assert code == 0 and out.stat().st_size > 0
    err = capsys.readouterr().err
    assert "\r" not in err and "frames/s" not in err  # no progress bar outside a terminal
    assert len(read_frames(out)) >= 23


def test_an_animation_failure_reaches_the_caller(tmp_path, song, monkeypatch):
    from fapplayer.animate import Animator
    from fapplayer.errors import FapplayerError

    original = Animator.frames

    def failing(self, stream, only=None):
        for k, pose in enumerate(original(self, stream, only)):
            if k == 3:
                raise FapplayerError("simulated animation failure")
            yield pose

    monkeypatch.setattr(Animator, "frames", failing)
    with pytest.raises(FapplayerError, match="simulated animation"):
        play(jaw_stream(range(8)), tmp_path / "v.mp4", face=song, size=SIZE, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_a_2997_fps_stream_played_at_25_keeps_its_length_and_poses_only_shown_frames(tmp_path, song, monkeypatch):
    """30 frames at 29.97 fps last 1.001 s: 25 output frames, and the 5 frames that fall between
    two output frames are never posed (Animator.frames is asked for the shown ones only)."""
    from fapplayer.animate import Animator

    stream = jaw_stream(range(30))
    stream.fps = 30000 / 1001
    asked = []
    original = Animator.frames

    def spying(self, stream, only=None):
        asked.append(None if only is None else list(only))
        yield from original(self, stream, only)

    monkeypatch.setattr(Animator, "frames", spying)
    result = play(stream, tmp_path / "v.mp4", face=song, size=SIZE, fps=25, progress=False)
    assert result.frames_written == 25 and result.frames_rendered == 25
    assert len(asked) == 1 and asked[0] is not None and len(asked[0]) == 25
    assert len(read_frames(tmp_path / "v.mp4")) == 25


def test_playing_a_face_without_feature_points_is_one_error_line(tmp_path, capsys):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    stream = tmp_path / "s.fap"
    from fapplayer.stream import write_fap

    write_fap(jaw_stream(range(3)), stream)
    code = main(["play", str(stream), "-o", str(tmp_path / "v.mp4"), "--face", str(tmp_path / "tri.obj"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert err[0].startswith("error: ") and "no MPEG-4 feature points" in err[0]
    assert not (tmp_path / "v.mp4").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["s.fap", "tri.obj"]


def test_play_with_a_kept_renderer_reports_this_streams_share_and_refuses_one_drawing_otherwise(tmp_path):
    from fapplayer.heads import default_face
    from fapplayer.render import Renderer

    face = default_face()
    stream = jaw_stream(range(6))
    own = play(stream, tmp_path / "own.mp4", face=face, size=SIZE, progress=False)
    with Renderer(face, SIZE) as renderer:
        for k in range(2):  # the same renderer twice: each result counts its own stream only
            kept = play(stream, tmp_path / f"kept{k}.mp4", face=face, size=SIZE, renderer=renderer, progress=False)
            assert (kept.frames_rendered, kept.frames_written) == (own.frames_rendered, own.frames_written)
            assert kept.frames_drawn <= own.frames_drawn
            assert (tmp_path / f"kept{k}.mp4").read_bytes() == (tmp_path / "own.mp4").read_bytes()
        assert renderer.frames_rendered == 2 * own.frames_rendered  # left open, and still drawing
        with pytest.raises(ValueError, match="another size"):
            play(stream, tmp_path / "big.mp4", face=face, size=(320, 240), renderer=renderer, progress=False)
        with pytest.raises(ValueError, match="another view"):
            play(stream, tmp_path / "side.mp4", face=face, size=SIZE, view="profile", renderer=renderer, progress=False)
    assert not (tmp_path / "big.mp4").exists() and not (tmp_path / "side.mp4").exists()
