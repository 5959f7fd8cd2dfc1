"""Life in `say`: blinks, gaze, head motion and brow raises, reproducible, on FAPs the speech leaves free."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from fapplayer import speech
from fapplayer.speech import life
from fapplayer.speech.phones import Segment
from fapplayer.stream import FapStream, read_fap, write_fap

pytestmark = pytest.mark.skipif(not speech.available(),
                                reason="eSpeak NG is not installed (libespeak-ng.so.1; `make setup` installs espeak-ng)")

#: About twenty seconds of English at eSpeak NG's normal rate.
TWENTY_SECONDS = ("Good morning. Let me tell you a little about how this face works. It reads a stream of facial "
                  "animation parameters, moves its skin with free form deformation, and draws every frame on the "
                  "processor. When it speaks, the phonemes become visemes, and the lips close on every p, b and m. "
                  "It also blinks, and looks at you now and then.")


@pytest.fixture(scope="module")
def twenty():
    """The twenty-second say stream with life (seed 0), its speech, and the life drawn for it."""
    stream, spoken = speech.text_stream(TWENTY_SECONDS, life=0)
    segments = speech.to_segments(spoken.phones, spoken.alphabet)
    assert 18.0 <= spoken.duration <= 22.0
    return stream, spoken, segments


def life_of(stream) -> dict[int, np.ndarray]:
    return {k: stream.values[:, k - 1] for k in life.LIFE_FAPS}


def head_degrees(stream) -> np.ndarray:
    """(F, 3) head yaw, pitch, roll in degrees."""
    return np.degrees(stream.values[:, [48, 47, 49]] / 1e5)


def test_blinks_in_twenty_seconds_close_the_lids(twenty, face_and_animator):
    stream, spoken, _ = twenty
    face, animator = face_and_animator
    closed = stream.values[:, 18] >= life.BLINK_TOP
    starts = np.flatnonzero(closed & ~np.r_[False, closed[:-1]])
    assert 4 <= len(starts) <= 8, len(starts)
    assert np.array_equal(stream.values[:, 18], stream.values[:, 19])  # both eyes
    irisd0 = face.fapu.IRISD * 1024
    runs = np.split(np.flatnonzero(closed), np.flatnonzero(np.diff(np.flatnonzero(closed)) > 1) + 1)
    middles = [int(r[len(r) // 2]) for r in runs]
    for pose in animator.frames(stream, only=middles):
        for top, bottom in (("3.1", "3.3"), ("3.2", "3.4")):
            gap = np.linalg.norm(pose.feature_point(top) - pose.feature_point(bottom)) / irisd0
            assert gap <= 0.1, (pose.frame_number, top, gap)
    # Each blink lasts 150-300 ms (the lids moving at all), give or take a frame.
    moving = stream.values[:, 18] > 0.5 * life.BLINK_TOP
    for r in runs:
        lo, hi = r[0], r[-1]
        while lo > 0 and stream.values[lo - 1, 18] > 60:
            lo -= 1
        while hi + 1 < stream.n_frames and stream.values[hi + 1, 18] > 60:
            hi += 1
        assert 0.15 - 1.5 / stream.fps <= (hi - lo + 1) / stream.fps <= 0.30 + 1.5 / stream.fps
    assert moving.sum() < 0.1 * stream.n_frames


def test_the_head_turns_a_little_and_the_eyes_keep_the_listener(twenty):
    stream, _, _ = twenty
    head = head_degrees(stream)
    angle = life.head_turn_degrees(head)
    assert 1.0 <= angle.max() <= 5.0, angle.max()
    assert np.ptp(head[:, 0]) >= 1.0  # it turns, not only nods
    # The eyes turn against the head (the gaze is the eyeballs' turn plus the head's).
    eye_yaw = np.degrees(stream.values[:, 22] / 1e5)
    gaze = eye_yaw + head[:, 0]
    looking = np.abs(gaze) <= life.FIXATION_SHIFT + 0.05
    assert looking.mean() > 0.4  # mostly at the listener, within the small shifts
    assert np.abs(gaze).max() >= life.AVERSION_ANGLE[0] * 0.9  # and away at times
    # Brows rise on some accents and rest otherwise.
    brow = stream.values[:, 32]
    assert brow.max() >= life.BROW_RAISE[0] * 0.6 and (brow == 0).mean() > 0.5


def test_lips_still_close_on_every_p_b_m_and_the_video_is_as_long_as_the_audio(twenty, face_and_animator):
    stream, spoken, segments = twenty
    face, animator = face_and_animator
    assert stream.n_frames == math.ceil(spoken.duration * stream.fps - 1e-9)
    bilabials = [p for p in spoken.phones if p.label in ("p", "b", "m")]
    assert len(bilabials) >= 8
    middles = [round(0.5 * (p.start + p.end) * stream.fps) for p in bilabials]
    wanted = sorted({f for m in middles for f in (m - 1, m, m + 1) if 0 <= f < stream.n_frames})
    mns0 = face.fapu.MNS * 1024
    still = speech.speech_stream(segments, stream.fps, duration=spoken.duration)

    def gaps(s):
        return {pose.frame_number: np.linalg.norm(pose.feature_point("2.2") - pose.feature_point("2.3")) / mns0
                for pose in animator.frames(s, only=wanted)}

    alive, mouth_only = gaps(stream), gaps(still)
    for p, m in zip(bilabials, middles):
        near = [f for f in (m - 1, m, m + 1) if f in alive]
        # Life moves the head, not the lips: the closure is the mouth-only stream's, to the micrometre...
        assert max(abs(alive[f] - mouth_only[f]) for f in near) < 1e-6, p
        # ...and the lips meet within a frame of the middle (a 33 ms "p" after "s" leaves 0.05-0.065
        # MNS0, with or without life: the mouth model's, not this).
        assert min(alive[f] for f in near) <= 0.08, p


def test_still_is_the_mouth_alone_and_life_leaves_the_mouth_as_it_was():
    phones = [speech.Phone(label, start, end) for label, start, end in
              [("_", 0, 0.3), ("h", 0.3, 0.36), ("@", 0.36, 0.42), ("l", 0.42, 0.5), ("oU", 0.5, 0.8),
               ("_", 0.8, 1.4), ("m", 1.4, 1.5), ("aI", 1.5, 1.8), ("_", 1.8, 3.0)]]
    still = speech.phones_stream(phones, alphabet="espeak-en")
    alive = speech.phones_stream(phones, alphabet="espeak-en", life=3)
    sent = still.mask.any(axis=0)
    assert not sent[[k - 1 for k in life.LIFE_FAPS]].any()
    np.testing.assert_array_equal(alive.values[:, sent], still.values[:, sent])
    np.testing.assert_array_equal(alive.mask[:, sent], still.mask[:, sent])
    assert alive.mask[:, [k - 1 for k in life.LIFE_FAPS]].all()
    for name, column in still.highlevel.items():
        np.testing.assert_array_equal(alive.highlevel[name], column)


def test_same_seed_same_bytes_other_seed_other_motion(tmp_path):
    # A new process each time, as `fapplayer say --seed N` is: eSpeak NG's output also depends
    # on what the same process synthesised before.
    script = ("import sys; from fapplayer import speech; from fapplayer.stream import write_fap; "
              "s, _ = speech.text_stream(sys.argv[1], life=int(sys.argv[2])); write_fap(s, sys.argv[3])")
    text = "Good morning. Let me tell you a little about how this face works, and then we will see."
    runs = []
    for seed, name in ((7, "a"), (7, "b"), (8, "c")):
        path = tmp_path / f"{name}.fap"
        subprocess.run([sys.executable, "-c", script, text, str(seed), str(path)], check=True)
        runs.append(path.read_bytes())
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]
    a, c = read_fap(tmp_path / "a.fap"), read_fap(tmp_path / "c.fap")
    mouth = [k - 1 for k in speech.MOUTH_FAPS]
    np.testing.assert_array_equal(a.values[:, mouth], c.values[:, mouth])  # the seed draws the life only


def cues(duration: float, vowels=(), pauses=(), accents=()) -> life.Cues:
    return life.Cues(duration, tuple(vowels), tuple(pauses), tuple(accents))


def test_no_blink_over_a_long_vowel_and_more_at_phrase_ends():
    long_vowels = [(2.0 + 4.0 * k, 2.6 + 4.0 * k) for k in range(15)]
    pauses = [(3.5 + 4.0 * k, 3.9 + 4.0 * k) for k in range(15)]
    spoken = cues(60.0, long_vowels, pauses)
    starts, at_ends = [], 0
    for seed in range(40):
        rng = np.random.Generator(np.random.PCG64(seed))
        times = life.blink_times(spoken, rng)
        assert life.BLINK_RATE_RANGE[0] - 1 <= len(times) <= life.BLINK_RATE_RANGE[1] + 1
        for t in times:
            assert not any(t < b and t + life.BLINK_DURATION[1] > a for a, b in long_vowels), (seed, t)
            at_ends += any(a <= t <= a + 0.2 for a, _ in pauses)
        starts += times
    # The 0.2 s after each phrase's end are 5 % of the time; they hold far more of the blinks.
    assert at_ends / len(starts) > 0.3


def test_the_head_rests_in_a_long_pause_no_sway():
    # Speech, four seconds of silence, speech: in the middle of the silence nothing moves.
    segments = [Segment(11, 0.2, 0.5, "e"), Segment(1, 0.5, 0.6, "m"), Segment(10, 0.6, 1.2, "A:"),
                Segment(0, 1.2, 5.2, "_"), Segment(12, 5.2, 5.6, "i"), Segment(3, 5.6, 5.7, "t"),
                Segment(13, 5.7, 6.2, "O")]
    fps = 25.0
    stream = speech.speech_stream(segments, fps, duration=6.5)
    alive, drawn = life.add_life(stream, life.speech_cues(segments, 6.5), seed=1)
    head = head_degrees(alive)
    quiet = slice(int(2.8 * fps), int(3.8 * fps))
    assert np.abs(np.diff(head[quiet], axis=0)).max() < 0.02
    assert np.abs(head[quiet]).max() < 2.0


def test_life_leaves_a_head_the_stream_turns_itself_and_the_eyes_follow_it():
    n, fps = 100, 25.0
    values = np.zeros((n, 68))
    values[:, 48] = np.linspace(0, 5000, n)  # head_yaw, AU
    mask = np.zeros((n, 68), bool)
    mask[:, 48] = True
    stream = FapStream.from_values(values, mask=mask, fps=fps)
    alive, _ = life.add_life(stream, cues(n / fps), seed=0)
    np.testing.assert_array_equal(alive.values[:, 48], values[:, 48])
    assert not alive.mask[:, 47].any() and not alive.mask[:, 49].any()  # the head is the stream's
    assert alive.mask[:, 18].all() and alive.mask[:, 22].all()
    # Eyeball yaw compensates the stream's own turn (the gaze stays within the small shifts).
    gaze = np.degrees((alive.values[:, 22] + alive.values[:, 48]) / 1e5)
    assert np.abs(gaze).max() <= life.FIXATION_SHIFT + 0.05


def test_prosody_measures_pitch_and_loudness():
    rate = 22050
    t = np.arange(rate) / rate
    tone = (0.3 * np.sin(2 * np.pi * 150.0 * t) * 32767).astype("<i2")
    samples = np.concatenate([np.zeros(rate // 2, "<i2"), tone]).tobytes()
    prosody = life.Prosody(rate)
    for k in range(0, len(samples), 4410):  # in buffers, as eSpeak NG hands them
        prosody.feed(samples[k:k + 4410])
    times, energy, f0 = prosody.tracks()
    silent, sounding = times < 0.45, (times > 0.6) & (times < 1.4)
    assert np.isnan(f0[silent]).all()
    assert np.nanmedian(f0[sounding]) == pytest.approx(150.0, rel=0.02)
    assert energy[sounding].mean() > energy[silent].mean() + 40


def test_visemes_life_is_off_by_default(tmp_path, capsys):
    from fapplayer.cli import main

    timings = tmp_path / "t.pho"
    timings.write_text("_ 200\np 80\na 200\np 80\na 300\n_ 900\nm 90\ni 250\n_ 400\n")
    assert main(["visemes", str(timings), "-o", str(tmp_path / "off.fap"), "--quiet"]) == 0
    assert main(["visemes", str(timings), "-o", str(tmp_path / "on.fap"), "--life", "--seed", "2", "--quiet"]) == 0
    off, on = read_fap(tmp_path / "off.fap"), read_fap(tmp_path / "on.fap")
    life_columns = [k - 1 for k in life.LIFE_FAPS]
    assert not off.mask[:, life_columns].any() and on.mask[:, life_columns].all()
    assert on.warnings == [] and off.warnings == []
    write_fap(on, tmp_path / "again.fap")
    assert (tmp_path / "again.fap").read_bytes() == (tmp_path / "on.fap").read_bytes()


def test_life_combines_with_an_expression_and_reads_back_without_warnings(tmp_path, face_and_animator):
    face, animator = face_and_animator
    stream, _ = speech.text_stream("Good morning. Let me tell you a little about how this face works. "
                                   "It reads a stream and draws every frame.", expression=(1, 0.6), life=4)
    assert stream.mask[:, 1].all() and stream.mask[:, 18].all()  # FAP 2 held, lids sent
    closed = np.flatnonzero(stream.values[:, 18] >= life.BLINK_TOP)
    assert len(closed)
    irisd0 = face.fapu.IRISD * 1024
    for pose in animator.frames(stream, only=closed[:3]):
        assert np.linalg.norm(pose.feature_point("3.1") - pose.feature_point("3.3")) / irisd0 <= 0.1
    write_fap(stream, tmp_path / "joy.fap")
    back = read_fap(tmp_path / "joy.fap")
    assert back.warnings == []
    np.testing.assert_array_equal(back.values, stream.values)
