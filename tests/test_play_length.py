"""What `play` will and will not render: frame rates, the timeline, the output's length (issue 16, groups 3, 4, 14)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import cli_error

from fapplayer.stream.timing import hold_counts
from fapplayer.stream import parse_fap

STREAM = str(Path(__file__).resolve().parents[1] / "streams" / "expressions.fap")




@pytest.mark.parametrize("fps", ["nan", "inf", "-inf", "0", "-25", "1e9", "1e-9"])
def test_absurd_fps_is_refused_before_any_work(tmp_path, capsys, fps):
    err = cli_error(["play", STREAM, "-o", str(tmp_path / "x.mp4"), f"--fps={fps}", "--quiet"], capsys)
    assert "--fps must be 0.1 to 1000 fps" in err
    assert list(tmp_path.iterdir()) == []


def _stream_text(numbers, fps="25") -> str:
    mask = " ".join(["0", "0", "1"] + ["0"] * 65)
    lines = [f"2.1 test {fps} {len(numbers)}"]
    for k, n in enumerate(numbers):
        lines += [mask, f"{n} {10 * k}"]
    return "\n".join(lines) + "\n"


def test_a_stream_at_a_billionth_of_a_frame_per_second_is_named_as_such(tmp_path, capsys):
    s = tmp_path / "slow.fap"
    s.write_text(_stream_text(range(43), fps="1e-9"))
    err = cli_error(["play", str(s), "-o", str(tmp_path / "x.mp4"), "--quiet"], capsys)
    assert str(s) in err and "the stream's frame rate must be 0.1 to 1000 fps, found 1e-09" in err


@pytest.mark.parametrize("first", [100, 2 ** 40, -100])
def test_the_timeline_starts_at_the_first_frame_so_info_and_play_agree(first, capsys):
    s = parse_fap(_stream_text(range(first, first + 43)), source="s.fap")
    assert s.duration == pytest.approx(1.72)
    assert hold_counts(s.frame_times(), 25.0, 1 / 25).sum() == 43  # what play writes: 1.72 s
    assert s.frame_times()[0] == 0 and s.frame_times()[-1] == pytest.approx(42 / 25)
    assert any("timeline starts at the first frame" in w for w in s.warnings)


def test_a_video_far_longer_than_its_stream_is_refused_unless_allowed(tmp_path, capsys):
    from fapplayer.stream.timing import check_length, length_limit

    s = tmp_path / "gap.fap"
    s.write_text(_stream_text(list(range(42)) + [2 ** 40]))
    err = cli_error(["play", str(s), "-o", str(tmp_path / "x.mp4"), "--quiet"], capsys)
    assert "the video would last 4.39805e+10 s" in err and "--max-seconds" in err
    assert list(tmp_path.iterdir()) == [s]
    err = cli_error(["play", STREAM, "-o", str(tmp_path / "x.mp4"), "--quiet", "--max-seconds", "2"], capsys)
    assert "beyond the limit of 2 s" in err
    stream = parse_fap(s.read_text())
    assert length_limit(stream) == 60.0
    check_length(stream, 3600.0, max_seconds=float("inf"))  # allowed when asked for
    assert length_limit(parse_fap(_stream_text(range(1000)))) == 400.0  # 10 x 40 s


def test_backwards_frame_numbers_are_played_in_order_with_a_warning(capsys):
    s = parse_fap(_stream_text(range(42, -1, -1)), source="back.fap")
    assert list(s.frame_numbers) == list(range(43))
    assert s.values[0, 2] == 420 and s.values[-1, 2] == 0  # the line numbered 0 came last
    assert s.duration == pytest.approx(1.72) and s.summary()["duration_s"] > 0
    assert hold_counts(s.frame_times(), 25.0, 1 / 25).sum() == 43
    assert any("go back (42 then 41 at line 5): the frames are played in frame-number order" in w
               for w in s.warnings)
    mixed = parse_fap(_stream_text([0, 1, 5, 3, 3, 4]), source="m.fap")
    assert list(mixed.frame_numbers) == [0, 1, 3, 3, 4, 5]
    assert list(mixed.values[:, 2]) == [0, 10, 30, 40, 50, 20]  # repeats keep their file order
    assert any("frame numbers repeat (3 again" in w for w in mixed.warnings)
    with pytest.raises(ValueError, match="must not decrease"):
        from fapplayer.stream import FapStream

        FapStream.from_values(np.zeros((2, 68)), frame_numbers=[1, 0])
