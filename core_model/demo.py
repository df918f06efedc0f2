"""Synthetic BEAT-format takes for demos and tests: motion, speech, words, face and raters' labels.

``make_demo_data`` writes, per take ``<stem>`` (BEAT naming ``<speaker>_<name>_<recType>_<seq>_<seq>``):

    OUT/<stem>.bvh                      120 fps, BEAT's 75-joint skeleton, 228 channels, centimetres, Y up
    OUT/<stem>.wav                      16 kHz mono 16-bit speech-like audio
    OUT/<stem>.TextGrid                 Praat long format, tiers "words" and "phones"
    OUT/<stem>.json                     60 fps facial blendshapes, 51 ARKit names
    OUT/raters/<rater>/sem/<stem>.txt   each synthetic rater's semantic gesture segments
    OUT/raters/<rater>/emo/<stem>.csv   each synthetic rater's emotion segments
    OUT/sem/<stem>.txt, OUT/emo/<stem>.csv   a copy of the first rater's files

Skeleton conventions: X points to the character's left, Y up, Z forward; the rest pose of the
offsets is a T-pose. Hips channels are ``Xposition Yposition Zposition Zrotation Yrotation
Xrotation``, every other joint ``Zrotation Yrotation Xrotation``, composed in file order
(R = Rz · Ry · Rx, the usual BVH reading). Hips OFFSET is zero and its Yposition carries the
~100 cm height, so readers that add or replace the root offset agree.

The gestures in the motion are the hidden truth behind the labels: every rater sees each of them
with some probability and reports it with jittered edges, a sometimes different level, and
sometimes a neighbouring word as keyword. Everything is drawn from ``numpy.random`` generators
seeded from ``seed`` and the take's index, so the same arguments give the same bytes.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from praatio import textgrid
from scipy.ndimage import gaussian_filter1d
from scipy.signal import butter, lfilter

from core_model.formats import (
    SEM_LEVEL_LABELS,
    Audio,
    BvhMotion,
    EmoRow,
    FacialFrames,
    SemRow,
    write_bvh,
    write_emo,
    write_facial,
    write_sem,
    write_wav,
)
from core_model.skeleton import BEAT_HIERARCHY

BVH_FPS = 120
FACE_FPS = 60
SAMPLE_RATE = 16000

# ARKit's 52 blendshapes (Live Link Face order) less tongueOut: BEAT's 51 facial dims.
ARKIT_BLENDSHAPES: tuple[str, ...] = (
    "eyeBlinkLeft",
    "eyeLookDownLeft",
    "eyeLookInLeft",
    "eyeLookOutLeft",
    "eyeLookUpLeft",
    "eyeSquintLeft",
    "eyeWideLeft",
    "eyeBlinkRight",
    "eyeLookDownRight",
    "eyeLookInRight",
    "eyeLookOutRight",
    "eyeLookUpRight",
    "eyeSquintRight",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawRight",
    "jawOpen",
    "mouthClose",
    "mouthFunnel",
    "mouthPucker",
    "mouthLeft",
    "mouthRight",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "noseSneerLeft",
    "noseSneerRight",
)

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
_SELF_WORDS = frozenset({"i", "me", "my", "myself", "we"})
_POINT_WORDS = frozenset(
    {"you", "here", "there", "this", "that", "he", "him", "they", "those", "everyone", "people"}
)
_ICONIC_TEXT = (
    "big small huge tiny little tall long high round deep heavy tight mountain mountains house "
    "window pot throw climbed rockets planets walls draw build run running shaking hold jumped "
    "carry buckets buildings streets swim river pulled canvas line lines snake moving table chair "
    "door opened dropped ring guitar cook cooked sunrise sun clouds lake garden leaves walk plane "
    "fell screamed fast"
)
# Words that invite an iconic gesture (size, shape, action).
_ICONIC_WORDS = frozenset(_ICONIC_TEXT.split())

# Speaker id, name, body scale, base f0 (Hz), speech-rate factor, gesture energy.
_SPEAKERS: tuple[tuple[int, str, float, float, float, float], ...] = (
    (2, "scott", 1.00, 118.0, 1.00, 1.00),
    (4, "lawrence", 1.03, 104.0, 1.08, 0.85),
    (6, "carla", 0.93, 205.0, 0.95, 1.15),
    (8, "catherine", 0.95, 192.0, 1.03, 0.95),
)
# Speech sequence ids per emotion class (docs/design/formats.md#emotion-from-the-sequence-id); conversation is 1-12 and neutral.
_EMOTION_SEQUENCES = {
    0: (1, 64),
    1: (65, 72),
    2: (73, 80),
    3: (81, 86),
    4: (87, 94),
    5: (95, 102),
    6: (103, 110),
    7: (111, 118),
}
_SPEECH_EMOTION_ORDER = (1, 0, 3, 2, 5, 4, 6, 7)
_CONVERSATION_SEQUENCES = (1, 12)
# The classes a rater plausibly confuses with each class.
_EMOTION_NEIGHBOURS = {
    0: (1, 4, 3),
    1: (5, 0),
    2: (4, 7),
    3: (0, 6),
    4: (2, 7),
    5: (1, 6),
    6: (5, 3),
    7: (4, 2),
}


@dataclass(frozen=True)
class _RaterProfile:
    name: str
    detect: float  # chance of marking a true gesture (beats are missed more often)
    jitter: float  # s.d. of edge jitter, seconds
    bias: float  # systematic shift of both edges, seconds
    p_shift: float  # chance of moving the intensity one step within the type
    p_confuse: float  # chance of picking a neighbouring gesture type
    p_neighbour: float  # chance of naming the neighbouring word as keyword
    p_false: float  # chance of marking a beat on a stressed word where there was none
    p_emotion_stretch: float  # chance of labelling a stretch of the take differently


_RATERS: tuple[_RaterProfile, ...] = (
    _RaterProfile("rater_a", 0.93, 0.06, 0.00, 0.12, 0.05, 0.05, 0.01, 0.3),
    _RaterProfile("rater_b", 0.86, 0.11, 0.05, 0.25, 0.12, 0.12, 0.03, 0.6),
    _RaterProfile("rater_c", 0.80, 0.16, -0.04, 0.30, 0.18, 0.18, 0.04, 0.5),
    _RaterProfile("rater_d", 0.75, 0.20, 0.08, 0.35, 0.20, 0.20, 0.05, 0.7),
)

# Stream ids for the per-take random generators, so each part is independent of the others.
_TIMELINE, _EVENTS, _MOTION, _AUDIO, _FACE, _EMOTION, _RATER_BASE = range(7)
_PLAN_KEY = 2**32 - 1

_PHONE_VOWEL, _PHONE_SONORANT, _PHONE_FRICATIVE, _PHONE_STOP = range(4)
_VOWEL_LABELS = ("AA", "EH", "IY", "OW", "UW", "N")
# F1-F3 (Hz) of a male voice for a, e, i, o, u and a nasal/sonorant murmur.
_FORMANTS = (
    (730.0, 1090.0, 2440.0),
    (530.0, 1840.0, 2480.0),
    (300.0, 2250.0, 3000.0),
    (570.0, 840.0, 2410.0),
    (320.0, 900.0, 2240.0),
    (260.0, 1150.0, 2500.0),
)


@dataclass(frozen=True)
class _Take:
    stem: str
    speaker: tuple[int, str, float, float, float, float]
    rec_type: int
    emotion: int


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
    phone_vowel: np.ndarray  # (N,) int, index into _FORMANTS (-1 for noise)
    phone_amp: np.ndarray  # (N,) float, loudness
    phone_label: list[str]


@dataclass(frozen=True)
class _Gesture:
    level: int  # 1 beat, 2-4 deictic, 5-7 iconic, 8-10 metaphoric
    start: float
    stroke: float  # when the stroke hits, on the keyword
    hold_end: float
    end: float
    word: int  # index of the word the stroke sits on
    right: bool
    left: bool
    variant: str  # "beat", "point", "self", "iconic", "metaphoric"
    gain: float


def make_demo_data(
    out_dir: str | Path,
    *,
    takes: int = 4,
    seconds: float = 30.0,
    seed: int = 0,
    raters: int = 3,
) -> list[str]:
    """Return the stems of the synthetic BEAT takes (and raters' labels) written under out_dir."""
    if takes < 1:
        raise ValueError(f"takes must be at least 1, got {takes}")
    if not seconds >= 2.0:
        raise ValueError(f"seconds must be at least 2, got {seconds}")
    if not 1 <= raters <= len(_RATERS):
        raise ValueError(f"raters must be between 1 and {len(_RATERS)}, got {raters}")
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    out = Path(out_dir)
    rater_profiles = _RATERS[:raters]
    for folder in ("sem", "emo"):
        (out / folder).mkdir(parents=True, exist_ok=True)
        for profile in rater_profiles:
            (out / "raters" / profile.name / folder).mkdir(parents=True, exist_ok=True)

    stems = []
    for index, take in enumerate(_plan_takes(takes, seed)):
        rngs = [_rng(seed, index, stream) for stream in range(_RATER_BASE + len(rater_profiles))]
        timeline = _make_timeline(rngs[_TIMELINE], take, seconds)
        gestures = _make_gestures(rngs[_EVENTS], timeline, take)
        samples = _synthesise_speech(rngs[_AUDIO], timeline, take)

        write_bvh(_make_motion(rngs[_MOTION], timeline, gestures, take), out / f"{take.stem}.bvh")
        write_wav(Audio(samples=samples, sample_rate=SAMPLE_RATE), out / f"{take.stem}.wav")
        _write_textgrid(timeline, out / f"{take.stem}.TextGrid")
        facial = _make_facial(rngs[_FACE], timeline, samples, take)
        write_facial(facial, out / f"{take.stem}.json")

        for r, profile in enumerate(rater_profiles):
            rater_rng = rngs[_RATER_BASE + r]
            sem_rows = _rate_gestures(rater_rng, profile, timeline, gestures)
            emo_rows = _rate_emotion(rater_rng, profile, timeline, take.emotion)
            folders = [out / "raters" / profile.name]
            if r == 0:
                folders.append(out)
            for folder in folders:
                write_sem(folder / "sem" / f"{take.stem}.txt", sem_rows)
                write_emo(folder / "emo" / f"{take.stem}.csv", emo_rows)
        stems.append(take.stem)
    return stems


def _rng(seed: int, take_index: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(take_index, stream)))


