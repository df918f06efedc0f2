"""Face synthesis: 60 fps ARKit blendshapes following the audio, the phones and the emotion."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from core_model.demo.plan import _Take
from core_model.demo.signals import _pulse_train, _smooth_noise
from core_model.demo.speech import SAMPLE_RATE
from core_model.demo.transcript import _PHONE_STOP, _Timeline
from core_model.formats import (
    FacialFrames,
)

FACE_FPS = 60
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
