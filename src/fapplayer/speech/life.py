"""Life for a speaking face: blinks, gaze shifts, head motion and brow raises that follow the speech.

A face that only moves its mouth reads as a puppet. `add_life` adds, on the FAPs a stream does
not already send, what a speaker's face does besides articulating, timed by the speech:

- blinks (FAPs 19-22): a renewal process of about BLINK_RATE a minute whose blinks move to the
  end of a phrase when one is near (PHRASE_END_PULL, with probability PHRASE_END_BLINK), so
  that more fall at phrase ends; none while a long vowel is held (LONG_VOWEL): a blink due
  then waits for the vowel's end. The count over a clip is
  kept within BLINK_RATE_RANGE. A blink lasts BLINK_DURATION; the lids close fast, stay shut
  over a plateau long enough for a frame to show it (a third of the blink, at least 1.2
  frames) and open more slowly. The top lids are sent BLINK_TOP, the bottom ones BLINK_BOTTOM
  (IRISD units, the standard's whole range for the top lid): more than any face needs, since
  the player stops closing lids where they meet (fapplayer.animate);
- gaze (FAPs 23-26): the speaker looks at the listener (the camera), with small shifts
  (FIXATION_SHIFT) every FIXATION_INTERVAL; at the start of a phrase it may look away
  (GAZE_AVERSION, AVERSION_ANGLE) and comes back before the phrase ends. Saccades last
  SACCADE_BASE + SACCADE_SLOPE x amplitude (the main sequence). The eyes keep their target while
  the head turns (the vestibulo-ocular reflex: eyeball FAPs are the gaze less the head's turn),
  and the upper lids follow the eyes' pitch (LID_FOLLOW);
- head motion (FAPs 48-50): a posture per phrase (yaw, pitch, roll drawn once per phrase,
  reached in POSTURE_TRANSITION) and a nod on every accented syllable, as large as the accent
  is strong (NOD), sometimes with a small turn; everything within HEAD_MAX of rest. There is no
  oscillator anywhere: the head moves when the voice gives it reason to, and rests otherwise;
- brow raises (FAPs 31-36) on some of the accents whose pitch stands out (BROW_PITCH_Z,
  BROW_CHANCE), at most one every BROW_GAP.

Accents come from the audio when there is one (`Prosody` measures energy and pitch of the
samples as eSpeak NG writes them): a vowel's score is a robust z-score of its pitch peak,
its loudness and its length. Without audio (phoneme timing files) the loudness is the jaw
opening of the vowel's viseme and there is no pitch. docs/speech.md gives the sources of the
numbers.

Everything is in FAPU units and angles, so the stream is the same for every face. The random
draws come from numpy's PCG64 seeded by `seed`, one child generator per kind of motion: the same
speech and seed give the same values, byte for byte.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import SpeechError
from ..geometry import rotation_angle, smoothstep
from ..mpeg4 import FAPS
from ..mpeg4.faps import head_rotations
from ..mpeg4.fapu import AU
from ..mpeg4.profiles import VISEME_TABLE
from ..stream import FapStream
from .phones import SILENCE, Segment

# ------------------------------------------------------------------------------- parameters
BLINK_RATE = 17.5  # per minute, spontaneous blinks of a speaker (with those at phrase ends)
BLINK_RATE_RANGE = (15.0, 20.0)  # per minute: the count over a clip is kept within it
BLINK_SHAPE = 4.0  # gamma shape of the intervals between blinks (regular, not Poisson)
BLINK_MIN_GAP = 1.0  # s between two blinks at least
BLINK_DURATION = (0.15, 0.30)  # s, drawn uniformly
BLINK_CLOSING = 0.35  # of the ramps' time, the closing (the rest is the slower opening)
BLINK_PLATEAU = 1.0 / 3.0  # of a blink, held shut (at least BLINK_PLATEAU_FRAMES)
BLINK_PLATEAU_FRAMES = 1.2
BLINK_TOP = 1080.0  # IRISD units sent to the top lids (the standard's range ends there)
BLINK_BOTTOM = 200.0  # IRISD units to the bottom lids (they rise a little)
PHRASE_END_BLINK = 0.8  # probability that a blink due near a phrase end moves to it
PHRASE_END_PULL = 1.0  # s: how near
PHRASE_END_DELAY = (0.0, 0.15)  # s after the last sound of the phrase
PAUSE = 0.25  # s of silence that ends a phrase
LONG_VOWEL = 0.18  # s: no blink over a vowel held this long

FIXATION_INTERVAL = (0.6, 2.0)  # s between small gaze shifts while looking at the listener
FIXATION_SHIFT = 1.0  # degrees, at most, round the listener's face
GAZE_AVERSION = 0.55  # probability of looking away at the start of a phrase
AVERSION_ANGLE = (3.0, 8.0)  # degrees
AVERSION_HOLD = (0.8, 2.5)  # s looking away, at most (back at the listener before the phrase ends)
SACCADE_BASE, SACCADE_SLOPE = 0.021, 0.0022  # s, s per degree
LID_FOLLOW = 0.8  # of the eyeball's pitch that the upper lids follow

POSTURE_SPREAD = (1.6, 0.7, 0.8)  # degrees, standard deviation of a phrase's yaw, pitch, roll
POSTURE_TRANSITION = 0.7  # s
POSTURE_REST = 1.0  # s of pause after which the head drifts back towards rest
NOD = 1.2  # degrees of head pitch for the strongest accent
NOD_SPAN = (-0.12, 0.38)  # s around the accented vowel's start: the nod's extent
NOD_TURN = (0.35, 0.6)  # probability of a small turn with a nod, its size (degrees)
HEAD_MAX = 4.5  # degrees from rest, at most

ACCENT_Z = 0.5  # a vowel whose score passes this is accented
ACCENT_GAP = 0.30  # s between accents at least
BROW_PITCH_Z = 1.5  # pitch z-score of an accent that may raise the brows (score, without pitch: 1.2)
BROW_CHANCE = 0.6  # probability that such an accent does
BROW_GAP = 2.0  # s
BROW_RAISE = (60.0, 110.0)  # ENS units at the middle of the brow, drawn
BROW_SHAPE = (0.12, 0.15, 0.35)  # s rising, held, falling
BROW_SHARES = {31: 0.8, 32: 0.8, 33: 1.0, 34: 1.0, 35: 0.7, 36: 0.7}

AU_PER_DEGREE = math.pi / 180.0 * 1e5
#: FAPs life may send.
LIFE_FAPS = (19, 20, 21, 22, 23, 24, 25, 26, 31, 32, 33, 34, 35, 36, 48, 49, 50)


# ---------------------------------------------------------------------------------- prosody
class Prosody:
    """Energy and pitch of 16-bit mono samples, measured as they come (flat memory).

    Every HOP seconds a WINDOW of samples gives its loudness (dB of the RMS) and, when its
    normalised autocorrelation peaks above VOICING between 60 and 400 Hz, its pitch.
    """

    HOP, WINDOW, VOICING = 0.010, 0.040, 0.45
    F0_RANGE = (60.0, 400.0)

    def __init__(self, sample_rate: int):
        self.sample_rate = int(sample_rate)
        self.hop = max(1, int(round(self.HOP * sample_rate)))
        self.window = int(round(self.WINDOW * sample_rate))
        self._pending = np.zeros(0, np.float32)
        self._energy: list[np.ndarray] = []
        self._f0: list[np.ndarray] = []
        self._lags = (int(sample_rate / self.F0_RANGE[1]), int(math.ceil(sample_rate / self.F0_RANGE[0])))
        self._fft = 1 << int(math.ceil(math.log2(2 * self.window)))

    def feed(self, data: bytes) -> None:
        """Take the next samples (little-endian int16)."""
        x = np.frombuffer(data, "<i2").astype(np.float32) / 32768.0
        buf = np.concatenate([self._pending, x])
        if len(buf) < self.window:
            self._pending = buf
            return
        n = 1 + (len(buf) - self.window) // self.hop
        frames = np.lib.stride_tricks.sliding_window_view(buf, self.window)[:: self.hop][:n]
        self._measure(frames)
        self._pending = buf[n * self.hop:].copy()

    def _measure(self, frames: np.ndarray) -> None:
        rms = np.sqrt(np.mean(np.square(frames), axis=1))
        self._energy.append(20.0 * np.log10(rms + 1e-6))
        centred = (frames - frames.mean(axis=1, keepdims=True)) * np.hanning(self.window)
        spectrum = np.fft.rfft(centred, self._fft, axis=1)
        ac = np.fft.irfft(np.abs(spectrum) ** 2, self._fft, axis=1)[:, : self.window]
        lo, hi = self._lags
        peak = lo + np.argmax(ac[:, lo:hi], axis=1)
        strength = ac[np.arange(len(ac)), peak] / np.maximum(ac[:, 0], 1e-12)
        voiced = (strength > self.VOICING) & (rms > 0.01)
        self._f0.append(np.where(voiced, self.sample_rate / peak, np.nan))

    def tracks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times at the windows' centres in s, energy in dB, pitch in Hz or NaN when unvoiced)."""
        energy = np.concatenate(self._energy) if self._energy else np.zeros(0)
        f0 = np.concatenate(self._f0) if self._f0 else np.zeros(0)
        times = (np.arange(len(energy)) * self.hop + 0.5 * self.window) / self.sample_rate
        return times, energy, f0


