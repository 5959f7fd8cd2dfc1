"""Writers: mp4 (H.264 yuv420p, faststart, AAC audio), PNG sequence, GIF; nothing partial left."""
from __future__ import annotations

import subprocess
import wave

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from fapplayer.output.video import (
    OutputError,
    audio_duration,
    audio_warning,
    open_writer,
    output_kind,
)
from fapplayer.output.yuv import Yuv420

SIZE = (160, 120)
COLOURS = [(250, 20, 20), (20, 250, 20), (20, 20, 250), (240, 240, 30), (30, 240, 240)]


def frame(rgb) -> np.ndarray:
    """A solid (h, w, 3) frame with a black square in a corner (to check orientation)."""
    f = np.empty((SIZE[1], SIZE[0], 3), np.uint8)
    f[:] = rgb
    f[:20, :20] = 0
    return f


def probe(path) -> str:
    """ffmpeg's description of a media file."""
    return subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True).stderr


def read_mp4(path) -> list[np.ndarray]:
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    return [np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in gen]


def sine_wav(path, seconds: float, rate=16000) -> None:
    t = np.arange(int(seconds * rate)) / rate
    data = (np.sin(2 * np.pi * 440 * t) * 12000).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(data.tobytes())


def leftovers(directory) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if "partial" in p.name)


def test_output_kind():
    assert output_kind("a/b.mp4") == "mp4"
    assert output_kind("x.GIF") == "gif"
    assert output_kind("frames/%05d.png") == "png-sequence"
    with pytest.raises(OutputError, match="unknown output type"):
        output_kind("movie.avi")
    with pytest.raises(OutputError, match="PNG"):
        output_kind("frames/%05d.jpg")


def test_hold_counts_keep_time_when_frame_numbers_skip():
    from fapplayer.stream.timing import hold_counts

    # Frames 0, 1, 5, 6 at 25 fps: frame 1 is held until frame 5 comes.
    assert hold_counts(np.array([0, 1, 5, 6]) / 25, 25).tolist() == [1, 4, 1, 1]
    # Starting late: the first frame is shown from time 0.
    assert hold_counts(np.array([2, 3]) / 25, 25).tolist() == [3, 1]
    # Resampled to 50 fps: every frame twice, total duration unchanged.
    assert hold_counts(np.arange(4) / 25, 50).tolist() == [2, 2, 2, 1]
    # ... and with the last frame lasting a stream frame, the whole duration kept.
    assert hold_counts(np.arange(4) / 25, 50, 1 / 25).tolist() == [2, 2, 2, 2]
    # To 10 fps: frames that fall between output frames are dropped (0).
    counts = hold_counts(np.arange(10) / 25, 10)
    assert counts.sum() == 4 + 1 and (counts == 0).sum() == 5


def test_mp4_is_h264_yuv420p_faststart_with_the_frames(tmp_path):
    out = tmp_path / "v.mp4"
    with open_writer(out, SIZE, 25) as w:
        for c in COLOURS:
            w.write(frame(c))
        w.write(frame(COLOURS[0]), repeat=3)
    info = probe(out)
    # BT.601 matrix, primaries and transfer all tagged (ffmpeg prints one name when all three agree).
    assert "h264" in info and "yuv420p(tv, smpte170m, progressive)" in info and "25 fps" in info, info
    data = out.read_bytes()
    assert data.index(b"moov") < data.index(b"mdat")  # +faststart: index before the media
    frames = read_mp4(out)
    assert len(frames) == len(COLOURS) + 3
    for got, want in zip(frames, COLOURS + [COLOURS[0]] * 3):
        assert np.abs(got[60:, 40:].reshape(-1, 3).mean(axis=0) - want).max() < 12
        assert got[5, 5].max() < 40  # the black corner is still top-left
    assert leftovers(tmp_path) == []


def ffmpeg_yuv420(rgb: np.ndarray) -> np.ndarray:
    """ffmpeg's own conversion of an RGB picture to yuv420p (the planes, flat)."""
    h, w = rgb.shape[:2]
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
           "-i", "-", "-f", "rawvideo", "-pix_fmt", "yuv420p", "-"]
    return np.frombuffer(subprocess.run(cmd, input=rgb.tobytes(), capture_output=True, check=True).stdout, np.uint8)


