"""Chinese text: pinyin with the tone sandhi, one voice per part, and eSpeak NG's language switches named."""
from __future__ import annotations

import pytest

from fapplayer import speech
from fapplayer.speech import chinese

pytestmark = pytest.mark.skipif(not speech.available(),
                                reason="eSpeak NG is not installed (libespeak-ng.so.1; `make setup` installs espeak-ng)")

#: Twenty characters (the demo's sentence) and the pinyin a speaker reads them with.
SENTENCE = "你好，我是一个会说话的头像，我会眨眼也会点头。"
SENTENCE_PINYIN = "ni2 hao3, wo3 shi4 yi2 ge4 hui4 shuo1 hua4 de5 tou2 xiang4, wo3 hui4 zha2 yan3 ye3 hui4 dian3 tou2."
#: Polyphonic characters whose readings differ in their sounds, not only their tones:
#: 行 hang2/xing2, 乐 yue4/le4, 重 zhong4/chong2, 长 zhang3/chang2, 觉 jue2/jiao4.
POLYPHONES = "我们去银行取钱。音乐很重要。孩子长大了，我觉得很好。"
POLYPHONES_PINYIN = ("wo3 men5 qu4 yin2 hang2 qu3 qian2. yin1 yue4 hen3 zhong4 yao4. hai2 zi5 zhang3 da4 le5, "
                     "wo3 jue2 de5 hen2 hao3.")


def sounds(spoken) -> list[str]:
    """The phoneme events without pauses and language marks."""
    return [p.label for p in spoken.phones if p.label != "_"]


def visemes(spoken) -> list[int]:
    """The sequence of visemes of the speech sounds, repeats merged."""
    out: list[int] = []
    for s in speech.to_segments(spoken.phones, spoken.alphabet):
        if s.viseme != 0 and (not out or out[-1] != s.viseme):
            out.append(s.viseme)
    return out


def han_count(text: str) -> int:
    return sum(chinese.has_han(c) for c in text)


@pytest.mark.parametrize("text, pinyin", [(SENTENCE, SENTENCE_PINYIN), (POLYPHONES, POLYPHONES_PINYIN)])
def test_characters_and_their_pinyin_give_the_same_phonemes(text, pinyin):
    from_characters = speech.synthesize_parts(chinese.plan(text, "cmn"), voice="cmn")
    from_pinyin = speech.synthesize(pinyin, voice="cmn-latn-pinyin")
    assert len(sounds(from_characters)) > 2 * han_count(text)
    assert sounds(from_characters) == sounds(from_pinyin)
    assert visemes(from_characters) == visemes(from_pinyin)


def test_twenty_characters_are_mandarin_without_a_language_switch():
    assert han_count(SENTENCE) == 20
    stream, spoken = speech.text_stream(SENTENCE)  # no voice: Mandarin, chosen for the Han script
    assert spoken.voice == "cmn" and spoken.language.startswith("cmn")
    assert not [name for _, name in spoken.events if name.startswith("(")]
    assert spoken.switches == [] and stream.warnings == []


def test_tone_sandhi():
    cases = {
        "你好": "ni2 hao3", "老鼠": "lao2 shu3", "展览馆": "zhan2 lan2 guan3", "我很好": "wo2 hen2 hao3",
        "我也很好": "wo2 ye3 hen2 hao3", "保管好": "bao2 guan2 hao3",
        "一个": "yi2 ge4", "一天": "yi4 tian1", "一起": "yi4 qi3", "第一": "di4 yi1", "十一": "shi2 yi1",
        "不是": "bu2 shi4", "不好": "bu4 hao3", "银行": "yin2 hang2", "行走": "xing2 zou3",
    }
    assert {han: " ".join(chinese.to_pinyin(han)) for han in cases} == cases


def test_mixed_text_keeps_each_part_in_its_language():
    parts = chinese.plan("我有一个iPhone，它很好用。Hello world!", "cmn")
    assert [(p.voice, p.text.strip()) for p in parts] == [
        ("cmn-latn-pinyin", "wo2 you3 yi2 ge4"), ("en-us", "iPhone"),
        ("cmn-latn-pinyin", ", ta1 hen2 hao3 yong4  ."), ("en-us", "Hello world!")]
    stream, spoken = speech.text_stream("我有一个iPhone，它很好用。Hello world!")
    assert stream.warnings == [] and spoken.alphabet == "ipa"
    # English sounds where the English words are: "world" has its w, ɜː, l, d.
    assert {"w", "l", "d"} <= set(sounds(spoken)) and "ɜː" in "".join(sounds(spoken))
    # Digits among characters are read in Mandarin (三 san1: s, a, n), not in English.
    three = speech.synthesize_parts(chinese.plan("我有3个", "cmn"), voice="cmn")
    assert ["s", "a", "n"] == sounds(three)[4:7] and not three.switches


def test_a_language_switch_is_one_warning_naming_the_words():
    # eSpeak NG's own cmn voice on characters: it reads most of them as English, and says so.
    spoken = speech.synthesize("你好，我是一个会说话的头。", voice="cmn")
    assert spoken.switches and {language for language, _ in spoken.switches} == {"en"}
    (warning,) = spoken.warnings
    assert "'你'" in warning and "'好'" in warning and "as en" in warning
    # A voice that has no Han characters spells them out: named too.
    stream, _ = speech.text_stream("Hello 你好", voice="en-us")
    assert any("'你好'" in w and "letter names" in w for w in stream.warnings)


def test_cantonese_reads_characters_with_its_own_dictionary():
    stream, spoken = speech.text_stream("你好，我係一個識講嘢嘅頭。", voice="yue")
    assert spoken.language.startswith("yue") and spoken.switches == [] and stream.warnings == []
    assert sounds(spoken)[:2] == ["n", "ei"]  # nei5 (你), not Mandarin ni3


def test_japanese_text_is_not_taken_for_chinese():
    assert chinese.auto_voice("こんにちは、世界", "en-us") == "en-us"
    assert chinese.auto_voice("你好世界", "en-us") == "cmn"
    assert chinese.auto_voice("Hello", "en-us") == "en-us"