# ------------------------------------------------------------------------------------- cues
@dataclass(frozen=True)
class Accent:
    """An accented syllable: the start of its vowel (s), strength 0..1, and whether its pitch stands out."""

    time: float
    strength: float
    high: bool


@dataclass(frozen=True)
class Cues:
    """What the life model follows in the speech (times in seconds)."""

    duration: float
    vowels: tuple[tuple[float, float], ...]  # vowel nuclei (start, end)
    pauses: tuple[tuple[float, float], ...]  # silences of PAUSE or more (start, end)
    accents: tuple[Accent, ...]

    @property
    def phrases(self) -> list[tuple[float, float]]:
        """Spans of speech between pauses (start, end)."""
        out, t = [], 0.0
        for a, b in self.pauses:
            if a > t + 1e-6:
                out.append((t, a))
            t = b
        if self.duration > t + 1e-6:
            out.append((t, self.duration))
        return out


def _robust_z(x: np.ndarray) -> np.ndarray:
    ok = np.isfinite(x)
    if ok.sum() < 2:
        return np.zeros_like(x)
    median = np.median(x[ok])
    spread = 1.4826 * np.median(np.abs(x[ok] - median))
    if spread <= 1e-9:
        spread = np.std(x[ok]) or 1.0
    return np.where(ok, (x - median) / spread, 0.0)


