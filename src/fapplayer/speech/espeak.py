"""eSpeak NG through its C library (libespeak-ng.so.1): speech samples and phoneme timings.

A small ctypes layer over the calls of `speak_lib.h` (API revision 12, eSpeak NG 1.51) that
the synthesis needs: `espeak_Initialize` in synchronous mode with phoneme events,
`espeak_SetSynthCallback`, `espeak_SetVoiceByName` (or `SetVoiceByProperties` for a language
name such as "zh"), `espeak_SetParameter(espeakRATE)` and `espeak_Synth`. The callback receives
each buffer of 16-bit mono samples with the events that fall in it; a phoneme event carries
its audio position in ms and the phoneme's name in `id.string` (8 bytes), as eSpeak's own
mnemonic or, when initialised with `espeakINITIALIZE_PHONEME_IPA`, as IPA. English voices are
read in mnemonics (our table has them all, speech/data/phoneme_visemes.csv), every other
language in IPA. The PyPI bindings were looked at and not taken: `espeakng` runs the command
line (no timings), `espeak-ng-python` is a source-only C extension whose phoneme events go
through an invalid `Py_BuildValue` format ("#s"), `espeak-py` ships its own library for one
Python version.

Samples go straight to the caller's WAV file (and to a listener, which may measure them) as
they come, so a long text never sits in memory; only the events are kept. eSpeak NG keeps
global state: one synthesis at a time (a module lock).

A text may be spoken in parts, each by its own voice (`Part`; speech/chinese.py cuts Chinese
text so): the parts follow each other in one WAV file, their events shifted by the audio before
them, and every part is read in IPA unless all are English. Where eSpeak NG itself switches
language inside a part (its "(en)" phoneme marks), the words it switched on are kept in
`Speech.switches`, named as the user wrote them.
"""
from __future__ import annotations

import ctypes
import os
import threading
import wave
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import BinaryIO

from ..errors import SpeechError
from ..stopping import deferred, stopped_by
from .phones import Phone

LIBRARY = "libespeak-ng.so.1"

# speak_lib.h: espeak_AUDIO_OUTPUT, espeak_EVENT_TYPE, espeak_PARAMETER, flags.
_AUDIO_OUTPUT_SYNCHRONOUS = 2
_EVENT_LIST_TERMINATED, _EVENT_WORD, _EVENT_END, _EVENT_PHONEME = 0, 1, 5, 7
_INITIALIZE_PHONEME_EVENTS, _INITIALIZE_PHONEME_IPA = 0x0001, 0x0002
_RATE = 1
_CHARS_UTF8 = 1
_POS_CHARACTER = 1
_EE_OK = 0
#: espeakRATE_MINIMUM, espeakRATE_MAXIMUM, espeakRATE_NORMAL (words per minute).
RATE_MINIMUM, RATE_MAXIMUM, RATE_NORMAL = 80, 450, 175
DEFAULT_VOICE = "en-us"


class _EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    """espeak_EVENT."""

    _fields_ = [
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", _EventId),
    ]


class _Voice(ctypes.Structure):
    """espeak_VOICE."""

    _fields_ = [
        ("name", ctypes.c_char_p),
        ("languages", ctypes.c_char_p),
        ("identifier", ctypes.c_char_p),
        ("gender", ctypes.c_ubyte),
        ("age", ctypes.c_ubyte),
        ("variant", ctypes.c_ubyte),
        ("xx1", ctypes.c_ubyte),
        ("score", ctypes.c_int),
        ("spare", ctypes.c_void_p),
    ]


class _VoiceEntry(ctypes.Structure):
    """espeak_VOICE as espeak_ListVoices returns it: `languages` read as raw bytes (several NUL-ended names)."""

    _fields_ = [(name, ctypes.c_void_p if name == "languages" else kind) for name, kind in _Voice._fields_]


_SynthCallback = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event))

_lock = threading.Lock()
_state: dict = {"lib": None, "options": None, "sample_rate": None}


def available() -> bool:
    """Whether libespeak-ng.so.1 can be loaded."""
    try:
        _library()
    except SpeechError:
        return False
    return True


