"""The transcript: corpus answers as timed words, syllables and phones, and their TextGrid."""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from praatio import textgrid

from core_model.demo.plan import _Take

# Self-talk answers in the spirit of BEAT's English speech prompts.
CORPUS: tuple[str, ...] = (
    "I think the most important thing in my life is my family. My parents live in a small town "
    "near the mountains, and I try to visit them every month. When we are together we cook a big "
    "dinner and talk for hours.",
    "My favourite hobby is playing the guitar. I started when I was twelve years old, and my first "
    "guitar was very cheap. Now I play almost every evening, and it really helps me relax after work.",
    "Last summer I travelled to Japan with two of my friends. We climbed a huge mountain at night to "
    "watch the sunrise. It was cold and dark, but when the sun came up over the clouds it was "
    "absolutely beautiful.",
    "I love cooking, especially pasta. You take a big pot of water, throw in some salt, and wait "
    "until it boils. The sauce is the secret, and my grandmother taught me how to make it.",
    "At work I manage a small team of engineers. Every morning we meet and talk about the problems "
    "from yesterday. Honestly, the hardest part of my job is keeping everyone happy.",
    "When I was a child I wanted to be an astronaut. I used to draw rockets and planets all over the "
    "walls of my room. My mother was not very happy about that.",
    "I think social media has changed the way we talk to each other. People share everything, but "
    "they feel more alone than before. I try to put my phone away when I am with my friends.",
    "My dream is to build a little wooden house by the lake. It would have a big window facing the "
    "water, and a garden with tomatoes and flowers. I could sit there and read all day.",
    "Running is the best way to clear my head. I usually run around the park near my home, about "
    "five miles. Sometimes it hurts, but afterwards I always feel much better.",
    "The best meal I ever had was in a tiny restaurant in Italy. There was no menu, the owner just "
    "brought us whatever he cooked that day. I still remember the smell of the fresh bread.",
    "I am a little afraid of flying. When the plane starts shaking, I hold the seat really tight and "
    "close my eyes. My sister thinks it is funny, but for me it is serious.",
    "Money is important, but it is not everything. I would rather have a simple job that I enjoy "
    "than a huge salary and no free time. Time with the people you love is worth much more.",
    "My favourite season is autumn. The leaves turn red and yellow, and the air smells like rain. "
    "I like to walk through the forest and collect the round chestnuts.",
    "In my free time I play basketball with my neighbours. We are not very good, but we laugh a lot. "
    "Last week I jumped really high and almost touched the ring.",
    "Learning a new language is very hard for me. I tried to learn Spanish, and I studied every day "
    "for a whole year. Now I can order food and ask for directions, and that makes me proud.",
    "I really hate waiting in long lines. At the airport last month the line went all the way to "
    "the door. I was so angry that I almost missed my flight.",
    "My best friend lives on the other side of the world. We talk every Sunday, even though it is "
    "very late for him. He is like a brother to me.",
    "I grew up on a farm with cows, chickens and a big old dog. Every morning I had to carry heavy "
    "buckets of milk across the yard. It was hard work, but I miss those days.",
    "Technology is moving so fast. Ten years ago nobody had a smart phone, and now my grandmother "
    "sends me videos. I wonder what the world will look like in another ten years.",
    "When I feel sad, I listen to music and go for a long walk. Sometimes I call my brother and we "
    "talk about nothing. After that the world feels a little lighter.",
    "The city where I live is very crowded. There are tall buildings everywhere and the streets are "
    "full of cars. I would like to move somewhere quiet, maybe close to the sea.",
    "I think everyone should learn how to swim. When I was young I fell into a deep river, and a "
    "stranger pulled me out. Since that day I have always respected the water.",
    "My favourite film is about a small robot who cleans the earth alone. It has almost no words, "
    "but it made me cry. It shows how much we can say without talking.",
    "Painting helps me think. I take a big white canvas and just start with one line, then another. "
    "I never know what it will become until it is finished.",
    "Honestly, I do not like surprises. When my friends organised a party for my birthday, I opened "
    "the door and everyone screamed. I almost dropped my bag on the floor.",
    "Education is the key to a better future. My parents never went to university, so they pushed "
    "me to study hard. I am really grateful for that now.",
    "I once saw a snake in my kitchen. It was long and green and it was moving under the table. I "
    "jumped onto a chair and screamed for my husband.",
    "Every weekend we go to the market and buy fresh vegetables. The old man at the corner sells the "
    "sweetest apples I have ever tasted. He always gives my daughter one for free.",
    "Being healthy means more than going to the gym. You need to sleep well, eat good food and spend "
    "time outside. I try to keep a balance, but it is not always easy.",
    "If I could change one thing in the world, I would stop people from wasting food. So much food "
    "is thrown away every day. We should share it with those who need it.",
)
_STOPWORD_TEXT = (
    "a about after all almost always am an and another any are as at be been before being but by "
    "can could day did do does each even ever every for from go had has have he her him his how i "
    "if in into is it its just like made make makes me more most much my no not now of on one or "
    "other our out over really so some than that the their them then there these they this those "
    "to too until up us very was way we went were what when where which who whole why will with "
    "would you your"
)
_STOPWORDS = frozenset(_STOPWORD_TEXT.split())
_PHONE_VOWEL, _PHONE_SONORANT, _PHONE_FRICATIVE, _PHONE_STOP = range(4)
_VOWEL_LABELS = ("AA", "EH", "IY", "OW", "UW", "N")


