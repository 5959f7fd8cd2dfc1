"""Demonstration streams: what they contain, and that the committed files are what the code writes."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fapplayer.stream.demo import STREAMS, demo_stream, expression_stream, viseme_stream, write_demo_streams
from fapplayer.stream import read_fap

STREAM_DIR = Path(__file__).resolve().parents[1] / "streams"


def test_expression_stream_ramps_each_expression_up_to_63_and_back():
    s = expression_stream()
    hl = s.highlevel
    assert s.mask[:, 1].all() and not s.mask[:, 0].any() and not s.mask[:, 2:].any()
    for e in range(1, 7):
        frames = np.flatnonzero(hl["expression_select1"] == e)
        run = hl["expression_intensity1"][frames]
        assert np.all(np.diff(frames) == 1), "one contiguous run per expression"
        assert run[0] == 0 and run.max() == 63 and run[-1] == 0
        peak = np.argmax(run)
        assert np.all(np.diff(run[: peak + 1]) >= 0) and np.all(np.diff(run[peak:]) <= 0)


def test_viseme_stream_shows_every_viseme_blended_from_the_previous():
    s = viseme_stream()
    hl = s.highlevel
    assert s.mask[:, 0].all() and not s.mask[:, 1:].any()
    shown = hl["viseme_select1"][hl["viseme_blend"] == 63]
    assert set(shown) == set(range(15))
    changes = np.flatnonzero(np.diff(hl["viseme_select1"])) + 1
    for i in changes:
        assert hl["viseme_select2"][i] == hl["viseme_select1"][i - 1] and hl["viseme_blend"][i] == 0


def test_demo_stream_combines_visemes_expressions_and_low_level():
    s = demo_stream()
    assert s.fps == 25 and 3.0 <= s.duration <= 15.0
    hl = s.highlevel
    assert set(hl["expression_select1"]) >= {1, 6, 2} and hl["expression_intensity2"].max() > 0
    assert len(set(hl["viseme_select1"])) >= 8
    held = s.held_values()
    assert held[:, 18].max() == 1024, "the eyes blink shut"
    assert np.abs(held[:, 48]).max() > 0 and np.abs(held[:, 22]).max() > 0


@pytest.mark.parametrize("name", list(STREAMS))
def test_committed_stream_equals_what_the_code_writes(tmp_path, name):
    write_demo_streams(tmp_path)
    committed = STREAM_DIR / name
    assert committed.exists(), f"run `python -m fapplayer.stream.demo` to write {committed}"
    assert committed.read_bytes() == (tmp_path / name).read_bytes()
    back = read_fap(committed)
    made = STREAMS[name]()
    assert not back.warnings
    np.testing.assert_array_equal(back.held_values(), made.held_values())
    for key, col in made.held_highlevel().items():
        np.testing.assert_array_equal(back.held_highlevel()[key], col, err_msg=key)