def _library() -> ctypes.CDLL:
    lib = _state["lib"]
    if lib is not None:
        return lib
    try:
        lib = ctypes.CDLL(LIBRARY)
    except OSError:
        raise SpeechError(f"eSpeak NG is not installed ({LIBRARY} not found): install the Debian package "
                          "espeak-ng (`make setup` does)") from None
    lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
    lib.espeak_Initialize.restype = ctypes.c_int
    lib.espeak_SetSynthCallback.argtypes = [_SynthCallback]
    lib.espeak_SetSynthCallback.restype = None
    lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
    lib.espeak_SetVoiceByName.restype = ctypes.c_int
    lib.espeak_SetVoiceByProperties.argtypes = [ctypes.POINTER(_Voice)]
    lib.espeak_SetVoiceByProperties.restype = ctypes.c_int
    lib.espeak_GetCurrentVoice.argtypes = []
    lib.espeak_GetCurrentVoice.restype = ctypes.POINTER(_Voice)
    lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
    lib.espeak_SetParameter.restype = ctypes.c_int
    lib.espeak_Synth.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int, ctypes.c_uint,
                                 ctypes.c_uint, ctypes.POINTER(ctypes.c_uint), ctypes.c_void_p]
    lib.espeak_Synth.restype = ctypes.c_int
    lib.espeak_Info.argtypes = [ctypes.c_void_p]
    lib.espeak_Info.restype = ctypes.c_char_p
    lib.espeak_ListVoices.argtypes = [ctypes.POINTER(_Voice)]
    lib.espeak_ListVoices.restype = ctypes.POINTER(ctypes.POINTER(_VoiceEntry))
    _state["lib"] = lib
    return lib


def sample_rate() -> int | None:
    """The sample rate eSpeak NG was started with (None before its first synthesis)."""
    return _state["sample_rate"]


def version() -> str:
    """eSpeak NG's version string, e.g. "1.51"."""
    return _library().espeak_Info(None).decode("utf-8", "replace")


def _initialize(lib: ctypes.CDLL, ipa: bool) -> int:
    """(Re)initialise for phoneme events in mnemonics or IPA; returns the sample rate."""
    options = _INITIALIZE_PHONEME_EVENTS | (_INITIALIZE_PHONEME_IPA if ipa else 0)
    if _state["options"] != options:
        rate = lib.espeak_Initialize(_AUDIO_OUTPUT_SYNCHRONOUS, 0, None, options)
        if rate <= 0:
            raise SpeechError("eSpeak NG could not start (espeak_Initialize failed: is espeak-ng-data installed?)")
        _state["options"], _state["sample_rate"] = options, rate
    return _state["sample_rate"]


@dataclass(frozen=True)
class VoiceInfo:
    """One voice eSpeak NG lists: its name, identifier (its file under espeak-ng-data/voices) and languages."""

    name: str
    identifier: str
    languages: tuple[str, ...]

    @property
    def mbrola(self) -> bool:
        """An MBROLA voice (it needs the mbrola program and the voice's own data)."""
        return self.identifier.startswith("mb/")


def _listed(lib: ctypes.CDLL, languages: bytes | None) -> list[VoiceInfo]:
    spec = None if languages is None else ctypes.byref(_Voice(languages=languages))
    table = lib.espeak_ListVoices(spec)
    out = []
    k = 0
    while table and table[k]:
        v = table[k].contents
        names, at = [], v.languages
        while at:  # (priority byte, NUL-ended language name)... then a zero byte
            if ctypes.string_at(at, 1)[0] == 0:
                break
            name = ctypes.string_at(at + 1)
            names.append(name.decode("utf-8", "replace"))
            at += 2 + len(name)
        out.append(VoiceInfo((v.name or b"").decode("utf-8", "replace"), (v.identifier or b"").decode("utf-8", "replace"),
                             tuple(names)))
        k += 1
    return out


def voices() -> list[VoiceInfo]:
    """eSpeak NG's voices (MBROLA ones included) and, apart, its variants (+f3, +adam...)."""
    with _lock:
        lib = _library()
        _initialize(lib, ipa=False)
        if "voices" not in _state:
            _state["voices"] = _listed(lib, None) + _listed(lib, b"mb")
            _state["variants"] = _listed(lib, b"variant")
        return list(_state["voices"])


#: Where the mbrola program finds its voices (Debian's mbrola-* packages).
MBROLA_VOICES = "/usr/share/mbrola"