def speech_cues(segments: Sequence[Segment], duration: float, *, clause_ends: Iterable[float] = (),
                prosody: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> Cues:
    """Vowels, pauses and accents of the speech (prosody: `Prosody.tracks()` of its audio, if any)."""
    segs = sorted(segments, key=lambda s: s.start)
    vowels: list[tuple[float, float, str]] = []
    for s in segs:
        if s.viseme < 10:
            continue
        if vowels and abs(vowels[-1][1] - s.start) < 1e-9 and vowels[-1][2] == s.label:
            vowels[-1] = (vowels[-1][0], s.end, s.label)  # the second half of a diphthong
        else:
            vowels.append((s.start, s.end, s.label))
    nuclei = [(a, b) for a, b, _ in vowels]
    # Pauses: silence of PAUSE or more, and the ends of clauses eSpeak NG reports.
    sounds = sorted((s.start, s.end) for s in segs if s.viseme != SILENCE and s.end > s.start)
    pauses, t = [], 0.0
    for a, b in sounds:
        if a - t >= PAUSE:
            pauses.append((t, a))
        t = max(t, b)
    if duration - t >= PAUSE:
        pauses.append((t, duration))
    for end in clause_ends:
        if not any(a - 0.05 <= end <= b + 0.05 for a, b in pauses) and 0 < end < duration - 0.05:
            pauses.append((end, end))  # a clause boundary without a long silence: a phrase end all the same
    pauses.sort()
    return Cues(duration, tuple(nuclei), tuple(pauses), tuple(_accents(segs, nuclei, prosody)))


def _accents(segs, nuclei, prosody) -> list[Accent]:
    if not nuclei:
        return []
    starts = np.array([a for a, _ in nuclei])
    ends = np.array([b for _, b in nuclei])
    length = ends - starts
    if prosody is not None and len(prosody[0]):
        times, energy, f0 = prosody
        lo = np.searchsorted(times, starts)
        hi = np.maximum(np.searchsorted(times, ends), lo + 1)
        loud = np.array([energy[a:b].mean() if b <= len(energy) and a < len(energy) else np.nan
                         for a, b in zip(lo, hi)])
        semitones = 12.0 * np.log2(np.where(np.isfinite(f0), f0, 1.0))
        pitch = np.array([np.nanmax(np.where(np.isfinite(f0[a:b]), semitones[a:b], np.nan))
                          if b <= len(f0) and np.isfinite(f0[a:b]).any() else np.nan for a, b in zip(lo, hi)])
        z_pitch = _robust_z(pitch)
        score = 0.45 * z_pitch + 0.35 * _robust_z(loud) + 0.2 * _robust_z(length)
        high = z_pitch > BROW_PITCH_Z
    else:
        # No audio: the jaw opening of the vowel's viseme stands for its loudness.
        jaw = np.array([_nucleus_jaw(segs, a, b) for a, b in nuclei])
        score = 0.6 * _robust_z(jaw) + 0.4 * _robust_z(length)
        high = score > 1.2
    chosen: list[int] = []
    for k in np.argsort(-score, kind="stable"):
        if score[k] <= ACCENT_Z:
            break
        if all(abs(starts[k] - starts[j]) >= ACCENT_GAP for j in chosen):
            chosen.append(int(k))
    chosen.sort()
    top = max(float(score[chosen].max()), 1e-9) if chosen else 1.0
    return [Accent(float(starts[k]), float(np.clip(score[k] / top, 0.25, 1.0)), bool(high[k])) for k in chosen]


def _nucleus_jaw(segs, a: float, b: float) -> float:
    values = [VISEME_TABLE[s.viseme][2] for s in segs if s.viseme >= 10 and s.start >= a - 1e-9 and s.end <= b + 1e-9]
    return float(max(values)) if values else 0.0


# ----------------------------------------------------------------------------------- shapes
def _pulse(t: np.ndarray, start: float, rise: float, hold: float, fall: float) -> np.ndarray:
    """0 -> 1 over `rise`, 1 for `hold`, 1 -> 0 over `fall`: smooth steps."""
    up = smoothstep((t - start) / max(rise, 1e-6))
    down = 1.0 - smoothstep((t - start - rise - hold) / max(fall, 1e-6))
    return np.minimum(up, down)


# ----------------------------------------------------------------------------------- blinks
def blink_times(cues: Cues, rng: np.random.Generator) -> list[float]:
    """When blinks start: a renewal process at BLINK_RATE whose blinks move to a phrase end near them."""
    duration = cues.duration
    mean = 60.0 / BLINK_RATE
    ends = [a for a, _ in cues.pauses if a > 0.3]
    times: list[float] = []
    t = rng.uniform(0.3, mean)
    while t < duration:
        near = [e for e in ends if abs(e - t) <= PHRASE_END_PULL and all(abs(e - u) >= BLINK_MIN_GAP for u in times)]
        if near and rng.random() < PHRASE_END_BLINK:
            t = min(near, key=lambda e: abs(e - t)) + rng.uniform(*PHRASE_END_DELAY)
        times.append(t)
        t += max(BLINK_MIN_GAP, rng.gamma(BLINK_SHAPE, mean / BLINK_SHAPE))
    last = duration - 0.35  # a blink must finish inside the clip
    times = [t for t in sorted(_after_long_vowels(times, cues)) if t <= last]
    # The count over the clip within BLINK_RATE_RANGE, rounded (a clip of a few seconds may have none).
    low = round(BLINK_RATE_RANGE[0] * duration / 60.0)
    high = max(1, round(BLINK_RATE_RANGE[1] * duration / 60.0))
    while len(times) > high:
        gaps = np.diff([0.0] + times + [duration])
        times.pop(int(np.argmin(gaps[:-1] + gaps[1:])))  # the most crowded one
    for _ in range(4 * low):
        if len(times) >= low:
            break
        edges = [0.3] + times + [last]
        k = int(np.argmax(np.diff(edges)))
        if edges[k + 1] - edges[k] < 2 * BLINK_MIN_GAP:
            break
        moved = _after_long_vowels([0.5 * (edges[k] + edges[k + 1])], cues)[0]
        times = sorted(times + [min(moved, last)])
    return times


def _after_long_vowels(times: list[float], cues: Cues) -> list[float]:
    """Blinks that would cover a long vowel wait for its end."""
    long = [(a, b) for a, b in cues.vowels if b - a >= LONG_VOWEL]
    out = []
    for t in times:
        for _ in range(4):
            hit = next(((a, b) for a, b in long if t < b and t + BLINK_DURATION[1] > a), None)
            if hit is None:
                break
            t = hit[1] + 0.02
        out.append(t)
    return out


def blink_track(times: Sequence[float], frame_times: np.ndarray, fps: float,
                rng: np.random.Generator) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Lid closure 0..1 per frame, and each blink's (middle, duration)."""
    closure = np.zeros_like(frame_times)
    blinks = []
    for start in times:
        d = rng.uniform(*BLINK_DURATION)
        plateau = max(BLINK_PLATEAU * d, BLINK_PLATEAU_FRAMES / fps)
        ramps = max(d - plateau, 0.06)
        rise, fall = BLINK_CLOSING * ramps, (1.0 - BLINK_CLOSING) * ramps
        closure = np.maximum(closure, _pulse(frame_times, start, rise, plateau, fall))
        blinks.append((start + rise + 0.5 * plateau, rise + plateau + fall))
    return closure, blinks


# ------------------------------------------------------------------------------------- gaze
def _saccade_steps(targets: list[tuple[float, float, float]], t: np.ndarray) -> np.ndarray:
    """(F, 2) gaze (yaw, pitch degrees) moving to each (time, yaw, pitch) target by a saccade."""
    out = np.zeros((len(t), 2))
    now = np.zeros(2)
    for time, yaw, pitch in targets:
        goal = np.array([yaw, pitch])
        amplitude = float(np.hypot(*(goal - now)))
        duration = SACCADE_BASE + SACCADE_SLOPE * amplitude
        out += smoothstep((t - time) / duration)[:, None] * (goal - now)
        now = goal
    return out


def gaze_targets(cues: Cues, rng: np.random.Generator) -> list[tuple[float, float, float]]:
    """(time, yaw, pitch) in degrees of each saccade: looking away at phrase starts, small shifts else."""
    events: list[tuple[float, float, float]] = []
    away: list[tuple[float, float]] = []
    for start, end in cues.phrases:
        if end - start > 1.0 and rng.random() < GAZE_AVERSION:
            angle = rng.uniform(*AVERSION_ANGLE)
            pitch = rng.uniform(-0.2, 0.6) * angle  # more often down than up
            yaw = rng.choice((-1.0, 1.0)) * math.sqrt(angle * angle - pitch * pitch)
            t0 = max(start - 0.1, 0.0)
            back = min(t0 + rng.uniform(*AVERSION_HOLD), end - 0.3)
            if back > t0 + 0.3:
                events += [(t0, yaw, pitch), (back, 0.0, 0.0)]
                away.append((t0, back))
    # Small shifts round the listener's face (more below the eyes than above) while looking at them.
    t = rng.uniform(*FIXATION_INTERVAL)
    while t < cues.duration:
        r, phi = FIXATION_SHIFT * math.sqrt(rng.random()), rng.uniform(0.0, 2.0 * math.pi)
        if not any(a - 0.2 <= t <= b + 0.2 for a, b in away):
            events.append((t, r * math.cos(phi), 0.5 * abs(r * math.sin(phi))))
        t += rng.uniform(*FIXATION_INTERVAL)
    return sorted(events)


# ------------------------------------------------------------------------------------- head
def head_track(cues: Cues, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(F, 3) head yaw, pitch, roll in degrees: a posture per phrase and a nod per accent."""
    posture = np.zeros((len(t), 3))
    current = np.zeros(3)
    for start, end in cues.phrases:
        goal = np.clip(rng.normal(0.0, POSTURE_SPREAD), -2.5 * np.array(POSTURE_SPREAD), 2.5 * np.array(POSTURE_SPREAD))
        posture += smoothstep((t - (start - 0.1)) / POSTURE_TRANSITION)[:, None] * (goal - current)
        current = goal
    for a, b in cues.pauses:
        if b - a >= POSTURE_REST and a > 0:  # a long pause: the head drifts back towards rest
            share = smoothstep((t - a) / POSTURE_TRANSITION) * (1.0 - smoothstep((t - b + 0.3) / POSTURE_TRANSITION))
            posture -= 0.6 * share[:, None] * posture
    motion = posture
    span = NOD_SPAN[1] - NOD_SPAN[0]
    for accent in cues.accents:
        bump = np.sin(np.pi * np.clip((t - accent.time - NOD_SPAN[0]) / span, 0.0, 1.0)) ** 2
        motion[:, 1] += NOD * accent.strength * bump
        if rng.random() < NOD_TURN[0]:
            motion[:, 0] += rng.choice((-1.0, 1.0)) * NOD_TURN[1] * accent.strength * bump
    angle = head_turn_degrees(motion)
    peak = float(angle.max()) if len(angle) else 0.0
    if peak > HEAD_MAX:
        motion *= HEAD_MAX / peak
    return motion


def head_turn_degrees(yaw_pitch_roll_degrees: np.ndarray) -> np.ndarray:
    """Per frame, the angle (degrees) of the head's turn from rest for yaw, pitch and roll in degrees."""
    au = np.radians(np.asarray(yaw_pitch_roll_degrees, float).reshape(-1, 3)) / AU
    return np.degrees(rotation_angle(head_rotations(au[:, 1], au[:, 0], au[:, 2])))


# ------------------------------------------------------------------------------------ brows
def brow_track(cues: Cues, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Brow raise in ENS units at the middle of the brow, per frame."""
    out = np.zeros_like(t)
    last = -math.inf
    for accent in cues.accents:
        if not accent.high or accent.time - last < BROW_GAP or rng.random() >= BROW_CHANCE:
            continue
        last = accent.time
        amount = rng.uniform(*BROW_RAISE) * (0.6 + 0.4 * accent.strength)
        out = np.maximum(out, amount * _pulse(t, accent.time - 0.05, *BROW_SHAPE))
    return out


# ------------------------------------------------------------------------------------ whole
@dataclass
class Life:
    """The motions of one clip: per-frame values of the life FAPs and what made them."""

    values: dict[int, np.ndarray]  # FAP number -> (F,) values in FAPU units / AU
    blinks: list[tuple[float, float]]  # (middle, duration) in s
    gaze: list[tuple[float, float, float]]  # saccades (time, yaw, pitch degrees)
    accents: tuple[Accent, ...]


def make_life(cues: Cues, fps: float, n_frames: int, seed: int = 0, *,
              head_fixed: np.ndarray | None = None) -> Life:
    """The life FAPs of `n_frames` frames (see the module docstring); `head_fixed`: (F, 3) head yaw,
    pitch, roll in degrees another source gives (the eyes compensate for it), else life's own."""
    if int(seed) != seed or seed < 0:
        raise SpeechError(f"--seed must be a whole number 0 or more, got {seed}")
    t = np.arange(n_frames) / fps
    streams = [np.random.Generator(np.random.PCG64(s)) for s in np.random.SeedSequence(int(seed)).spawn(5)]
    closure, blinks = blink_track(blink_times(cues, streams[0]), t, fps, streams[1])
    targets = gaze_targets(cues, streams[2])
    gaze = _saccade_steps(targets, t)
    head = head_track(cues, t, streams[3]) if head_fixed is None else head_fixed
    brow = brow_track(cues, t, streams[4])

    eye_yaw, eye_pitch = gaze[:, 0] - head[:, 0], gaze[:, 1] - head[:, 1]
    lid_follow = LID_FOLLOW * np.radians(eye_pitch) * 1.05 * 1024.0  # IRISD units: an eyeball's radius is ~1.05 IRISD
    top = lid_follow * (1.0 - closure) + closure * BLINK_TOP
    values = {19: top, 20: top, 21: closure * BLINK_BOTTOM, 22: closure * BLINK_BOTTOM,
              23: eye_yaw * AU_PER_DEGREE, 24: eye_yaw * AU_PER_DEGREE,
              25: eye_pitch * AU_PER_DEGREE, 26: eye_pitch * AU_PER_DEGREE,
              49: head[:, 0] * AU_PER_DEGREE, 48: head[:, 1] * AU_PER_DEGREE, 50: head[:, 2] * AU_PER_DEGREE}
    for k, share in BROW_SHARES.items():
        values[k] = share * brow
    for k, v in values.items():
        lo, hi = FAPS[k - 1].value_range
        values[k] = np.clip(np.rint(v), lo, hi) + 0.0
    return Life(values, blinks, targets, cues.accents)


def add_life(stream: FapStream, cues: Cues, seed: int = 0) -> tuple[FapStream, Life]:
    """The stream with life on every FAP it does not send itself (sent in every frame); if it
    moves the head, the head is left to it and the eyes compensate for its turn."""
    busy = stream.mask.any(axis=0)
    head_fixed = None
    if busy[[47, 48, 49]].any():  # the stream moves the head: all of it is the stream's
        held = stream.held_values()
        head_fixed = np.degrees(held[:, [48, 47, 49]] / 1e5)
        busy[[47, 48, 49]] = True
    life = make_life(cues, stream.fps, stream.n_frames, seed, head_fixed=head_fixed)
    values = stream.values.copy()
    mask = stream.mask.copy()
    for k, v in life.values.items():
        if busy[k - 1]:
            continue
        values[:, k - 1] = v
        mask[:, k - 1] = True
    highlevel = {k: v for k, v in stream.highlevel.items()}
    out = FapStream.from_values(values, mask=mask, fps=stream.fps, name=stream.name, highlevel=highlevel,
                                frame_numbers=stream.frame_numbers)
    out.warnings = list(stream.warnings)
    return out, life


