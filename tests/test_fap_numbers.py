"""The animation's FAP names are the standard's numbers (one source: mpeg4's table)."""
from __future__ import annotations

import pytest

from fapplayer.animate import fap_numbers
from fapplayer.mpeg4 import FAPS


def test_every_named_constant_is_the_fap_of_that_name():
    named = {k: v for k, v in vars(fap_numbers).items() if k.isupper() and isinstance(v, int)}
    assert len(named) >= 20
    for name, number in named.items():
        assert FAPS[number - 1].name == name.lower(), name
    assert fap_numbers.OPEN_JAW == 3 and fap_numbers.HEAD_ROLL == 50  # ISO/IEC 14496-2 table C-1
    left = fap_numbers.EYE_FAPS["l"]
    assert [FAPS[k - 1].name for k in (left.yaw, left.pitch, left.thrust, left.dilate)] == [
        "yaw_l_eyeball", "pitch_l_eyeball", "thrust_l_eyeball", "dilate_l_pupil"]


def test_an_unknown_name_is_an_error():
    with pytest.raises(KeyError, match="no FAP is named"):
        fap_numbers.fap_number("open_jaws")
