"""Chinese text for eSpeak NG: Han characters -> pinyin with tone numbers, and the voice of each part.

Debian's eSpeak NG 1.51 reads few Chinese characters with its `cmn` voice (it falls back to
English on most words), while its `cmn-latn-pinyin` voice reads pinyin with tone numbers as
Mandarin. So Mandarin text is converted here: `pypinyin` (MIT) gives each character its reading,
its phrase dictionary choosing among the readings of polyphonic characters (银行 yin2 hang2,
行走 xing2 zou3); the tone changes a speaker makes are then applied (`sandhi`), and the pinyin
goes to `cmn-latn-pinyin`.

A text mixes scripts: `plan` cuts it into parts, each spoken by the voice of its language:
- Han characters, with the digits and punctuation among them, in the Chinese voice (Mandarin as
  pinyin; Cantonese as characters, which eSpeak NG's `yue` dictionary reads itself);
- runs of Latin letters in a Mandarin or Cantonese text, in English (that is what eSpeak NG's
  own `cmn` and `yue` voices do with them), except with a voice whose Latin is a romanisation
  (`cmn-latn-pinyin`, `yue-latn-jyutping`): there Latin letters are pinyin or jyutping.
Without a voice, a text with Han characters and no kana or hangul is Mandarin.

Third-tone sandhi (a third tone before another becomes a second tone) depends on how the
syllables group into words: words come from pypinyin's phrase dictionary (its segmentation);
characters it leaves alone are grouped two by two from the left (the most frequent metrical
foot), then the rule is applied inside each word, then across words from the right, so that
我也很好 reads wo2 ye3 hen2 hao3 and 保管好 bao2 guan2 hao3. 一 and 不 take their tone from the
next syllable (yi2/bu2 before a fourth tone, yi4 before the others; yi1 at a clause's end, after
第 or a numeral).
"""
from __future__ import annotations

import re
import unicodedata

from .espeak import Part

#: eSpeak NG voices and language names that mean Mandarin or Cantonese (lower case).
MANDARIN = frozenset({"cmn", "zh", "zh-cmn", "cmn-latn-pinyin", "zh-cmn-latn-pinyin"})
CANTONESE = frozenset({"yue", "zh-yue", "yue-latn-jyutping"})
#: Voices whose Latin letters are a romanisation of the language, not foreign words.
ROMANISED = frozenset({"cmn-latn-pinyin", "zh-cmn-latn-pinyin", "yue-latn-jyutping"})
PINYIN_VOICE = "cmn-latn-pinyin"
CANTONESE_VOICE = "yue"
#: The voice of Latin words inside Chinese text.
LATIN_VOICE = "en-us"
AUTO_CHINESE = "cmn"

_HAN = re.compile("[\u3007\u3400-\u4dbf\u4e00-\u9fff\uf900-\ufaff\U00020000-\U0003134f]")
_KANA_HANGUL = re.compile("[\u3040-\u30ff\u31f0-\u31ff\u1100-\u11ff\uac00-\ud7af]")
# Punctuation NFKC leaves as it is, given its ASCII counterpart (a pause for eSpeak NG).
_PUNCTUATION = {"。": ". ", "、": ", ", "｡": ". ", "､": ", ", "…": "... ", "—": ", ", "·": " ",
                **{c: " " for c in "「」『』《》〈〉【】“”‘’"}}
_NUMERALS = set("零〇一二三四五六七八九十百千万亿两")
# A Latin word: letters, with digits, apostrophes and hyphens inside ("MP4", "don't", "e-mail").
_LATIN = "A-Za-z\u00c0-\u00d6\u00d8-\u00f6\u00f8-\u024f\u1e00-\u1eff\uff21-\uff3a\uff41-\uff5a"
_LATIN_WORD = re.compile(f"[{_LATIN}](?:[{_LATIN}0-9'\\-]*[{_LATIN}0-9])?")


def has_han(text: str) -> bool:
    """Whether the text holds a Han character."""
    return _HAN.search(text) is not None


def is_chinese_voice(voice: str) -> bool:
    """Whether an eSpeak NG voice or language name is Mandarin or Cantonese."""
    return voice.lower() in MANDARIN or voice.lower() in CANTONESE


def auto_voice(text: str, default: str) -> str:
    """The voice for a text when none was asked for: Mandarin for Han text without kana or hangul."""
    if has_han(text) and _KANA_HANGUL.search(text) is None:
        return AUTO_CHINESE
    return default


def plan(text: str, voice: str) -> list[Part]:
    """The parts of `text` and their voices (one part, the text itself, unless the voice is Chinese)."""
    key = voice.lower()
    if not is_chinese_voice(voice):
        return [Part(text, voice)]
    mandarin = key in MANDARIN
    chinese_voice = voice if key in ROMANISED else (PINYIN_VOICE if mandarin else CANTONESE_VOICE)
    pieces: list[tuple[str, str]] = []  # (kind, text): kind "zh" or "latin"
    if key in ROMANISED:
        pieces.append(("zh", text))
    else:
        last = 0
        for m in _LATIN_WORD.finditer(text):
            pieces.append(("zh", text[last:m.start()]))
            pieces.append(("latin", m.group()))
            last = m.end()
        pieces.append(("zh", text[last:]))
    # Punctuation and spaces alone are the pause after the part before them, in its voice.
    merged: list[tuple[str, str]] = []
    for kind, piece in pieces:
        if merged and (merged[-1][0] == kind or not re.search(r"\w", piece)):
            merged[-1] = (merged[-1][0], merged[-1][1] + piece)
        elif piece:
            merged.append((kind, piece))
    parts = []
    for kind, piece in merged:
        if not re.search(r"\w", piece):
            continue
        if kind == "latin":
            parts.append(Part(_plain(piece).strip(), LATIN_VOICE))
        else:
            parts.append(_chinese_part(piece, chinese_voice, mandarin))
    return parts or [Part(text, voice)]