def _plan_takes(count: int, seed: int) -> list[_Take]:
    rng = _rng(seed, _PLAN_KEY, 0)
    used: set[tuple[int, int, int]] = set()
    plan = []
    speech_count = 0
    for index in range(count):
        speaker = _SPEAKERS[index % len(_SPEAKERS)]
        speaker_id = speaker[0]
        first, last = _CONVERSATION_SEQUENCES
        free = [s for s in range(first, last + 1) if (speaker_id, 1, s) not in used]
        # Takes 3, 8, 13, ... are conversations (always neutral), rotating over the speakers.
        if index % 5 == 3 and free:
            rec_type, emotion = 1, 0
        else:
            rec_type, free = 0, []
            wanted = speech_count % len(_SPEECH_EMOTION_ORDER)
            speech_count += 1
            for emotion in _SPEECH_EMOTION_ORDER[wanted:] + _SPEECH_EMOTION_ORDER[:wanted]:
                first, last = _EMOTION_SEQUENCES[emotion]
                free = [s for s in range(first, last + 1) if (speaker_id, 0, s) not in used]
                if free:
                    break
            if not free:
                raise ValueError(f"takes={count} is more than BEAT's sequences for the speakers")
        sequence = int(rng.choice(free))
        used.add((speaker_id, rec_type, sequence))
        stem = f"{speaker_id}_{speaker[1]}_{rec_type}_{sequence}_{sequence}"
        plan.append(_Take(stem=stem, speaker=speaker, rec_type=rec_type, emotion=emotion))
    return plan