@dataclass
class _Timeline:
    duration: float
    words: list[tuple[float, float, str]]  # (start, end, text), seconds
    stressed: np.ndarray  # (W,) bool
    content: np.ndarray  # (W,) bool
    sentence_starts: np.ndarray  # (S,) seconds
    pauses: np.ndarray  # (P,) midpoints of pauses between sentences, seconds
    phone_start: np.ndarray  # (N,) seconds, touching or with gaps, increasing
    phone_end: np.ndarray
    phone_kind: np.ndarray  # (N,) int, _PHONE_*
    phone_vowel: np.ndarray  # (N,) int, index into speech._FORMANTS (-1 for noise)
    phone_amp: np.ndarray  # (N,) float, loudness
    phone_label: list[str]


def _sentences(answer: str) -> list[list[tuple[str, bool]]]:
    """(word, comma follows) per word, per sentence of one corpus answer."""
    sentences = []
    for sentence in re.split(r"(?<=[.?!])\s+", answer.strip()):
        tokens = re.findall(r"[A-Za-z']+[,]?", sentence)
        words = [(token.rstrip(",").lower(), token.endswith(",")) for token in tokens]
        if words:
            sentences.append(words)
    return sentences


def _syllables(word: str) -> list[tuple[str, str, str]]:
    """(onset consonants, vowel letters, coda consonants) per syllable, from the spelling."""
    letters = word.replace("'", "")
    parts = re.findall(r"[^aeiouy]*[aeiouy]+", letters)
    tail = letters[sum(len(p) for p in parts) :]
    # A final silent "e" (home, life, make) joins the syllable before it.
    if len(parts) > 1 and re.fullmatch(r"[^aeiouyl]+e", parts[-1]):
        tail = parts[-1][:-1] + tail
        parts = parts[:-1]
    if not parts:
        return [("", "", letters)] if letters else []
    syllables = []
    for i, part in enumerate(parts):
        onset = re.match(r"[^aeiouy]*", part).group(0)
        vowels = part[len(onset) :]
        coda = tail if i == len(parts) - 1 else ""
        syllables.append((onset, vowels, coda))
    return syllables


def _consonant_kind(cluster: str) -> int:
    if cluster[:2] in {"sh", "th", "ch", "ph"} or cluster[0] in "sfvzhxj":
        return _PHONE_FRICATIVE
    if cluster[0] in "ptkbdgcq":
        return _PHONE_STOP
    return _PHONE_SONORANT


def _vowel_class(vowels: str) -> int:
    return {"a": 0, "e": 1, "i": 2, "y": 2, "o": 3, "u": 4}[vowels[0]]


_Phone = tuple[int, int, int, int, float, str]  # start ms, end ms, kind, vowel, loudness, label