def _chinese_part(text: str, voice: str, mandarin: bool) -> Part:
    if not mandarin:
        return Part(text, voice)
    out: list[str] = []
    spans: list[tuple[int, int, str]] = []
    length = 0
    for kind, piece in _runs(text):
        if kind == "han":
            for char, syllable in zip(piece, to_pinyin(piece)):
                said = syllable + " "
                spans.append((length, length + len(said), char))
                out.append(said)
                length += len(said)
        else:
            said = _plain(piece)
            spans.append((length, length + len(said), piece))
            out.append(said)
            length += len(said)
    return Part("".join(out), voice, tuple(spans))


def _runs(text: str) -> list[tuple[str, str]]:
    """The text cut into runs of Han characters ("han") and of anything else ("other")."""
    runs: list[tuple[str, str]] = []
    for char in text:
        kind = "han" if _HAN.match(char) else "other"
        if runs and runs[-1][0] == kind:
            runs[-1] = (kind, runs[-1][1] + char)
        else:
            runs.append((kind, char))
    return runs


def _plain(text: str) -> str:
    """Non-Han text of a Chinese part: full-width forms to ASCII, Chinese punctuation to pauses."""
    text = unicodedata.normalize("NFKC", text)
    text = "".join(_PUNCTUATION.get(c, c) for c in text)
    # A pinyin syllable ends in a tone digit: a number must not touch it ("hao3 3" not "hao33").
    return f" {text} "


# ------------------------------------------------------------------------------------- pinyin
def to_pinyin(han: str) -> list[str]:
    """One pinyin syllable with its tone number (5: neutral) per character of a run of Han characters,
    after the tone sandhi. A character pypinyin does not know is kept as it is."""
    from pypinyin import Style, lazy_pinyin
    from pypinyin.seg import mmseg

    words = list(mmseg.seg.cut(han))
    syllables: list[str] = []
    groups: list[tuple[int, int]] = []
    for word in words:
        readings = lazy_pinyin(word, style=Style.TONE3, neutral_tone_with_five=True, errors=lambda c: list(c))
        if len(readings) != len(word):  # a reading of several characters: one each, as pypinyin does
            readings = [lazy_pinyin(c, style=Style.TONE3, neutral_tone_with_five=True, errors=lambda x: [x])[0]
                        for c in word]
        groups.append((len(syllables), len(syllables) + len(word)))
        syllables.extend(readings)
    sandhi(han, syllables, _feet(groups))
    return syllables


def _feet(words: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Words of the segmentation, with successive one-character words paired from the left."""
    feet: list[tuple[int, int]] = []
    single: int | None = None
    for start, end in words:
        if end - start == 1:
            if single is None:
                single = start
            else:
                feet.append((single, end))
                single = None
            continue
        if single is not None:
            feet.append((single, single + 1))
            single = None
        feet.append((start, end))
    if single is not None:
        feet.append((single, single + 1))
    return feet


def _tone(syllable: str) -> int | None:
    return int(syllable[-1]) if syllable[-1:].isdigit() else None


def _with_tone(syllable: str, tone: int) -> str:
    return syllable[:-1] + str(tone) if _tone(syllable) is not None else syllable


def sandhi(han: str, syllables: list[str], feet: list[tuple[int, int]]) -> None:
    """Mandarin tone sandhi in place: 一 and 不, then the third tone (see the module docstring)."""
    n = len(syllables)
    for i, char in enumerate(han):
        if char not in "一不":
            continue
        following = _tone(syllables[i + 1]) if i + 1 < n else None
        if char == "不":
            syllables[i] = _with_tone(syllables[i], 2 if following == 4 else 4)
        elif following is None or (i > 0 and han[i - 1] in _NUMERALS | {"第"}) or han[i + 1] in _NUMERALS:
            syllables[i] = _with_tone(syllables[i], 1)
        elif following in (1, 2, 3, 4):
            syllables[i] = _with_tone(syllables[i], 2 if following == 4 else 4)
    # Inside each word: every third tone before a third tone becomes a second tone.
    for start, end in feet:
        for i in range(start, end - 1):
            if _tone(syllables[i]) == 3 and _tone(syllables[i + 1]) == 3:
                syllables[i] = _with_tone(syllables[i], 2)
    # Across words, from the right: a word's last third tone before a third tone still there.
    for start, end in reversed(feet):
        last = end - 1
        if last + 1 < n and _tone(syllables[last]) == 3 and _tone(syllables[last + 1]) == 3:
            syllables[last] = _with_tone(syllables[last], 2)


def script_warnings(parts: list[Part]) -> list[str]:
    """One line naming the Han words given to a voice that has no Han characters (eSpeak NG spells them)."""
    words: list[str] = []
    for part in parts:
        if is_chinese_voice(part.voice) or part.voice.lower().split("-")[0] in ("ja", "hak", "zh", "cmn", "yue"):
            continue
        for m in re.finditer(f"(?:{_HAN.pattern})+", part.text):
            if m.group() not in words:
                words.append(m.group())
    if not words:
        return []
    voices = sorted({p.voice for p in parts if not is_chinese_voice(p.voice)})
    return [f"the voice {', '.join(voices)} has no Chinese characters: eSpeak NG reads "
            f"{' '.join(repr(w) for w in words[:10])}{' ...' if len(words) > 10 else ''} as letter names "
            "(--voice cmn speaks Mandarin, --voice yue Cantonese)"]
