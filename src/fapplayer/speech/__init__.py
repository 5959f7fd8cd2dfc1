"""Speech: text or phoneme timings -> visemes -> a FAP stream (+ the audio).

    text --eSpeak NG (espeak.py)--> phones with times + WAV samples
    .pho / TextGrid (readers.py) --> phones with times
    phones --table (phones.py, data/phoneme_visemes.csv)--> viseme segments
    segments --coarticulation (coarticulation.py)--> FapStream (FAP 1 + mouth FAPs [+ FAP 2])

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
from .espeak import DEFAULT_VOICE, RATE_NORMAL, Speech, available, synthesize
from .phones import ALPHABETS, FALLBACK_VISEME, TABLE, Phone, Segment, guess_alphabet, lookup, to_segments
from .readers import read_pho, read_phones, read_textgrid

__all__ = [
    "ALPHABETS", "CLASSES", "DEFAULT_VOICE", "FALLBACK_VISEME", "MOUTH_FAPS", "RATE_NORMAL", "TABLE", "Phone",
    "Segment", "Speech", "available", "guess_alphabet", "lookup", "phones_stream", "read_pho", "read_phones",
    "read_textgrid", "speech_stream", "synthesize", "text_stream", "to_segments",
]


def phones_stream(phones: Sequence[Phone], fps: float = 25.0, *, alphabet: str | None = None,
                  expression: tuple[int, float] | None = None, duration: float | None = None,
                  max_seconds: float | None = None) -> FapStream:
    """The FAP stream of timed phones (alphabet guessed when not given; unknown phonemes in its warnings);
    at most `max_seconds` long (default: coarticulation.length_limit, as for play)."""
    if alphabet is None:
        alphabet = guess_alphabet(p.label for p in phones)
    notes: list[str] = []
    stream = speech_stream(to_segments(phones, alphabet, notes), fps, duration=duration, expression=expression,
                           max_seconds=max_seconds)
    stream.warnings.extend(notes)
    return stream


def text_stream(text: str, wav: str | os.PathLike | BinaryIO | None = None, *, voice: str = DEFAULT_VOICE,
                rate: int = RATE_NORMAL, fps: float = 25.0,
                expression: tuple[int, float] | None = None) -> tuple[FapStream, Speech]:
    """Speak `text` with eSpeak NG (samples to `wav`) and make its FAP stream, as long as the audio."""
    speech = synthesize(text, wav, voice=voice, rate=rate)
    stream = phones_stream(speech.phones, fps, alphabet=speech.alphabet, expression=expression,
                           duration=speech.duration)
    return stream, speech
