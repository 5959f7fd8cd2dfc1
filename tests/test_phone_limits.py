"""Phoneme files are bounded like streams (issue 28, group 6): the length cap of play (10x the speech,
--max-seconds), and a cost linear in the file (benchmarks/bench_visemes.py times a 1 MB .pho)."""
from __future__ import annotations


import pytest

from fapplayer.cli import main

TEXTGRID = """File type = "ooTextFile"
Object class = "TextGrid"
xmin = {lo}
xmax = {hi}
tiers? <exists>
size = 1
item []:
    item [1]:
        class = "IntervalTier"
        name = "phones"
        xmin = {lo}
        xmax = {hi}
        intervals: size = 2
        intervals [1]:
            xmin = {lo}
            xmax = {mid}
            text = "a"
        intervals [2]:
            xmin = {mid}
            xmax = {hi}
            text = "b"
"""


def one_error(argv, capsys) -> str:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, (code, err)
    return err


@pytest.mark.parametrize("name, text", [
    ("huge.pho", "_ 50\na 1e12\n_ 50\n"),  # 1e12 ms: 186 GiB of frames
    ("many.pho", "a 1e300\n" * 3),  # their sum overflows to inf
    ("huge.TextGrid", TEXTGRID.format(lo=0, mid=1, hi=1e6)),  # 1e6 s
])
def test_a_phoneme_file_beyond_the_length_cap_is_one_error(tmp_path, capsys, name, text):
    path = tmp_path / name
    path.write_text(text)
    err = one_error(["visemes", path, "-o", tmp_path / "out.fap"], capsys)
    assert "beyond the limit" in err and "--max-seconds" in err
    assert list(tmp_path.iterdir()) == [path]


def test_max_seconds_allows_more(tmp_path, capsys):
    path = tmp_path / "long.pho"
    path.write_text("a 100\n_ 100000\nb 100\n")  # a 100 s pause: 2.2 s of speech counted, 22 s allowed... at least 60
    one_error(["visemes", path, "-o", tmp_path / "out.fap"], capsys)
    assert main(["visemes", str(path), "-o", str(tmp_path / "out.fap"), "--max-seconds", "200", "--quiet"]) == 0
    from fapplayer.stream import read_fap

    assert read_fap(tmp_path / "out.fap").n_frames == 2505


def test_times_before_zero_are_one_error(tmp_path, capsys):
    path = tmp_path / "neg.TextGrid"
    path.write_text(TEXTGRID.format(lo=-5, mid=-3, hi=-1))
    assert "from 0 on" in one_error(["visemes", path, "-o", tmp_path / "out.fap"], capsys)


def test_a_long_label_costs_linear_lookups(monkeypatch):
    """One label of n IPA characters: at most n x the longest table entry lookups (it was about n^2 / 2)."""
    from fapplayer.speech import phones

    class Counting(dict):
        calls = 0

        def get(self, key, default=None):
            Counting.calls += 1
            return super().get(key, default)

    monkeypatch.setattr(phones, "TABLE", Counting(phones.TABLE))
    label = ("ʃtʁaɪ" * 1000)[:4000]
    assert phones.lookup(label, "ipa") is not None
    longest = max(len(p) for a, p in phones.TABLE if a == "ipa")
    assert Counting.calls <= 2 + len(label) * longest, Counting.calls