def _word_phones(
    rng: np.random.Generator, word: str, stressed: bool, rate: float, start_ms: int
) -> list[_Phone]:
    phones: list[_Phone] = []
    cursor = start_ms
    syllables = _syllables(word)
    stressed_syllable = int(rng.integers(len(syllables))) if syllables else 0
    for s, (onset, vowels, coda) in enumerate(syllables):
        stress = stressed and s == stressed_syllable
        loudness = (1.0 if stress else 0.62) * rng.uniform(0.85, 1.1)
        for part, letters in (("onset", onset), ("vowel", vowels), ("coda", coda)):
            if not letters:
                continue
            if part == "vowel":
                kind, vowel = _PHONE_VOWEL, _vowel_class(letters)
                length = int(rng.integers(85, 150) * rate * (1.35 if stress else 1.0))
                label, amp = _VOWEL_LABELS[vowel], loudness
            else:
                kind = _consonant_kind(letters)
                vowel = 5 if kind == _PHONE_SONORANT else -1
                length = int(rng.integers(45, 75) * rate) + 10 * min(len(letters) - 1, 2)
                label, amp = letters.upper(), loudness * (1.0 if part == "onset" else 0.8)
            phones.append((cursor, cursor + length, kind, vowel, amp, label))
            cursor += length
    return phones


def _make_timeline(rng: np.random.Generator, take: _Take, seconds: float) -> _Timeline:
    rate = take.speaker[4]
    limit_ms = int(round((seconds - 0.3) * 1000))
    t_ms = int(rng.integers(400, 800))
    words: list[tuple[int, int, str]] = []
    stressed: list[bool] = []
    phones: list[_Phone] = []
    sentence_starts: list[int] = []
    pauses: list[int] = []
    order = rng.permutation(len(CORPUS))
    for answer_index in itertools.count():
        for sentence in _sentences(CORPUS[order[answer_index % len(CORPUS)]]):
            sentence_words, sentence_phones, sentence_stress = [], [], []
            cursor = t_ms
            for position, (word, comma) in enumerate(sentence):
                is_stressed = bool(word not in _STOPWORDS and rng.random() < 0.6) or (
                    position == 0 and rng.random() < 0.3
                )
                word_phones = _word_phones(rng, word, is_stressed, rate, cursor)
                sentence_words.append((cursor, word_phones[-1][1], word))
                sentence_phones += word_phones
                sentence_stress.append(is_stressed)
                cursor = word_phones[-1][1]
                if comma:
                    cursor += int(rng.integers(150, 350))
                elif rng.random() < 0.1:
                    cursor += int(rng.integers(50, 150))
            if cursor > limit_ms:
                if not words:
                    # A take too short for one sentence keeps the words that fit.
                    keep = [w for w in sentence_words if w[1] <= limit_ms]
                    words += keep
                    stressed += sentence_stress[: len(keep)]
                    if keep:
                        phones += [p for p in sentence_phones if p[1] <= keep[-1][1]]
                        sentence_starts.append(t_ms)
                break
            sentence_starts.append(t_ms)
            words += sentence_words
            stressed += sentence_stress
            phones += sentence_phones
            gap = int(rng.integers(450, 900))
            pauses.append(cursor + gap // 2)
            t_ms = cursor + gap
        else:
            t_ms += int(rng.integers(500, 1000))  # a longer pause between answers
            continue
        break
    ms = 1000.0
    return _Timeline(
        duration=float(seconds),
        words=[(a / ms, b / ms, text) for a, b, text in words],
        stressed=np.array(stressed, dtype=bool),
        content=np.array([w[2] not in _STOPWORDS for w in words], dtype=bool),
        sentence_starts=np.array(sentence_starts, dtype=np.float64) / ms,
        pauses=np.array([p for p in pauses if p < limit_ms], dtype=np.float64) / ms,
        phone_start=np.array([p[0] for p in phones], dtype=np.float64) / ms,
        phone_end=np.array([p[1] for p in phones], dtype=np.float64) / ms,
        phone_kind=np.array([p[2] for p in phones], dtype=np.int64),
        phone_vowel=np.array([p[3] for p in phones], dtype=np.int64),
        phone_amp=np.array([p[4] for p in phones], dtype=np.float64),
        phone_label=[p[5] for p in phones],
    )


def _write_textgrid(timeline: _Timeline, path: Path) -> None:
    grid = textgrid.Textgrid()
    grid.addTier(textgrid.IntervalTier("words", timeline.words, 0.0, timeline.duration))
    phones = list(zip(timeline.phone_start, timeline.phone_end, timeline.phone_label, strict=True))
    phone_entries = [(float(a), float(b), label) for a, b, label in phones]
    grid.addTier(textgrid.IntervalTier("phones", phone_entries, 0.0, timeline.duration))
    grid.save(str(path), format="long_textgrid", includeBlankSpaces=True)