def test_yuv420_conversion_agrees_with_ffmpegs_own():
    w, h = SIZE
    yy, xx = np.mgrid[0:h, 0:w]
    rgb = np.stack([xx * 255 // (w - 1), yy * 255 // (h - 1), (xx + yy) * 255 // (w + h - 2)], axis=2).astype(np.uint8)
    rgb[10:40, 10:60] = (200, 30, 40)
    rgb[60:100, 80:150] = (20, 200, 230)
    ours = Yuv420(SIZE).convert(rgb).astype(int)
    theirs = ffmpeg_yuv420(rgb).astype(int)
    n = w * h
    assert np.abs(ours[:n] - theirs[:n]).max() <= 1  # luma: rounding only
    # Chroma: the same matrix; ffmpeg filters differently across edges, so compare away from them.
    for plane in (slice(n, n + n // 4), slice(n + n // 4, None)):
        diff = np.abs(ours[plane] - theirs[plane]).reshape(h // 2, w // 2)
        assert diff[:4].max() <= 2 and diff[22:26, 45:70].max() <= 2, diff.max()
    for colour in [(0, 0, 0), (255, 255, 255), (200, 30, 40), (20, 200, 230)]:
        flat = np.empty((h, w, 3), np.uint8)
        flat[:] = colour
        ours, theirs = Yuv420(SIZE).convert(flat).astype(int), ffmpeg_yuv420(flat).astype(int)
        assert np.abs(ours - theirs).max() <= 1, colour
    assert Yuv420(SIZE).convert(np.zeros((h, w, 3), np.uint8))[:n].max() == 16  # limited range: black is 16


def test_yuv420_reads_a_flipped_rgba_view_as_the_picture_it_shows():
    rng = np.random.default_rng(1)
    rgba = rng.integers(0, 256, (SIZE[1], SIZE[0], 4), dtype=np.uint8)
    view = rgba[::-1, :, :3]  # what Renderer.render returns: GL rows turned, alpha dropped
    assert np.array_equal(Yuv420(SIZE).convert(view), Yuv420(SIZE).convert(np.ascontiguousarray(view)))
    with pytest.raises(ValueError, match="even"):
        Yuv420((161, 120))
    with pytest.raises(ValueError, match="120x160x3"):
        Yuv420(SIZE).convert(rgba[:60])


@pytest.mark.parametrize("audio_seconds, shorter", [(0.5, "audio is shorter"), (2.0, "video is shorter")])
def test_mp4_with_audio_is_muxed_and_reconciled(tmp_path, audio_seconds, shorter):
    wav = tmp_path / "a.wav"
    sine_wav(wav, audio_seconds)
    assert audio_duration(wav) == pytest.approx(audio_seconds)
    out = tmp_path / "v.mp4"
    w = open_writer(out, SIZE, 25, audio=wav)
    for k in range(25):  # one second of video
        w.write(frame(COLOURS[k % 5]))
    w.close()
    info = probe(out)
    assert "Audio: aac" in info, info
    assert any(shorter in m for m in w.warnings)
    # The video sets the length: the audio was padded or cut to it.
    dur = [float(x) for x in __import__("re").findall(r"Duration: 00:00:(\d+\.\d+)", info)][0]
    assert dur == pytest.approx(1.0, abs=0.05)
    assert leftovers(tmp_path) == []


def test_audio_warning_names_the_shorter_one():
    assert audio_warning(2.0, 2.01, 25) is None
    assert "audio is shorter" in audio_warning(1.0, 2.0, 25)
    assert "video is shorter" in audio_warning(3.0, 2.0, 25)


def test_bad_audio_is_a_clear_error(tmp_path):
    bad = tmp_path / "noise.wav"
    bad.write_bytes(b"this is not audio at all" * 10)
    with pytest.raises(OutputError, match="noise.wav.*not a readable audio"):
        open_writer(tmp_path / "v.mp4", SIZE, 25, audio=bad)
    with pytest.raises(OutputError, match="not found"):
        open_writer(tmp_path / "v.mp4", SIZE, 25, audio=tmp_path / "missing.wav")
    with pytest.raises(OutputError, match="needs an .mp4"):
        open_writer(tmp_path / "v.gif", SIZE, 25, audio=bad)


def test_png_sequence(tmp_path):
    pattern = tmp_path / "frames" / "%05d.png"
    with open_writer(pattern, SIZE, 25) as w:
        w.write(frame(COLOURS[0]))
        w.write(frame(COLOURS[1]), repeat=2)
    names = sorted(p.name for p in (tmp_path / "frames").iterdir())
    assert names == ["00000.png", "00001.png", "00002.png"]
    img = np.asarray(Image.open(tmp_path / "frames" / "00002.png"))
    assert np.array_equal(img, frame(COLOURS[1]))  # PNG is lossless


def test_gif_holds_frames_for_their_time(tmp_path):
    out = tmp_path / "a.gif"
    with open_writer(out, SIZE, 25) as w:
        w.write(frame(COLOURS[0]))
        w.write(frame(COLOURS[1]), repeat=4)
        w.write(frame(COLOURS[2]))
    im = Image.open(out)
    durations = []
    for k in range(im.n_frames):
        im.seek(k)
        durations.append(im.info["duration"])
    assert im.n_frames == 3
    assert sum(durations) == 240 and durations[1] == 160
    im.seek(1)
    assert np.abs(np.asarray(im.convert("RGB"))[60, 80].astype(int) - COLOURS[1]).max() < 10


@pytest.mark.parametrize("name", ["v.mp4", "v.gif", "seq/%04d.png"])
def test_a_failed_run_leaves_nothing(tmp_path, name):
    out = tmp_path / name
    with pytest.raises(RuntimeError, match="render failed"):
        with open_writer(out, SIZE, 25) as w:
            w.write(frame(COLOURS[0]))
            w.write(frame(COLOURS[1]))
            raise RuntimeError("render failed")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # the folder made for seq/ goes too (issue 28, group 10)


def test_frames_of_the_wrong_size_are_refused(tmp_path):
    with open_writer(tmp_path / "v.gif", SIZE, 25) as w:
        w.write(frame(COLOURS[0]))
        with pytest.raises(OutputError, match="120x160x3"):
            w.write(np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(OutputError, match="even width"):
        open_writer(tmp_path / "odd.mp4", (161, 120), 25)


def test_a_frame_made_in_the_writers_thread_is_written_and_checked(tmp_path):
    import threading

    threads = []

    def made(rgb, shape=None):
        def make():
            threads.append(threading.current_thread())
            return frame(rgb) if shape is None else np.zeros(shape, np.uint8)
        return make

    out = tmp_path / "v.mp4"
    with open_writer(out, SIZE, 25) as w:
        w.write(made(COLOURS[0]))
        w.write(made(COLOURS[1]), repeat=2)
    frames = read_mp4(out)
    assert len(frames) == 3 and threads and threading.main_thread() not in threads
    for got, want in zip(frames, [COLOURS[0], COLOURS[1], COLOURS[1]]):
        assert np.abs(got[60:, 40:].reshape(-1, 3).mean(axis=0) - want).max() < 12
    # A made frame of the wrong size fails the writer (at the next write or at the end) and leaves nothing.
    with pytest.raises(OutputError, match="120x160x3"):
        with open_writer(tmp_path / "bad.mp4", SIZE, 25) as w:
            w.write(made(COLOURS[0], shape=(10, 10, 3)))
    assert leftovers(tmp_path) == [] and not (tmp_path / "bad.mp4").exists()


def test_progress_bar_only_on_a_terminal(monkeypatch):
    import io

    from fapplayer.output.progress import Progress

    pipe = io.StringIO()
    p = Progress(10, stream=pipe)  # StringIO is not a tty: silent
    p.update(5)
    p.close()
    assert pipe.getvalue() == ""
    tty = io.StringIO()
    p = Progress(10, stream=tty, enabled=True)
    p.update(10)
    p.close()
    text = tty.getvalue()
    assert "10/10" in text and "frames/s" in text and "left" in text and text.endswith("\n")
    line = Progress(100, enabled=True, stream=io.StringIO()).line(25, now=__import__("time").perf_counter())
    assert "25/100" in line and "#" * 7 in line


def test_a_shorter_sequence_replaces_a_longer_one_whole(tmp_path):
    """Issue 16, group 17: a 1-frame sequence over 43 old frames leaves 1 frame, not 1 new + 42 old."""
    from fapplayer.output.video import PngSequenceWriter

    (tmp_path / "notes.txt").write_text("not a frame")
    (tmp_path / "0001.png").write_text("not of the pattern %05d either")
    frame = np.zeros((16, 16, 3), np.uint8)
    with PngSequenceWriter(tmp_path / "%05d.png", (16, 16), 25) as w:
        w.write(frame, 43)
    assert len(list(tmp_path.glob("?????.png"))) == 43
    with PngSequenceWriter(tmp_path / "%05d.png", (16, 16), 25) as w:
        w.write(frame + 9, 1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["00000.png", "0001.png", "notes.txt"]
    assert w.warnings == [f"removed 42 frame(s) of an earlier, longer sequence {tmp_path / '%05d.png'} (numbered 1 and up)"]