def check_voice(voice: str) -> VoiceInfo | None:
    """Refuse a voice eSpeak NG does not list, before the library sees it; the voice it names (None: a language).

    eSpeak NG opens whatever path `espeak_SetVoiceByName` is given as a voice file (`--voice
    ../../../../etc/passwd` printed the file's lines, then crashed; `/dev/zero` hung), so only a
    listed voice's name, identifier or language, a language code some voice speaks, each with an
    optional listed variant (`en-us+f3`), gets through; an MBROLA voice also needs MBROLA.
    """
    import re
    import shutil

    text = voice.strip() if isinstance(voice, str) else ""
    base, plus, variant = text.partition("+")
    listed = voices()
    keys: dict[str, VoiceInfo | None] = {}
    for v in listed:
        for key in (v.name, v.identifier, v.identifier.rsplit("/", 1)[-1]):
            keys.setdefault(key.lower(), v)
        for language in v.languages:
            keys.setdefault(language.lower(), None)
    found = base.lower() in keys and re.fullmatch(r"[\w() ./,-]{1,80}", base) is not None and ".." not in base
    if found and plus:
        variants = {v.identifier.rsplit("/", 1)[-1].lower() for v in _state["variants"]}
        found = variant.lower() in variants
    if not found:
        raise SpeechError(f"eSpeak NG has no voice or language {voice!r} (`espeak-ng --voices` lists them: en-us, "
                          "en-gb, de, fr, zh...; a variant goes after +, e.g. en-us+f3)")
    chosen = keys[base.lower()]
    if chosen is not None and chosen.mbrola:
        data = chosen.identifier.rsplit("/", 1)[-1].removeprefix("mb-")
        if shutil.which("mbrola") is None or not any(
                os.path.exists(os.path.join(MBROLA_VOICES, *parts)) for parts in ((data, data), (data,))):
            raise SpeechError(f"the MBROLA voice {base} is not installed (install the Debian packages mbrola and "
                              f"mbrola-{data})")
    return chosen


def _select_voice(lib: ctypes.CDLL, voice: str) -> str:
    """Select a voice by name, else by language; returns the voice's language (e.g. "en-us")."""
    name = voice.encode("utf-8")
    if lib.espeak_SetVoiceByName(name) != _EE_OK:
        spec = _Voice(languages=name)
        if lib.espeak_SetVoiceByProperties(ctypes.byref(spec)) != _EE_OK:
            raise SpeechError(f"eSpeak NG has no voice or language {voice!r} (`espeak-ng --voices` lists them)")
    current = lib.espeak_GetCurrentVoice()
    languages = current.contents.languages if current else None
    # "languages" is a priority byte, then the language name (speak_lib.h, espeak_VOICE).
    return languages[1:].decode("utf-8", "replace") if languages else voice


@dataclass(frozen=True)
class Part:
    """A piece of text as eSpeak NG gets it, with the voice that speaks it.

    `spans` maps ranges of `text` to what they stand for in the user's text (a pinyin syllable
    to its character), so that eSpeak NG's words can be named as the user wrote them.
    """

    text: str
    voice: str
    spans: tuple[tuple[int, int, str], ...] = ()

    def source_of(self, start: int, end: int) -> str:
        """The user's text for the range [start, end) of `text`."""
        picked = [s for a, b, s in self.spans if a < end and b > start]
        return "".join(picked) if picked else self.text[start:end]


@dataclass
class Speech:
    """What eSpeak NG said: phones with their times (seconds), the words, and the audio's length."""

    phones: list[Phone]
    alphabet: str  # "espeak-en" (eSpeak's English mnemonics) or "ipa"
    sample_rate: int
    n_samples: int
    voice: str
    language: str
    words: list[tuple[float, str]] = field(default_factory=list)  # (start in s, word) as eSpeak NG groups them
    events: list[tuple[float, str]] = field(default_factory=list)  # raw phoneme events (s, name)
    clause_ends: list[float] = field(default_factory=list)  # eSpeak NG's end-of-clause events (s)
    switches: list[tuple[str, str]] = field(default_factory=list)  # (language, word) eSpeak NG switched on
    parts: list[Part] = field(default_factory=list)  # what was spoken, by which voice

    @property
    def warnings(self) -> list[str]:
        """One line naming the words eSpeak NG read in another language than their part's voice."""
        if not self.switches:
            return []
        words: dict[str, list[str]] = {}
        for language, word in self.switches:
            if word not in words.setdefault(language, []):
                words[language].append(word)
        said = "; ".join(f"as {language}: " + " ".join(repr(w) for w in ws[:10]) + (" ..." if len(ws) > 10 else "")
                         for language, ws in words.items())
        return [f"eSpeak NG switched language on {len(self.switches)} word(s) ({said}): its {self.voice} voice "
                "does not read them"]

    @property
    def duration(self) -> float:
        """Seconds of audio."""
        return self.n_samples / self.sample_rate


