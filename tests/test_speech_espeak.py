"""Speech from text through eSpeak NG: timings, lip closure, the written stream, `fapplayer say`."""
from __future__ import annotations

import subprocess
import tracemalloc
import wave

import numpy as np
import pytest

from fapplayer import cli, speech
from fapplayer.errors import SpeechError
from fapplayer.render import Renderer
from fapplayer.stream import read_fap, write_fap

pytestmark = pytest.mark.skipif(not speech.available(),
                                reason="eSpeak NG is not installed (libespeak-ng.so.1; `make setup` installs espeak-ng)")

PAUSES = {"_"}


def mns0(face) -> float:
    """The face's mouth-nose separation (1024 MNS units)."""
    return face.fapu.MNS * 1024


def test_phoneme_times_are_monotone_and_end_with_the_audio(tmp_path):
    wav = tmp_path / "s.wav"
    spoken = speech.synthesize("The quick brown fox jumps over the lazy dog, twice.", wav)
    times = [t for t, _ in spoken.events]
    assert len(times) > 30 and np.all(np.diff(times) >= 0)
    phones = spoken.phones
    assert phones[0].start == 0.0 and all(a.end == b.start for a, b in zip(phones, phones[1:]))
    assert all(p.end > p.start for p in phones)
    # The last phoneme (eSpeak NG's closing pause) and the end of the last clause are at the end of the audio.
    assert 0 <= spoken.duration - times[-1] <= 0.050
    assert 0 <= spoken.duration - spoken.clause_ends[-1] <= 0.050
    last_sound = [p for p in phones if p.label not in PAUSES][-1]
    assert spoken.duration - last_sound.end <= 0.150  # what follows it is the full stop's pause
    with wave.open(str(wav)) as w:
        assert w.getnframes() == spoken.n_samples and w.getframerate() == spoken.sample_rate
    assert spoken.alphabet == "espeak-en" and spoken.language == "en-us"


def test_rate_changes_the_timings():
    slow = speech.synthesize("Peter bought a map of the town.", rate=120)
    fast = speech.synthesize("Peter bought a map of the town.", rate=300)
    assert fast.duration < 0.7 * slow.duration


@pytest.mark.parametrize("voice", ["de", "fr", "es"])
def test_other_languages_come_as_ipa_and_all_map_to_visemes(voice):
    stream, spoken = speech.text_stream("Bonjour Peter, hallo Maria, hola amigo, merci beaucoup.", voice=voice)
    # Every phoneme is in the table; the only warning is eSpeak NG's own switch to English
    # (French reads "Peter" as English), which names the word.
    assert spoken.alphabet == "ipa"
    assert [w for w in stream.warnings if "Peter" not in w] == []


def test_bilabials_close_the_lips_in_the_middle_of_every_p_b_m(face_and_animator):
    face, animator = face_and_animator
    stream, spoken = speech.text_stream("Peter bought a map.")
    gaps = np.array([np.linalg.norm(pose.feature_point("2.2") - pose.feature_point("2.3"))
                     for pose in animator.frames(stream)]) / mns0(face)
    bilabials = [p for p in spoken.phones if p.label in ("p", "b", "m")]
    assert [p.label for p in bilabials] == ["p", "b", "m", "p"]
    for p in bilabials:
        middle = round(0.5 * (p.start + p.end) * stream.fps)
        near = gaps[max(middle - 1, 0):middle + 2]
        assert near.min() <= 0.05, (p, near)
    assert gaps.max() > 0.3  # and the mouth opens on the vowels


def test_labiodentals_put_the_lower_lip_to_the_upper_teeth(face_and_animator):
    face, animator = face_and_animator
    if "9.10" not in face.feature_points:
        pytest.skip(f"face {face.name!r} has no feature point 9.10 (upper teeth)")
    stream, spoken = speech.text_stream("Five very fine vans.")
    poses = [(pose.feature_point("2.3"), pose.feature_point("9.10")) for pose in animator.frames(stream)]
    distance = np.array([np.linalg.norm(lip - teeth) for lip, teeth in poses]) / mns0(face)
    labiodentals = [p for p in spoken.phones if p.label in ("f", "v")]
    assert len(labiodentals) == 5  # five very: f, v v
    for p in labiodentals:
        middle = round(0.5 * (p.start + p.end) * stream.fps)
        assert distance[max(middle - 1, 0):middle + 2].min() <= 0.1, p