# --------------------------------------------------------------------------------------------
# Words, syllables and phones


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


# --------------------------------------------------------------------------------------------
# Gestures: the hidden truth behind the motion and the labels


def _make_gestures(rng: np.random.Generator, timeline: _Timeline, take: _Take) -> list[_Gesture]:
    energy = take.speaker[5]
    gestures: list[_Gesture] = []
    busy_until = 0.15
    last = timeline.duration - 0.15
    for w, (start, end, text) in enumerate(timeline.words):
        variant = ""
        if text in _SELF_WORDS and rng.random() < 0.18 * energy:
            variant = "self"
        elif text in _POINT_WORDS and rng.random() < 0.4 * energy:
            variant = "point"
        elif text in _ICONIC_WORDS and rng.random() < 0.65 * energy:
            variant = "iconic"
        elif timeline.content[w] and len(text) >= 5 and rng.random() < 0.3 * energy:
            variant = "metaphoric"
        if variant:
            stroke = start + rng.uniform(0.03, 0.12)
            g_start = stroke - rng.uniform(0.35, 0.6)
            hold_end = max(end, stroke + 0.25) + rng.uniform(0.1, 0.6)
            g_end = hold_end + rng.uniform(0.45, 0.8)
            if g_start >= busy_until and g_end <= last:
                base = {"self": 2, "point": 2, "iconic": 5, "metaphoric": 8}[variant]
                intensity = int(rng.choice(3, p=[0.45, 0.35, 0.2]))
                if variant == "iconic":
                    right, left = True, bool(rng.random() < 0.75)
                elif variant == "metaphoric":
                    # Right hand alone, both hands, or left hand alone.
                    side = rng.random()
                    right, left = side < 0.85, side >= 0.45
                else:
                    right = bool(rng.random() < 0.8)
                    left = not right
                gestures.append(
                    _Gesture(
                        level=base + intensity,
                        start=g_start,
                        stroke=stroke,
                        hold_end=hold_end,
                        end=g_end,
                        word=w,
                        right=right,
                        left=left,
                        variant=variant,
                        gain=(0.75 + 0.15 * intensity) * rng.uniform(0.85, 1.15) * energy**0.5,
                    )
                )
                busy_until = g_end + 0.05
                continue
        if timeline.stressed[w] and rng.random() < 0.6 * energy:
            stroke = start + min(0.12, 0.4 * (end - start))
            g_start = stroke - rng.uniform(0.15, 0.22)
            g_end = stroke + rng.uniform(0.22, 0.32)
            if g_start >= busy_until and g_end <= last:
                side = rng.random()
                gestures.append(
                    _Gesture(
                        level=1,
                        start=g_start,
                        stroke=stroke,
                        hold_end=stroke,
                        end=g_end,
                        word=w,
                        right=side < 0.85,
                        left=side >= 0.6,
                        variant="beat",
                        gain=rng.uniform(0.8, 1.2) * energy**0.5,
                    )
                )
                busy_until = g_end + 0.05
    return gestures


# --------------------------------------------------------------------------------------------
# Motion

