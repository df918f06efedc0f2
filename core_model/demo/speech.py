"""Speech synthesis: 16 kHz speech-like audio, formant-filtered voicing and noisy consonants."""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, lfilter

from core_model.demo.plan import _Take
from core_model.demo.signals import _pulse_train, _smooth_noise
from core_model.demo.transcript import (
    _PHONE_FRICATIVE,
    _PHONE_SONORANT,
    _PHONE_STOP,
    _PHONE_VOWEL,
    _Timeline,
)

SAMPLE_RATE = 16000
# F1-F3 (Hz) of a male voice for a, e, i, o, u and a nasal/sonorant murmur.
_FORMANTS = (
    (730.0, 1090.0, 2440.0),
    (530.0, 1840.0, 2480.0),
    (300.0, 2250.0, 3000.0),
    (570.0, 840.0, 2410.0),
    (320.0, 900.0, 2240.0),
    (260.0, 1150.0, 2500.0),
)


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