def synthesize(text: str, wav: str | os.PathLike | BinaryIO | None = None, *, voice: str = DEFAULT_VOICE,
               rate: int = RATE_NORMAL, on_samples: Callable[[bytes], None] | None = None) -> Speech:
    """Speak `text` with eSpeak NG: samples to `wav` (a path or binary file; None: discarded), phones returned."""
    return synthesize_parts([Part(text, voice)], wav, rate=rate, on_samples=on_samples, voice=voice)


def synthesize_parts(parts: Sequence[Part], wav: str | os.PathLike | BinaryIO | None = None, *,
                     rate: int = RATE_NORMAL, on_samples: Callable[[bytes], None] | None = None,
                     voice: str | None = None) -> Speech:
    """Speak the parts one after the other, each with its voice, into one WAV; `voice` names the whole."""
    text = "".join(p.text for p in parts)
    if not parts or not text.strip():
        raise SpeechError("nothing to say: the text is empty")
    if not RATE_MINIMUM <= int(rate) <= RATE_MAXIMUM:
        raise SpeechError(f"--rate must be {RATE_MINIMUM} to {RATE_MAXIMUM} words per minute, got {rate}")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:  # a lone surrogate: from bytes that were not UTF-8 (surrogateescape)
        raise SpeechError(f"the text is not valid Unicode: character {exc.start + 1} is a lone surrogate "
                          f"{text[exc.start]!r} (bytes that were not UTF-8?)") from None
    if "\0" in text:
        raise SpeechError("the text holds a NUL character")
    voice = parts[0].voice if voice is None else voice
    for part_voice in dict.fromkeys(p.voice for p in parts):
        check_voice(part_voice)
    with _lock:
        lib = _library()
        languages = [_initialize_for(lib, v, ipa=False) for v in dict.fromkeys(p.voice for p in parts)]
        english = all(lang.split("-")[0] == "en" for lang in languages)
        alphabet = "espeak-en" if english else "ipa"
        _initialize(lib, ipa=not english)
        sample_rate = _state["sample_rate"]
        writer, close = _open_wave(wav, sample_rate)
        events, words, ends, switches = [], [], [], []
        n_samples = 0
        language = None
        try:
            for part in parts:
                if not part.text.strip():
                    continue
                part_language = _select_voice(lib, part.voice)
                language = language or part_language
                lib.espeak_SetParameter(_RATE, int(rate), 0)
                offset = n_samples / sample_rate
                run = _run(lib, part, writer, on_samples, part_language)
                events += [(t + offset, name) for t, name in run.events]
                words += [(t + offset, w) for t, w in run.words]
                ends += [t + offset for t in run.ends]
                switches += run.switches
                n_samples += run.n_samples
        finally:
            if close:
                writer.close()
    phones = _phones(events, n_samples / sample_rate)
    if not any(p.label not in _PAUSES for p in phones):
        raise SpeechError(f"nothing to say: eSpeak NG found no speech sounds in {text[:40]!r}")
    return Speech(phones=phones, alphabet=alphabet, sample_rate=sample_rate, n_samples=n_samples, voice=voice,
                  language=language or voice, words=words, events=events, clause_ends=ends, switches=switches,
                  parts=list(parts))


def _initialize_for(lib: ctypes.CDLL, voice: str, ipa: bool | None = None) -> str:
    """Initialise in the event mode the voice's language needs (or `ipa` says), select the voice; its language."""
    _initialize(lib, ipa=False)
    language = _select_voice(lib, voice)
    wanted = language.split("-")[0] != "en" if ipa is None else ipa
    if wanted:
        _initialize(lib, ipa=True)  # a new initialisation forgets the voice
        _select_voice(lib, voice)
    return language


