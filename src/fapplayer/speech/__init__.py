"""Speech: text or phoneme timings -> visemes -> a FAP stream (+ the audio).

    text --eSpeak NG (espeak.py)--> phones with times + WAV samples
    .pho / TextGrid (readers.py) --> phones with times
    phones --table (phones.py, data/phoneme_visemes.csv)--> viseme segments
    segments --coarticulation (coarticulation.py)--> FapStream (FAP 1 + mouth FAPs [+ FAP 2])
    Chinese text --pinyin (chinese.py)--> parts, each with its voice --> eSpeak NG
    speech (+ the audio's pitch and energy) --life (life.py)--> blinks, gaze, head, brows

The stream is face-independent (FAPU units) and standard: `fapplayer.stream.write_fap` writes
it in the 68-flag form. `fapplayer say` and `fapplayer visemes` are built on `text_stream` and
`phones_stream`; docs/speech.md describes the choices and their parameters.
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from typing import BinaryIO

from ..stream import FapStream
from .coarticulation import CLASSES, MOUTH_FAPS, speech_stream
from . import chinese
from .espeak import DEFAULT_VOICE, RATE_NORMAL, Part, Speech, available, sample_rate, synthesize, synthesize_parts
from .life import LIFE_FAPS, Cues, Life, Prosody, add_life, speech_cues
from .phones import ALPHABETS, FALLBACK_VISEME, TABLE, Phone, Segment, guess_alphabet, lookup, to_segments
from .readers import read_pho, read_phones, read_textgrid

__all__ = [
    "ALPHABETS", "CLASSES", "DEFAULT_VOICE", "FALLBACK_VISEME", "LIFE_FAPS", "MOUTH_FAPS", "RATE_NORMAL",
    "TABLE", "Cues", "Life", "Part", "Phone", "Prosody", "Segment", "Speech", "add_life", "available",
    "guess_alphabet", "lookup", "phones_stream", "read_pho", "read_phones", "read_textgrid", "speech_cues",
    "speech_stream", "synthesize", "synthesize_parts", "text_stream", "to_segments",
]


def phones_stream(phones: Sequence[Phone], fps: float = 25.0, *, alphabet: str | None = None,
                  expression: tuple[int, float] | None = None, duration: float | None = None,
                  life: int | None = None, max_seconds: float | None = None) -> FapStream:
    """The FAP stream of timed phones (alphabet guessed when not given; unknown phonemes in its warnings),
    at most `max_seconds` long (default: coarticulation.length_limit, as for play).

    `life`: a seed, to add blinks, gaze, head motion and brow raises (speech/life.py); None: mouth only."""
    if alphabet is None:
        alphabet = guess_alphabet(p.label for p in phones)
    return _phone_fap(phones, alphabet, fps, expression=expression, duration=duration, life=life,
                      max_seconds=max_seconds)


def _phone_fap(phones: Sequence[Phone], alphabet: str, fps: float, *, expression, duration, life, max_seconds=None,
               warnings: Sequence[str] = (), clause_ends=(), prosody=None) -> FapStream:
    """The stream of timed phones in `alphabet`, with `warnings` after its own and, with `life`,
    the life that follows the speech (its clause ends and pitch, when known)."""
    notes: list[str] = []
    segments = to_segments(phones, alphabet, notes)
    stream = speech_stream(segments, fps, duration=duration, expression=expression, max_seconds=max_seconds)
    stream.warnings.extend(notes + list(warnings))
    if life is not None:
        cues = speech_cues(segments, stream.duration if duration is None else duration, clause_ends=clause_ends,
                           prosody=prosody)
        stream, _ = add_life(stream, cues, life)
    return stream


def text_stream(text: str, wav: str | os.PathLike | BinaryIO | None = None, *, voice: str | None = None,
                rate: int = RATE_NORMAL, fps: float = 25.0, expression: tuple[int, float] | None = None,
                life: int | None = None) -> tuple[FapStream, Speech]:
    """Speak `text` with eSpeak NG (samples to `wav`) and make its FAP stream, as long as the audio.

    `voice` None: Mandarin for Han text (without kana or hangul), else DEFAULT_VOICE. Chinese text
    is spoken in parts (speech/chinese.py). `life`: a seed, to add blinks, gaze, head motion and
    brow raises that follow the speech and its pitch (speech/life.py); None: the mouth only."""
    voice = chinese.auto_voice(text, DEFAULT_VOICE) if voice is None else voice
    parts = chinese.plan(text, voice)
    prosody: list[Prosody] = []

    def listen(data: bytes) -> None:
        if not prosody:
            prosody.append(Prosody(sample_rate()))
        prosody[0].feed(data)

    speech = synthesize_parts(parts, wav, rate=rate, voice=voice, on_samples=listen if life is not None else None)
    stream = _phone_fap(speech.phones, speech.alphabet, fps, expression=expression, duration=speech.duration,
                        life=life, warnings=chinese.script_warnings(parts) + speech.warnings,
                        clause_ends=speech.clause_ends, prosody=prosody[0].tracks() if prosody else None)
    return stream, speech