def test_written_stream_reads_back_identically_without_warnings(tmp_path):
    stream, _ = speech.text_stream("Hello world, this is a talking head.", expression=(1, 0.6))
    path = tmp_path / "s.fap"
    write_fap(stream, path)
    back = read_fap(path)
    assert back.warnings == []
    assert back.fps == stream.fps and back.n_frames == stream.n_frames
    np.testing.assert_array_equal(back.frame_numbers, stream.frame_numbers)
    np.testing.assert_array_equal(back.mask, stream.mask)
    np.testing.assert_array_equal(back.values, stream.values)
    for name, column in stream.highlevel.items():
        np.testing.assert_array_equal(back.highlevel[name], column, err_msg=name)
    mask_line, value_line = path.read_text().splitlines()[1:3]
    assert len(mask_line.split()) == 68
    low = int(stream.mask[0, 2:].sum())
    assert len(value_line.split()) == 1 + 4 + 6 + low  # frame number, FAP 1 (4 fields), FAP 2 (6), low level


def test_empty_text_is_a_clear_error(capsys):
    for text in ("", "   \n"):
        with pytest.raises(SpeechError, match="nothing to say: the text is empty"):
            speech.synthesize(text)
    assert cli.main(["say", "", "-o", "never.mp4"]) == 2
    assert capsys.readouterr().err == "error: nothing to say: the text is empty\n"
    with pytest.raises(SpeechError, match="no voice or language 'xx-nowhere'"):
        speech.synthesize("hello", voice="xx-nowhere")


def test_2000_words_stream_with_flat_memory(tmp_path, monkeypatch, face_and_animator):
    face, _ = face_and_animator
    words = "peter bought a map of five very fine vans and the quick brown fox jumps over the lazy dog".split()
    text = " ".join(words[k % len(words)] for k in range(2000))
    wav = tmp_path / "long.wav"
    tracemalloc.start()
    try:
        stream, spoken = speech.text_stream(text, wav)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert spoken.duration > 400 and wav.stat().st_size == 44 + 2 * spoken.n_samples
    # The samples went to the file as they came: the peak is a few copies of the (frames x 68)
    # FAP table plus a fixed working set, not the audio (2 bytes a sample).
    # (Measured: 26.6 MB for 539 s of speech, 13,480 frames; the audio is 23.8 MB.)
    table = stream.n_frames * 68 * 8
    assert peak < 3 * table + 10e6 < 3 * table + 2 * spoken.n_samples

    # Rendering the whole stream: traced memory between frames stays flat (a frame of 160x120
    # is 57.6 kB: 80 frames held would be 4.6 MB). Stopped after 100 frames: no file left.
    seen: list[int] = []
    submit = Renderer.draw  # where play's frames are drawn (Renderer.drawings)

    class Enough(Exception):
        pass

    def counting_submit(self, *args, **kwargs):
        seen.append(tracemalloc.get_traced_memory()[0])
        if len(seen) == 100:
            raise Enough
        return submit(self, *args, **kwargs)

    monkeypatch.setattr(Renderer, "draw", counting_submit)
    from fapplayer.play.player import play

    out = tmp_path / "long.mp4"
    tracemalloc.start()
    try:
        with pytest.raises(Enough):
            play(stream, out, face=face, audio=wav, size=(160, 120), progress=False)
    finally:
        tracemalloc.stop()
    assert len(seen) == 100 and seen[-1] - seen[20] < 2e6, (seen[20], seen[-1])
    assert list(tmp_path.iterdir()) == [wav]


def test_say_makes_a_video_with_the_speech_as_long_as_the_audio(tmp_path, capsys):
    from imageio_ffmpeg import get_ffmpeg_exe

    from fapplayer.output.video import audio_duration

    out, fap, wav = tmp_path / "say.mp4", tmp_path / "say.fap", tmp_path / "say.wav"
    assert cli.main(["say", "Peter bought a map.", "-o", str(out), "--size", "160x120", "--fap", str(fap),
                     "--wav", str(wav), "--expression", "joy:0.5", "--rate", "200"]) == 0
    err = capsys.readouterr().err
    assert "warning" not in err and "wrote" in err
    stream = read_fap(fap)
    assert stream.warnings == [] and stream.mask[:, 1].all()
    seconds = audio_duration(wav)
    assert abs(stream.n_frames / stream.fps - seconds) <= 1 / stream.fps
    probe = subprocess.run([get_ffmpeg_exe(), "-hide_banner", "-i", str(out)], capture_output=True, text=True)
    assert "Audio: aac" in probe.stderr and "Video: h264" in probe.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["say.fap", "say.mp4", "say.wav"]


def test_say_refuses_one_file_for_two_outputs(tmp_path, capsys):
    out = tmp_path / "x.mp4"
    assert cli.main(["say", "hello", "-o", str(out), "--wav", str(out)]) == 2
    assert "are one file" in capsys.readouterr().err and not out.exists()