def _open_wave(wav, sample_rate: int):
    if wav is None:
        return None, False
    own = isinstance(wav, (str, os.PathLike))
    w = wave.open(str(wav) if own else wav, "wb")
    w.setnchannels(1)
    w.setsampwidth(2)
    w.setframerate(sample_rate)
    return w, True


@dataclass
class _Run:
    events: list[tuple[float, str]] = field(default_factory=list)
    words: list[tuple[float, str]] = field(default_factory=list)
    ends: list[float] = field(default_factory=list)
    switches: list[tuple[str, str]] = field(default_factory=list)
    n_samples: int = 0


def _run(lib: ctypes.CDLL, part: Part, writer, on_samples, language: str) -> _Run:
    run = _Run()
    failure: list[BaseException] = []
    # "zh-cmn" is at home in "(cmn)": a mark names the language by one of the voice's tags.
    own = set(language.lower().split("-"))
    state = {"language": language, "word": None, "flagged": False}

    def flag_word() -> None:
        if state["word"] is not None and state["flagged"]:
            run.switches.append((state["language_of_word"], state["word"]))

    def callback(samples, n, event_list) -> int:
        # A stop signal is only recorded while eSpeak NG runs (stopping.deferred): an exception
        # raised in a ctypes callback is lost, with a traceback. Returning 1 ends the synthesis.
        if stopped_by() is not None:
            return 1
        try:
            if samples and n > 0:
                data = ctypes.string_at(samples, 2 * n)
                if writer is not None:
                    writer.writeframesraw(data)
                if on_samples is not None:
                    on_samples(data)
                run.n_samples += n
            i = 0
            while event_list[i].type != _EVENT_LIST_TERMINATED:
                e = event_list[i]
                if e.type == _EVENT_PHONEME:
                    name = bytes(e.id.string).decode("utf-8", "replace")
                    run.events.append((e.audio_position / 1000.0, name))
                    if name.startswith("(") and name.endswith(")"):
                        state["language"] = name[1:-1]
                    elif (name not in _PAUSES and not state["flagged"]
                          and state["language"].lower().split("-")[0] not in own):
                        state["flagged"], state["language_of_word"] = True, state["language"]
                elif e.type == _EVENT_WORD:
                    flag_word()
                    # text_position counts characters from 1.
                    start = e.text_position - 1
                    word = part.source_of(start, start + e.length).strip()
                    run.words.append((e.audio_position / 1000.0, word))
                    state["word"], state["flagged"] = word, False
                elif e.type == _EVENT_END:
                    run.ends.append(e.audio_position / 1000.0)
                i += 1
            return 0
        except BaseException as exc:  # noqa: BLE001 - raised again after espeak_Synth returns
            failure.append(exc)
            return 1  # abort synthesis

    data = part.text.encode("utf-8")
    c_callback = _SynthCallback(callback)  # kept alive for the whole call
    lib.espeak_SetSynthCallback(c_callback)
    with deferred():  # a stop is raised when eSpeak NG has returned
        status = lib.espeak_Synth(data, len(data) + 1, 0, _POS_CHARACTER, 0, _CHARS_UTF8, None, None)
    if failure:
        raise failure[0]
    if status != _EE_OK:
        raise SpeechError(f"eSpeak NG could not synthesise the text (espeak_Synth returned {status})")
    flag_word()
    return run


#: Names eSpeak NG gives its pauses (mnemonics "_", "_:", "_!", "_|"; IPA and some mnemonics: "").
_PAUSES = frozenset({"", "_", "_:", "_!", "_|"})


def _phones(events: list[tuple[float, str]], duration: float) -> list[Phone]:
    """Phones from phoneme events: each lasts until the next event; silence before the first."""
    # "(en)", "(cmn)": eSpeak NG's marks of a switch of language, no sound of their own.
    events = [(t, name) for t, name in events if not (name.startswith("(") and name.endswith(")"))]
    phones = []
    times = [min(max(t, 0.0), duration) for t, _ in events] + [duration]
    if events and times[0] > 0:
        phones.append(Phone("_", 0.0, times[0]))
    for k, (_, name) in enumerate(events):
        start, end = times[k], max(times[k + 1], times[k])
        if end > start:
            phones.append(Phone("_" if name in _PAUSES else name, start, end))
    return phones