# Per-arm control signals in degrees, for the right arm; the left mirrors Z and Y rotations.
_CONTROLS = (
    "arm_lower",  # Arm Z: lowers the T-pose arm to the side
    "arm_flex",  # Arm Y: swings the arm forward
    "arm_twist",  # Arm X: internal rotation, brings the forearm across the body
    "elbow",  # ForeArm Y: flexes the elbow forward
    "forearm_twist",  # ForeArm X: negative turns the palm up
    "wrist_flex",  # Hand Z
    "wrist_dev",  # Hand Y
    "curl",  # finger curl
    "index_open",  # index finger straightening (pointing)
    "thumb",  # thumb curl
    "clavicle",  # Shoulder Z: shrug with raised arms
)
_REST = np.array([78.0, 6.0, 4.0, 14.0, 0.0, 8.0, 0.0, 18.0, 0.0, 10.0, 0.0])
_IDLE_AMPLITUDE = np.array([1.5, 1.5, 1.5, 2.0, 3.0, 2.0, 1.5, 2.5, 0.0, 2.0, 0.3])
_APEX = {
    "beat": np.array([-3.0, 9.0, 2.0, 26.0, -15.0, 12.0, 0.0, 6.0, 0.0, 3.0, 0.0]),
    "point": np.array([-22.0, 62.0, -4.0, 8.0, 35.0, -5.0, 0.0, 55.0, 68.0, 20.0, -4.0]),
    "self": np.array([-8.0, 28.0, 45.0, 92.0, 25.0, -10.0, 0.0, 4.0, 0.0, 0.0, 0.0]),
    "iconic": np.array([-32.0, 40.0, 8.0, 62.0, -45.0, -10.0, 5.0, -10.0, 0.0, -5.0, -3.0]),
    "metaphoric": np.array([-16.0, 34.0, 4.0, 72.0, -78.0, -18.0, 0.0, -12.0, 0.0, -6.0, -2.0]),
}
# Hold value as a share of the peak: an iconic or pointing hold stays, a beat has none.
_HOLD_SHARE = {"beat": 0.0, "point": 0.92, "self": 0.9, "iconic": 0.85, "metaphoric": 0.8}


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, ...], sigma: float) -> np.ndarray:
    """Gaussian-smoothed white noise along axis 0 (sigma in samples) with unit standard deviation."""
    # Smoothing a coarse grid and interpolating is much cheaper than a wide kernel on every sample.
    step = max(1, int(sigma // 4))
    coarse_sigma = sigma / step
    coarse = rng.standard_normal((shape[0] // step + 2, *shape[1:]))
    # Filtered white noise has s.d. 1/sqrt(2*sqrt(pi)*sigma); scale it back to 1.
    coarse = gaussian_filter1d(coarse, coarse_sigma, axis=0, mode="wrap")
    coarse *= np.sqrt(2 * np.sqrt(np.pi) * coarse_sigma)
    position = np.arange(shape[0]) / step
    left = position.astype(np.int64)
    weight = (position - left).reshape(-1, *([1] * (len(shape) - 1)))
    return coarse[left] * (1.0 - weight) + coarse[left + 1] * weight


def _pulse_train(
    times: np.ndarray, amps: np.ndarray, n: int, fps: float, sigma: float
) -> np.ndarray:
    """Gaussian bumps of peak ``amps`` at ``times`` on an n-frame grid."""
    impulses = np.zeros(n)
    frames = np.clip(np.round(times * fps).astype(np.int64), 0, n - 1)
    np.add.at(impulses, frames, amps)
    return gaussian_filter1d(impulses, sigma, mode="constant") * np.sqrt(2 * np.pi) * sigma


def _gesture_controls(gestures: list[_Gesture], t: np.ndarray) -> np.ndarray:
    """(T, 2·C + 1) deltas from rest: right-arm controls, left-arm controls, torso lean."""
    n_controls = len(_CONTROLS)
    times = [0.0]
    values = [np.zeros(2 * n_controls + 1)]
    for g in gestures:
        delta = _APEX[g.variant] * g.gain
        sides = np.concatenate([delta * g.right, delta * g.left, [g.gain * (g.level >= 2)]])
        if g.variant == "beat":
            keys = [(g.start, 0.0), (g.stroke, 1.0), (g.end, 0.0)]
        else:
            peak = g.stroke + 0.12  # the arm arrives just after the stroke starts
            keys = [
                (g.start, 0.0),
                (peak, 1.0),
                (g.hold_end, _HOLD_SHARE[g.variant]),
                (g.end, 0.0),
            ]
        for time, share in keys:
            times.append(time)
            values.append(sides * share)
    times.append(max(t[-1], times[-1]) + 1.0)
    values.append(np.zeros(2 * n_controls + 1))
    xp = np.array(times)
    fp = np.array(values)
    track = np.stack([np.interp(t, xp, fp[:, c]) for c in range(fp.shape[1])], axis=1)
    return gaussian_filter1d(track, 3.0, axis=0, mode="nearest")


def _skeleton_offsets(scale: float) -> dict[str, tuple[float, float, float]]:
    right = {
        "Hips": (0.0, 0.0, 0.0),
        "Spine": (0.0, 9.0, -1.0),
        "Spine1": (0.0, 10.0, 0.0),
        "Spine2": (0.0, 10.0, 0.5),
        "Spine3": (0.0, 10.0, 0.5),
        "Neck": (0.0, 12.0, 1.0),
        "Neck1": (0.0, 5.0, 1.0),
        "Head": (0.0, 5.0, 1.0),
        "HeadEnd": (0.0, 17.0, 0.0),
        "RightShoulder": (-3.0, 9.0, 0.0),
        "RightArm": (-15.0, 0.0, 0.0),
        "RightForeArm": (-28.0, 0.0, 0.0),
        "RightHand": (-25.0, 0.0, 0.0),
        "RightHandMiddle1": (-9.5, 0.0, 0.3),
        "RightHandMiddle2": (-4.5, 0.0, 0.0),
        "RightHandMiddle3": (-3.0, 0.0, 0.0),
        "RightHandMiddle4": (-2.2, 0.0, 0.0),
        "RightHandRing": (-3.0, -0.2, -1.2),
        "RightHandRing1": (-6.0, 0.0, -0.3),
        "RightHandRing2": (-4.2, 0.0, 0.0),
        "RightHandRing3": (-2.8, 0.0, 0.0),
        "RightHandRing4": (-2.1, 0.0, 0.0),
        "RightHandPinky": (-2.8, -0.3, -2.4),
        "RightHandPinky1": (-5.5, 0.0, -0.5),
        "RightHandPinky2": (-3.2, 0.0, 0.0),
        "RightHandPinky3": (-2.2, 0.0, 0.0),
        "RightHandPinky4": (-1.8, 0.0, 0.0),
        "RightHandIndex": (-3.0, 0.0, 1.2),
        "RightHandIndex1": (-6.5, 0.0, 0.6),
        "RightHandIndex2": (-4.0, 0.0, 0.0),
        "RightHandIndex3": (-2.6, 0.0, 0.0),
        "RightHandIndex4": (-2.0, 0.0, 0.0),
        "RightHandThumb1": (-2.0, -1.0, 2.5),
        "RightHandThumb2": (-3.0, -0.5, 2.0),
        "RightHandThumb3": (-3.0, 0.0, 1.2),
        "RightHandThumb4": (-2.5, 0.0, 0.8),
        "RightUpLeg": (-9.0, -3.0, 0.0),
        "RightLeg": (0.0, -44.0, 0.0),
        "RightFoot": (0.0, -43.0, -1.0),
        "RightForeFoot": (0.0, -6.0, 8.0),
        "RightToeBase": (0.0, -2.0, 7.0),
        "RightToeBaseEnd": (0.0, 0.0, 5.0),
    }
    offsets = {}
    for name, (x, y, z) in right.items():
        offsets[name] = (x * scale, y * scale, z * scale)
        if name.startswith("Right"):
            offsets["Left" + name[5:]] = (-x * scale, y * scale, z * scale)
    return offsets


def _make_motion(
    rng: np.random.Generator, timeline: _Timeline, gestures: list[_Gesture], take: _Take
) -> BvhMotion:
    scale = take.speaker[2]
    n = int(round(timeline.duration * BVH_FPS))
    t = np.arange(n) / BVH_FPS
    names = [name for name, _ in BEAT_HIERARCHY]
    index = {name: i for i, name in enumerate(names)}
    parents = np.array([index[p] if p else -1 for _, p in BEAT_HIERARCHY], dtype=np.int64)
    offsets_by_name = _skeleton_offsets(scale)
    offsets = np.array([offsets_by_name[name] for name in names], dtype=np.float64)
    has_child = np.zeros(len(names), dtype=bool)
    has_child[parents[parents >= 0]] = True
    end_sites = []
    for j in np.flatnonzero(~has_child):
        tip = offsets[j] / max(np.linalg.norm(offsets[j]), 1e-9) * 2.0 * scale
        end_sites.append((int(j), np.round(tip, 4)))
    rotation = ("Zrotation", "Yrotation", "Xrotation")
    channels = [("Xposition", "Yposition", "Zposition", *rotation)] + [rotation] * (len(names) - 1)
    frames = np.zeros((n, 6 + 3 * (len(names) - 1)))

    def column(joint: str) -> int:
        j = index[joint]
        return 3 if j == 0 else 6 + 3 * (j - 1)

    def set_rotation(
        joint: str, z: np.ndarray | float, y: np.ndarray | float, x: np.ndarray | float
    ) -> None:
        c = column(joint)
        frames[:, c] = z
        frames[:, c + 1] = y
        frames[:, c + 2] = x

    # Trunk: slow sway, breathing and a counter-rotating spine; nods on stressed words.
    sway = _smooth_noise(rng, (n, 12), sigma=1.2 * BVH_FPS)
    breath = np.sin(2 * np.pi * 0.24 * t + rng.uniform(0, 2 * np.pi))
    controls = _gesture_controls(gestures, t)
    n_controls = len(_CONTROLS)
    lean = controls[:, 2 * n_controls]
    frames[:, 0] = 1.0 * sway[:, 0]
    frames[:, 1] = 100.0 * scale + 0.25 * breath
    frames[:, 2] = 0.6 * sway[:, 1] + 0.6 * lean
    hips_z, hips_y, hips_x = 0.8 * sway[:, 2], 2.0 * sway[:, 3], 0.5 * sway[:, 4]
    set_rotation("Hips", hips_z, hips_y, hips_x)
    for k, joint in enumerate(("Spine", "Spine1", "Spine2", "Spine3")):
        set_rotation(
            joint,
            0.4 * sway[:, 5] - hips_z / 4,
            0.5 * sway[:, 6] - hips_y / 4,
            0.3 * breath * (k % 2 * 2 - 1) + 0.6 * lean + 0.3 * sway[:, 7],
        )
    words = timeline.words
    stressed_starts = np.array([w[0] for w, s in zip(words, timeline.stressed, strict=True) if s])
    nod_amps = rng.uniform(1.5, 4.0, size=len(stressed_starts))
    nod = _pulse_train(stressed_starts + 0.05, nod_amps, n, BVH_FPS, sigma=0.08 * BVH_FPS)
    for share, joint in ((0.3, "Neck"), (0.3, "Neck1"), (0.4, "Head")):
        set_rotation(
            joint,
            share * 2.0 * sway[:, 8],
            share * 5.0 * sway[:, 9],
            share * (3.0 * sway[:, 10] + nod) - (0.5 * lean if joint == "Neck" else 0.0),
        )
    # Legs stand still: undo the hips rotation at the hip joints.
    for side in ("Right", "Left"):
        set_rotation(side + "UpLeg", -hips_z, -hips_y, -hips_x)
        set_rotation(side + "Leg", 0.0, 0.0, 2.0 + 0.3 * sway[:, 11])
        set_rotation(side + "Foot", 0.0, 0.0, -2.0)

    # Arms: rest pose + idle drift + gesture deltas, mirrored for the left arm.
    idle = _smooth_noise(rng, (n, 2, n_controls), sigma=0.8 * BVH_FPS) * _IDLE_AMPLITUDE
    arm = _REST + idle + controls[:, : 2 * n_controls].reshape(n, 2, n_controls)
    finger_noise = _smooth_noise(rng, (n, 2, 5), sigma=0.5 * BVH_FPS) * 4.0
    for s, side in enumerate(("Right", "Left")):
        mirror = 1.0 if side == "Right" else -1.0
        a = arm[:, s]
        c = dict(zip(_CONTROLS, a.T, strict=True))
        set_rotation(side + "Shoulder", mirror * c["clavicle"], 0.0, 0.0)
        set_rotation(side + "Arm", mirror * c["arm_lower"], mirror * c["arm_flex"], c["arm_twist"])
        set_rotation(side + "ForeArm", 0.0, mirror * c["elbow"], c["forearm_twist"])
        set_rotation(side + "Hand", mirror * c["wrist_flex"], mirror * c["wrist_dev"], 0.0)
        hand = side + "Hand"
        for f, (finger, share) in enumerate(
            (("Index", 0.85), ("Middle", 1.0), ("Ring", 1.1), ("Pinky", 1.2))
        ):
            curl = c["curl"] * share + finger_noise[:, s, f]
            if finger == "Index":
                curl = np.maximum(curl - c["index_open"], -5.0)
            if finger != "Middle":
                set_rotation(f"{hand}{finger}", mirror * 0.1 * curl, 0.0, 0.0)
            for k, weight in ((1, 0.9), (2, 1.0), (3, 0.7), (4, 0.3)):
                set_rotation(f"{hand}{finger}{k}", mirror * weight * curl, 0.0, 0.0)
        thumb = c["thumb"] + finger_noise[:, s, 4]
        set_rotation(f"{hand}Thumb1", mirror * 0.3 * thumb, mirror * 0.6 * thumb, 0.0)
        for k, weight in ((2, 0.7), (3, 0.6), (4, 0.3)):
            set_rotation(f"{hand}Thumb{k}", mirror * weight * thumb, 0.0, 0.0)

    return BvhMotion(
        joint_names=names,
        parents=parents,
        offsets=offsets,
        channels=channels,
        end_sites=end_sites,
        frames=np.round(frames, 4),
        frame_time=1.0 / BVH_FPS,
    )


# --------------------------------------------------------------------------------------------
# Audio


def _upsample(control: np.ndarray, n: int) -> np.ndarray:
    """Linear interpolation of a 1 kHz control signal to n samples at SAMPLE_RATE."""
    step = SAMPLE_RATE // 1000
    frac = np.arange(step) / step
    rows = control[:-1, None] + (control[1:] - control[:-1])[:, None] * frac
    return rows.ravel()[:n]


def _resonator(centre: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of a second-order band-pass around centre (Hz), float32 for speed."""
    b, a = butter(1, [centre - width / 2, centre + width / 2], btype="band", fs=SAMPLE_RATE)
    return b.astype(np.float32), a.astype(np.float32)


def _synthesise_speech(rng: np.random.Generator, timeline: _Timeline, take: _Take) -> np.ndarray:
    """float32 mono samples at SAMPLE_RATE: formant-filtered voicing and noisy consonants."""
    n = int(round(timeline.duration * SAMPLE_RATE))
    signal = np.zeros(n)
    if len(timeline.phone_start):
        # Envelopes live on a 1 ms grid (phone edges are whole milliseconds) and are
        # interpolated to the sample rate, which keeps long takes fast.
        ms = np.arange(n // (SAMPLE_RATE // 1000) + 2) / 1000.0
        phone = np.clip(np.searchsorted(timeline.phone_start, ms, side="right") - 1, 0, None)
        start = timeline.phone_start[phone]
        length = timeline.phone_end[phone] - start
        inside = (ms >= start) & (ms < start + length)
        kind = np.where(inside, timeline.phone_kind[phone], -1)
        vowel = np.where(inside, timeline.phone_vowel[phone], -1)
        u = np.clip((ms - start) / length, 0.0, 1.0)
        amp = timeline.phone_amp[phone] * inside

        # Voiced source: a sawtooth on a wandering f0 that declines over each sentence.
        base_f0 = take.speaker[3]
        sentence = np.searchsorted(timeline.sentence_starts, ms, side="right") - 1
        since_sentence = ms - timeline.sentence_starts[np.clip(sentence, 0, None)]
        declination = 1.12 - 0.05 * np.minimum(since_sentence, 5.0)
        wander = _smooth_noise(rng, (len(ms),), sigma=250.0)
        stress_t = timeline.phone_start[timeline.phone_amp >= 0.85]
        bump = _pulse_train(stress_t + 0.06, np.full(len(stress_t), 0.12), len(ms), 1000.0, 60.0)
        f0 = np.clip(
            base_f0 * declination * (1.0 + 0.06 * wander + bump), 0.8 * base_f0, 1.45 * base_f0
        )
        f0 = _upsample(f0, n) * (1.0 + 0.004 * rng.standard_normal(n))  # with jitter
        phase = np.cumsum(f0) / SAMPLE_RATE
        source = 2.0 * (phase % 1.0) - 1.0

        voiced = amp * np.minimum(1.0, np.minimum(u / 0.2, (1.0 - u) / 0.3))
        voiced *= (kind == _PHONE_VOWEL) + 0.35 * (kind == _PHONE_SONORANT)
        formant_scale = 1.0 if base_f0 < 150 else 1.15
        # A -200 dB dither keeps the filters' decaying states out of slow subnormal numbers.
        source = source.astype(np.float32)
        dither = (1e-10 * rng.standard_normal(n)).astype(np.float32)
        # F1 and F2 depend on the vowel; F3 varies little, so one resonator serves all of them.
        for v, formants in enumerate(_FORMANTS):
            mask = vowel == v
            if mask.any():
                excitation = source * _upsample(voiced * mask, n).astype(np.float32) + dither
                for formant, gain, width in zip(
                    formants[:2], (1.0, 0.55), (90.0, 130.0), strict=True
                ):
                    signal += gain * lfilter(
                        *_resonator(formant * formant_scale, width), excitation
                    )
        excitation = source * _upsample(voiced, n).astype(np.float32) + dither
        signal += 0.25 * lfilter(*_resonator(2500.0 * formant_scale, 180.0), excitation)

        noise = rng.standard_normal(n)
        hiss = amp * np.minimum(1.0, np.minimum(u / 0.25, (1.0 - u) / 0.25))
        hiss *= kind == _PHONE_FRICATIVE
        # A stop is a closure (silence) then a burst that decays quickly.
        burst = amp * (u >= 0.55) * np.exp(-np.maximum(u - 0.55, 0.0) * length / 0.012)
        burst *= kind == _PHONE_STOP
        for envelope, gain, band in ((hiss, 0.35, (2500.0, 7000.0)), (burst, 0.6, (800.0, 5000.0))):
            b, a = butter(2, band, btype="band", fs=SAMPLE_RATE)
            signal += gain * lfilter(b, a, noise * _upsample(envelope, n) + dither)

        # Level speech to an RMS of 0.1 and round off the rare peaks instead of clipping them.
        speaking = _upsample(inside.astype(np.float64), n) > 0
        rms = np.sqrt(np.mean(signal[speaking] ** 2)) if speaking.any() else 0.0
        if rms > 0:
            signal = 0.95 * np.tanh(signal * (0.1 / rms) / 0.95)
    signal += 3e-4 * rng.standard_normal(n)  # room noise, also in pauses
    return np.clip(signal, -1.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------------------------
# Face

_EMOTION_FACE = {
    0: {},
    1: {
        "mouthSmileLeft": 0.35,
        "mouthSmileRight": 0.35,
        "cheekSquintLeft": 0.2,
        "cheekSquintRight": 0.2,
    },
    2: {
        "browDownLeft": 0.45,
        "browDownRight": 0.45,
        "noseSneerLeft": 0.15,
        "noseSneerRight": 0.15,
        "mouthPressLeft": 0.2,
        "mouthPressRight": 0.2,
    },
    3: {
        "browInnerUp": 0.4,
        "mouthFrownLeft": 0.3,
        "mouthFrownRight": 0.3,
        "eyeLookDownLeft": 0.15,
        "eyeLookDownRight": 0.15,
    },
    4: {"mouthSmileLeft": 0.25, "mouthDimpleLeft": 0.15, "browDownRight": 0.1},
    5: {
        "eyeWideLeft": 0.35,
        "eyeWideRight": 0.35,
        "browOuterUpLeft": 0.35,
        "browOuterUpRight": 0.35,
        "browInnerUp": 0.3,
    },
    6: {
        "eyeWideLeft": 0.3,
        "eyeWideRight": 0.3,
        "browInnerUp": 0.35,
        "mouthStretchLeft": 0.25,
        "mouthStretchRight": 0.25,
    },
    7: {
        "noseSneerLeft": 0.35,
        "noseSneerRight": 0.35,
        "mouthUpperUpLeft": 0.25,
        "mouthUpperUpRight": 0.25,
        "browDownLeft": 0.2,
        "browDownRight": 0.2,
    },
}


def _make_facial(
    rng: np.random.Generator, timeline: _Timeline, samples: np.ndarray, take: _Take
) -> FacialFrames:
    n = int(round(timeline.duration * FACE_FPS))
    t = np.arange(n) / FACE_FPS
    column = {name: i for i, name in enumerate(ARKIT_BLENDSHAPES)}
    weights = np.zeros((n, len(ARKIT_BLENDSHAPES)))

    def add(name: str, value: np.ndarray | float) -> None:
        weights[:, column[name]] += value

    # Mouth opening follows the audio's RMS envelope, leading it slightly as real mouths do.
    energy = np.concatenate([[0.0], np.cumsum(samples.astype(np.float64) ** 2)])
    half = SAMPLE_RATE // FACE_FPS
    centre = np.round(t * SAMPLE_RATE).astype(np.int64)
    lo = np.clip(centre - half, 0, len(samples))
    hi = np.clip(centre + half, 0, len(samples))
    rms = np.sqrt((energy[hi] - energy[lo]) / np.maximum(hi - lo, 1))
    reference = max(float(np.percentile(rms, 95)), 1e-6)
    opening = np.clip(rms / reference, 0.0, 1.3) ** 0.7
    lead = 2
    opening = np.concatenate([opening[lead:], np.zeros(lead)])
    opening = gaussian_filter1d(opening, 1.2, mode="nearest")
    add("jawOpen", 0.45 * opening)
    add("mouthLowerDownLeft", 0.2 * opening)
    add("mouthLowerDownRight", 0.2 * opening)

    # Vowel-shaped lips: rounded for o/u, spread for i/e; closed lips on stops.
    if len(timeline.phone_start):
        phone = np.clip(np.searchsorted(timeline.phone_start, t, side="right") - 1, 0, None)
        inside = t < timeline.phone_end[phone]
        vowel = np.where(inside, timeline.phone_vowel[phone], -1)
        kind = np.where(inside, timeline.phone_kind[phone], -1)
        rounded = gaussian_filter1d(np.isin(vowel, (3, 4)).astype(float), 2.0)
        spread = gaussian_filter1d(np.isin(vowel, (1, 2)).astype(float), 2.0)
        closed = gaussian_filter1d((kind == _PHONE_STOP).astype(float), 1.5)
        add("mouthFunnel", 0.3 * rounded * opening)
        add("mouthPucker", 0.35 * rounded)
        add("mouthStretchLeft", 0.2 * spread)
        add("mouthStretchRight", 0.2 * spread)
        add("mouthClose", 0.25 * closed)
        add("mouthPressLeft", 0.15 * closed)
        add("mouthPressRight", 0.15 * closed)

    # Blinks every few seconds: a quick close and a slower opening.
    gaps = 1.2 + rng.exponential(2.6, size=int(timeline.duration / 1.2) + 2)
    centres = np.cumsum(gaps) - rng.uniform(0, 1.2)
    centres = centres[centres < timeline.duration]
    if len(centres):
        after = np.searchsorted(centres, t)
        blink = np.zeros(n)
        for candidate in (np.maximum(after - 1, 0), np.minimum(after, len(centres) - 1)):
            d = t - centres[candidate]
            shape = np.exp(-((d / np.where(d < 0, 0.04, 0.08)) ** 2))
            blink = np.maximum(blink, shape)
        depth = rng.uniform(0.85, 1.0)
        add("eyeBlinkLeft", depth * blink)
        add("eyeBlinkRight", depth * 0.97 * blink)
        add("eyeLookDownLeft", 0.1 * blink)
        add("eyeLookDownRight", 0.1 * blink)

    # Gaze: fixations with saccades between them.
    fixation_times = np.cumsum(0.5 + rng.exponential(1.2, size=int(timeline.duration / 0.5) + 2))
    targets = rng.normal(0.0, [0.12, 0.07], size=(len(fixation_times) + 1, 2))
    fixation = targets[np.searchsorted(fixation_times, t)]
    gaze = gaussian_filter1d(fixation, 1.5, axis=0, mode="nearest")
    left_look, up_look = gaze[:, 0], gaze[:, 1]
    add("eyeLookOutLeft", np.maximum(left_look, 0))
    add("eyeLookInRight", np.maximum(left_look, 0))
    add("eyeLookInLeft", np.maximum(-left_look, 0))
    add("eyeLookOutRight", np.maximum(-left_look, 0))
    add("eyeLookUpLeft", np.maximum(up_look, 0))
    add("eyeLookUpRight", np.maximum(up_look, 0))
    add("eyeLookDownLeft", np.maximum(-up_look, 0))
    add("eyeLookDownRight", np.maximum(-up_look, 0))

    # Brows rise a little on stressed words.
    stressed_starts = np.array(
        [w[0] for w, s in zip(timeline.words, timeline.stressed, strict=True) if s]
    )
    brow = _pulse_train(
        stressed_starts, rng.uniform(0.08, 0.25, len(stressed_starts)), n, FACE_FPS, 6.0
    )
    add("browInnerUp", brow)
    add("browOuterUpLeft", 0.8 * brow)
    add("browOuterUpRight", 0.8 * brow)

    mood = np.clip(0.85 + 0.15 * _smooth_noise(rng, (n,), sigma=3.0 * FACE_FPS), 0.5, 1.2)
    for name, level in _EMOTION_FACE[take.emotion].items():
        add(name, level * mood)
    weights += 0.01 * np.abs(_smooth_noise(rng, weights.shape, sigma=10.0))

    return FacialFrames(
        names=list(ARKIT_BLENDSHAPES),
        weights=np.round(np.clip(weights, 0.0, 1.0), 4).astype(np.float32),
        times=t,
    )


# --------------------------------------------------------------------------------------------
# Raters


def _rate_gestures(
    rng: np.random.Generator, profile: _RaterProfile, timeline: _Timeline, gestures: list[_Gesture]
) -> list[SemRow]:
    n_words = len(timeline.words)
    duration_ms = int(round(timeline.duration * 1000))
    marks: list[tuple[int, int, int, int]] = []  # (start ms, end ms, level, keyword word index)
    for g in gestures:
        if rng.random() >= profile.detect * (0.85 if g.level == 1 else 1.0):
            continue
        start, end = (
            edge + profile.bias + np.clip(rng.normal(0.0, profile.jitter), -0.3, 0.3)
            for edge in (g.start, g.end)
        )
        level = g.level
        if level >= 2:
            kind, intensity = divmod(level - 2, 3)
            if rng.random() < profile.p_confuse:
                kind = {0: 1, 1: int(rng.choice([0, 2])), 2: 1}[kind]
            if rng.random() < profile.p_shift:
                intensity = int(np.clip(intensity + rng.choice([-1, 1]), 0, 2))
            level = 2 + 3 * kind + intensity
        elif rng.random() < profile.p_confuse / 2:
            level = int(rng.choice([2, 8]))
        word = g.word
        if level >= 2 and rng.random() < profile.p_neighbour:
            word = int(np.clip(word + rng.choice([-1, 1]), 0, n_words - 1))
        marks.append((_ms(start), _ms(end), level, word))
    covered = {g.word for g in gestures}
    for w in np.flatnonzero(timeline.stressed):
        if w not in covered and rng.random() < profile.p_false:
            onset = timeline.words[w][0]
            marks.append((_ms(onset - 0.15), _ms(onset + 0.3), 1, int(w)))

    marks.sort()
    resolved: list[list[int]] = []
    for start, end, level, word in marks:
        start, end = max(start, 0), min(end, duration_ms)
        if resolved and start < resolved[-1][1]:
            # Overlapping marks of one rater meet halfway.
            middle = (start + resolved[-1][1]) // 2
            resolved[-1][1] = middle
            start = middle
        if resolved and resolved[-1][1] - resolved[-1][0] < 80:
            resolved.pop()
        if end - start >= 80:
            resolved.append([start, end, level, word])
    rows = []
    for start, end, level, word in resolved:
        keyword = timeline.words[word][2] if level >= 2 else ""
        rows.append(SemRow(SEM_LEVEL_LABELS[level], start / 1000, end / 1000, level / 10, keyword))
    return rows


def _ms(seconds: float) -> int:
    return int(round(seconds * 1000))


def _rate_emotion(
    rng: np.random.Generator, profile: _RaterProfile, timeline: _Timeline, dominant: int
) -> list[EmoRow]:
    duration_ms = int(round(timeline.duration * 1000))
    segments = [(0, duration_ms, dominant)]
    if rng.random() < profile.p_emotion_stretch:
        # A stretch of 10-35 % of the take, snapped to pauses between sentences where possible.
        length = rng.uniform(0.1, 0.35) * timeline.duration
        start = rng.uniform(0.0, timeline.duration - length)
        edges = [start, start + length]
        if len(timeline.pauses):
            nearest = [timeline.pauses[np.argmin(np.abs(timeline.pauses - e))] for e in edges]
            snapped = [p if abs(p - e) < 2.0 else e for e, p in zip(edges, nearest, strict=True)]
            if 0 < snapped[1] - snapped[0] <= 0.4 * timeline.duration:
                edges = snapped
        a, b = sorted(_ms(e) for e in edges)
        if dominant != 0 and rng.random() < 0.6:
            other = 0
        else:
            other = int(rng.choice(_EMOTION_NEIGHBOURS[dominant]))
        if b - a >= 500:
            segments = [(0, a, dominant), (a, b, other), (b, duration_ms, dominant)]
    elif dominant != 0 and rng.random() < 0.4:
        # The speaker "warms up": the first seconds look neutral to this rater.
        lead = _ms(min(rng.uniform(1.0, 4.0), 0.25 * timeline.duration))
        segments = [(0, lead, 0), (lead, duration_ms, dominant)]
    merged: list[list[int]] = []
    for start, end, class_id in segments:
        if end <= start:
            continue
        if merged and merged[-1][2] == class_id:
            merged[-1][1] = end
        else:
            merged.append([start, end, class_id])
    return [EmoRow(start / 1000, end / 1000, class_id) for start, end, class_id in merged]
