"""BeatAlign: both directions, click-track audio beats, motion beats, windows, beat2022, librosa."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core_model.metrics import alignment_score, audio_beats, beat_align, motion_beats, onsets

SR = 16000
HOP = 512
FPS = 15
SIGMA = 0.3


def click_track(frames_before, seconds, sr=SR):
    """Clicks in exact silence whose backtracked onset is RMS frame ``k`` for each k given.

    A click starting at sample s first reaches RMS frame k + 1 when s = 512 k + 1024 + delta
    (0 <= delta < 512): frame k's 2048-sample window ends just before it, so frame k is the
    last silent frame, the RMS minimum the onset is backtracked to.
    """
    y = np.zeros(int(seconds * sr))
    burst = np.arange(320)
    shape = np.sin(2 * np.pi * 1000 * burst / SR) * np.exp(-burst / 60.0)
    for k in frames_before:
        start = HOP * k + 1024 + 100
        y[start : start + burst.size] = shape
    return y


def beat_motion(n_frames, beat_frames_period=12, shift=0, n_joints=2):
    """(T, J, 3) positions whose central-difference speed has strict minima at 12 j + shift."""
    t = np.arange(n_frames, dtype=np.float64) - shift
    a = 2 * np.pi / beat_frames_period
    along = t - np.sin(a * t) / a  # speed 1 - cos(a t): minima at t = 12 j
    motion = np.zeros((n_frames, n_joints, 3))
    for j in range(n_joints):
        motion[:, j, j % 3] = along * (j + 1)
    return motion


# Audio beats every 0.8 s = 25 RMS frames = 12 motion frames at 15 fps.
BEAT_FRAMES = [25 * j for j in range(1, 12)]
BEAT_TIMES = np.array(BEAT_FRAMES) * HOP / SR


def loop_alignment(audio_times, motion_times, sigma, over):
    """Return the mean over the ``over`` beats of the Gaussian of the nearest other's distance."""
    if len(audio_times) == 0:
        return math.nan
    if len(motion_times) == 0:
        return 0.0
    averaged, candidates = (
        (motion_times, audio_times) if over == "motion" else (audio_times, motion_times)
    )
    total = 0.0
    for m in averaged:
        nearest = min(abs(m - c) for c in candidates)
        total += math.exp(-(nearest**2) / (2 * sigma**2))
    return total / len(averaged)


def test_alignment_score_formula():
    for over in ("motion", "audio"):
        assert alignment_score([1.0, 2.0], [1.0, 2.0], sigma=SIGMA, over=over) == 1.0
        d = 0.2
        expected = math.exp(-(d**2) / (2 * SIGMA**2))
        assert alignment_score([1.0], [1.0 + d], sigma=SIGMA, over=over) == pytest.approx(expected)
        assert alignment_score([5.0], [1.0], sigma=0.1, over=over) == pytest.approx(
            math.exp(-16 / 0.02)
        )
        assert alignment_score([1.0, 2.0], [], sigma=SIGMA, over=over) == 0.0  # frozen pose
        assert math.isnan(alignment_score([], [1.0], sigma=SIGMA, over=over))  # nothing to align to
        assert math.isnan(alignment_score([], [], sigma=SIGMA, over=over))
    # Over audio beats: for 1 and 3 the nearest motion beats are 1.1 and 2.95, either side.
    audio, motion = [1.0, 3.0], [0.0, 1.1, 2.95, 9.0]
    gauss = [math.exp(-(x**2) / (2 * SIGMA**2)) for x in (0.1, 0.05, 1.0, 6.0)]
    assert alignment_score(audio, motion, sigma=SIGMA, over="audio") == pytest.approx(
        (gauss[0] + gauss[1]) / 2
    )
    # Over motion beats (the default): 0 -> 1 (d 1), 1.1 -> 1, 2.95 -> 3, 9 -> 3 (d 6).
    expected_motion = sum(gauss) / 4
    assert alignment_score(audio, motion, sigma=SIGMA, over="motion") == pytest.approx(
        expected_motion
    )
    assert alignment_score(audio, motion, sigma=SIGMA) == pytest.approx(expected_motion)


def gauss_of_exponential(rate, sigma=SIGMA):
    """E[exp(-d^2 / 2 sigma^2)] for d ~ Exponential(rate), in closed form.

    The distance from a point to the nearest event of an independent Poisson process of rate
    lambda (both sides) is Exponential(2 lambda); completing the square in the integral gives
    rate * sigma * sqrt(pi / 2) * exp(rate^2 sigma^2 / 2) * erfc(rate sigma / sqrt 2).
    """
    x = rate * sigma
    return x * math.sqrt(math.pi / 2) * math.exp(x * x / 2) * math.erfc(x / math.sqrt(2))


def test_the_issue_numbers_are_independent_beats_at_4_and_2_per_second():
    # Unaligned beats, 4 audio beats/s and 2 motion beats/s: over audio beats the distance is to
    # a 2/s process (Exp(4)), over motion beats to a 4/s process (Exp(8)).
    over_audio, over_motion = gauss_of_exponential(4.0), gauss_of_exponential(8.0)
    assert over_audio == pytest.approx(0.71109, abs=1e-5)
    assert over_motion == pytest.approx(0.87852, abs=1e-5)
    rng = np.random.default_rng(14)
    seconds = 2000.0
    audio = np.sort(rng.uniform(0, seconds, int(4 * seconds)))
    motion = np.sort(rng.uniform(0, seconds, int(2 * seconds)))
    # This sample: 0.7075 over audio beats, 0.8732 over motion beats.
    assert alignment_score(audio, motion, sigma=SIGMA, over="audio") == pytest.approx(
        over_audio, abs=0.01
    )
    assert alignment_score(audio, motion, sigma=SIGMA, over="motion") == pytest.approx(
        over_motion, abs=0.01
    )
    # The reverse rates (2 audio/s, 4 motion/s) swap the two.
    assert alignment_score(motion, audio, sigma=SIGMA, over="audio") == pytest.approx(
        over_motion, abs=0.01
    )
    assert alignment_score(motion, audio, sigma=SIGMA, over="motion") == pytest.approx(
        over_audio, abs=0.01
    )


HALF_ON = (1 + math.exp(-(0.25**2) / (2 * SIGMA**2))) / 2  # 0.85332


@pytest.mark.parametrize(
    "audio,motion,over_audio,over_motion",
    [
        # 4 audio beats/s (0 to 9.75 s), 2 motion beats/s on every other one: each motion beat
        # is on an audio beat, half the audio beats are 0.25 s from the nearest motion beat.
        (np.arange(40) * 0.25, np.arange(20) * 0.5, HALF_ON, 1.0),
        # The reverse: 2 audio beats/s, 4 motion beats/s.
        (np.arange(20) * 0.5, np.arange(40) * 0.25, 1.0, HALF_ON),
    ],
)
def test_unequal_regular_beat_rates(audio, motion, over_audio, over_motion):
    assert over_audio * over_motion == pytest.approx(0.85332, abs=1e-5)  # the 0.25 s case
    for over, expected in (("audio", over_audio), ("motion", over_motion)):
        score = alignment_score(audio, motion, sigma=SIGMA, over=over)
        assert score == pytest.approx(expected, abs=1e-12)
        assert score == pytest.approx(loop_alignment(audio, motion, SIGMA, over), abs=1e-12)


beat_times = st.lists(
    st.floats(min_value=0, max_value=60, allow_nan=False, allow_infinity=False), max_size=40
)


@settings(max_examples=200, deadline=None)
@given(
    audio=beat_times,
    motion=beat_times,
    sigma=st.floats(min_value=0.01, max_value=2.0),
    over=st.sampled_from(["motion", "audio"]),
)
def test_alignment_score_matches_the_loop_on_random_beats(audio, motion, sigma, over):
    expected = loop_alignment(audio, motion, sigma, over)
    # Unsorted input and duplicates are fine: the candidates are sorted inside.
    score = alignment_score(np.array(audio), np.array(motion), sigma=sigma, over=over)
    if math.isnan(expected):
        assert math.isnan(score)
    else:
        assert score == pytest.approx(expected, abs=1e-12)
        assert 0.0 <= score <= 1.0


def test_jittery_motion_is_rewarded_over_audio_beats_only():
    rng = np.random.default_rng(3)
    audio = np.arange(1, 60) * 0.5  # 2 audio beats/s
    calm = audio[::2] + rng.normal(0, 0.02, audio[::2].size)  # a stroke on every other beat
    jitter = np.sort(rng.uniform(0, 30, 300))  # 10 speed minima/s, unrelated to speech
    jittery = np.sort(np.concatenate([calm, jitter]))
    calm_audio = alignment_score(audio, calm, sigma=SIGMA, over="audio")
    jittery_audio = alignment_score(audio, jittery, sigma=SIGMA, over="audio")
    calm_motion = alignment_score(audio, calm, sigma=SIGMA, over="motion")
    jittery_motion = alignment_score(audio, jittery, sigma=SIGMA, over="motion")
    # Averaging over audio beats rewards the jitter (0.638 -> 0.991); the cited definition
    # does not (0.997 -> 0.904).
    assert jittery_audio > 0.95 > 0.7 > calm_audio
    assert calm_motion > 0.99 > 0.95 > jittery_motion
    for over, score in (("audio", jittery_audio), ("motion", jittery_motion)):
        assert score == pytest.approx(loop_alignment(audio, jittery, SIGMA, over), abs=1e-12)


def test_over_is_checked():
    with pytest.raises(ValueError, match="over must be 'motion' or 'audio', got 'beats'"):
        alignment_score([1.0], [1.0], sigma=SIGMA, over="beats")
    with pytest.raises(ValueError, match="over must be 'motion' or 'audio', got 'both'"):
        beat_align(np.zeros(SR), SR, np.zeros((15, 2, 3)), FPS, over="both")
    with pytest.raises(ValueError, match="compat='beat2022' averages over audio beats"):
        beat_align(np.zeros(SR), SR, np.zeros((15, 141)), FPS, over="motion", compat="beat2022")


def test_audio_beats_of_a_click_track_are_the_silent_frames_before_the_clicks():
    y = click_track(BEAT_FRAMES, 10.0)
    np.testing.assert_allclose(audio_beats(y, SR), BEAT_TIMES, atol=1e-12)
    # Stereo is averaged to mono; 48 kHz is resampled to 16 kHz (the filter's ringing may move
    # a backtracked minimum by a frame).
    np.testing.assert_allclose(audio_beats(np.stack([y, y], axis=1), SR), BEAT_TIMES, atol=1e-12)
    resampled = np.repeat(y, 3)  # zero-order hold to 48 kHz keeps the click onsets in place
    np.testing.assert_allclose(audio_beats(resampled, 48000), BEAT_TIMES, atol=HOP / SR + 1e-9)


def test_silence_has_no_audio_beat_and_scores_nan():
    assert audio_beats(np.zeros(SR * 3), SR).size == 0
    for over in ("motion", "audio"):
        assert math.isnan(beat_align(np.zeros(SR * 3), SR, beat_motion(45), FPS, over=over))


def test_motion_beats_are_the_speed_minima():
    np.testing.assert_allclose(motion_beats(beat_motion(150), FPS), np.arange(12, 150 - 2, 12) / 15)
    shifted = motion_beats(beat_motion(150, shift=2), FPS)
    np.testing.assert_allclose(shifted, np.arange(2, 150 - 2, 12) / 15)
    # (T, D) rows are read as D / 3 joints of 3 coordinates.
    flat = beat_motion(150).reshape(150, -1)
    np.testing.assert_allclose(motion_beats(flat, FPS), motion_beats(beat_motion(150), FPS))
    assert motion_beats(np.zeros((150, 2, 3)), FPS).size == 0  # a frozen pose has no beat


def gauss(d, sigma=SIGMA):
    return math.exp(-(d**2) / (2 * sigma**2))


def test_aligned_motion_scores_one_and_offsets_follow_the_gaussian():
    y = click_track(BEAT_FRAMES, 10.0)
    n_frames = 150  # 10 s: motion beats every 0.8 s from 0.8 to 9.6 s, audio beats to 8.8 s
    aligned = beat_motion(n_frames)
    assert beat_align(y, SR, aligned, FPS, over="audio") == pytest.approx(1.0, abs=1e-12)
    # Over motion beats the stroke at 9.6 s, after the speech's last beat (8.8 s), counts.
    assert beat_align(y, SR, aligned, FPS) == pytest.approx((11 + gauss(0.8)) / 12, abs=1e-12)
    assert beat_align(y, SR, aligned, FPS, t_end=9.0) == pytest.approx(1.0, abs=1e-12)
    for shift in (1, 2, 3):
        d = shift / FPS
        motion = beat_motion(n_frames, shift=shift)
        score = beat_align(y, SR, motion, FPS, over="audio")
        assert score == pytest.approx(gauss(d), abs=1e-12)
        narrow = beat_align(y, SR, motion, FPS, sigma=0.1, over="audio")
        assert narrow == pytest.approx(gauss(d, 0.1), abs=1e-12)
        # Inside [0.5, 9] both directions see the same eleven pairs d apart.
        for over in ("motion", "audio"):
            inside = beat_align(y, SR, motion, FPS, over=over, t_start=0.5, t_end=9.0)
            assert inside == pytest.approx(gauss(d), abs=1e-12)
            inside = beat_align(y, SR, motion, FPS, over=over, t_start=0.5, t_end=9.0, sigma=0.1)
            assert inside == pytest.approx(gauss(d, 0.1), abs=1e-12)
    for over in ("motion", "audio"):  # a frozen pose has no beat: 0, not NaN
        assert beat_align(y, SR, np.zeros((n_frames, 2, 3)), FPS, over=over) == 0.0


# Beats 1-4 (0.8-3.2 s) on the motion's beats, beats 6-11 four RMS frames (0.128 s) early.
WINDOW_FRAMES = [25 * j for j in range(1, 5)] + [25 * j - 4 for j in range(6, 12)]
WINDOW_AUDIO_TIMES = np.array(WINDOW_FRAMES) * HOP / SR
MOTION_TIMES = np.arange(12, 148, 12) / FPS  # beat_motion(150)'s beats: 0.8 to 9.6 s


def test_window_limits_the_audio_beats_over_audio():
    y = click_track(WINDOW_FRAMES, 10.0)
    motion = beat_motion(150)
    early = gauss(4 * HOP / SR)
    kwargs = {"over": "audio"}
    assert beat_align(y, SR, motion, FPS, **kwargs) == pytest.approx(
        (4 + 6 * early) / 10, abs=1e-12
    )
    assert beat_align(y, SR, motion, FPS, t_start=4.5, **kwargs) == pytest.approx(early, abs=1e-12)
    assert beat_align(y, SR, motion, FPS, t_end=3.5, **kwargs) == pytest.approx(1.0, abs=1e-12)
    # Audio beyond the motion's end is not scored: 10 s of audio, 4 s of motion.
    assert beat_align(y, SR, beat_motion(60), FPS, **kwargs) == pytest.approx(1.0, abs=1e-12)


def test_window_limits_the_motion_beats_over_motion():
    y = click_track(WINDOW_FRAMES, 10.0)
    motion = beat_motion(150)

    def expected(start, end):
        inside = [m for m in MOTION_TIMES if start <= m <= end]
        return loop_alignment(WINDOW_AUDIO_TIMES.tolist(), inside, SIGMA, "motion")

    assert beat_align(y, SR, motion, FPS) == pytest.approx(expected(0, 10), abs=1e-12)
    assert beat_align(y, SR, motion, FPS, t_start=4.5) == pytest.approx(
        expected(4.5, 10), abs=1e-12
    )
    assert beat_align(y, SR, motion, FPS, t_end=3.5) == pytest.approx(1.0, abs=1e-12)
    # Every audio beat stays a candidate: in [1, 4.2] the stroke at 4.0 s is nearest to the
    # audio beat at 4.672 s (outside), not to 3.2 s (inside).
    outside = gauss(4.672 - 4.0)
    assert WINDOW_AUDIO_TIMES[4] == pytest.approx(4.672)
    score = beat_align(y, SR, motion, FPS, t_start=1.0, t_end=4.2)
    assert score == pytest.approx((3 + outside) / 4, abs=1e-12)
    assert score != pytest.approx((3 + gauss(0.8)) / 4)
    # Motion beats beyond the audio's end are not scored: 4 s of motion, all on audio beats.
    assert beat_align(y, SR, beat_motion(60), FPS) == pytest.approx(1.0, abs=1e-12)


def test_no_audio_beat_in_the_window_is_nan_in_both_directions():
    y = click_track(WINDOW_FRAMES, 10.0)
    for over in ("motion", "audio"):
        # [3.3, 4.5] holds the motion beat at 4.0 s but no audio beat.
        score = beat_align(y, SR, beat_motion(150), FPS, over=over, t_start=3.3, t_end=4.5)
        assert math.isnan(score)


def beat2022_motion(n_frames, stream_shift):
    """141-dim frames whose dims 36:39 beat every 12 frames, offset by ``stream_shift``."""
    frames = np.zeros((n_frames, 141))
    frames[:, 36:39] = beat_motion(n_frames, shift=stream_shift, n_joints=1)[:, 0]
    # The correct right-forearm dims (15:18) beat elsewhere; beat2022 must not read them.
    frames[:, 15:18] = beat_motion(n_frames, shift=6, n_joints=1)[:, 0]
    return frames


def reference_gahr(audio_times, motion_times, sigma):
    total = 0.0
    for b in audio_times:
        nearest = min((abs(a - b) for a in motion_times), default=math.inf)
        total += math.exp(-(nearest**2) / (2 * sigma**2))
    return total / len(audio_times)


def test_beat2022_reproduces_the_reference_quirks():
    # Clicks after the 10 s start: frame k of the cut signal is frame k + 312.5 of the take, so
    # place the clicks relative to the cut (10 s = 160000 samples).
    seconds = 40.0
    cut_frames = [25 * j + 3 for j in range(1, 30)]
    y = np.zeros(int(seconds * SR))
    y[10 * SR :] = click_track(cut_frames, seconds - 10)
    n_frames = int(seconds * FPS)
    motion = beat2022_motion(n_frames, stream_shift=4)

    # Audio beats: cut-relative frames converted at 22050 Hz; motion beats: forward-difference
    # speed of dims 36:39 cut at 10 s * 15 fps, window-relative frames / 15.
    audio_times = np.array(cut_frames) * HOP / 22050
    stream = motion[:, 36:39]
    speed = np.linalg.norm(stream[1:] - stream[:-1], axis=1)[10 * FPS : 500 * FPS]
    minima = [
        i for i in range(2, speed.size - 2) if all(speed[i] < speed[i + k] for k in (-2, -1, 1, 2))
    ]
    expected = reference_gahr(audio_times, np.array(minima) / FPS, SIGMA)

    score = beat_align(y, SR, motion, FPS, compat="beat2022")
    assert score == pytest.approx(expected, abs=1e-12)
    assert 0.0 < score < 0.99
    # Only dims 36:39 matter: the others can change freely.
    other = motion.copy()
    other[:, :36] = np.random.default_rng(0).normal(size=(n_frames, 36))
    assert beat_align(y, SR, other, FPS, compat="beat2022") == score
    assert beat_align(y, SR, motion.reshape(n_frames, 47, 3), FPS, compat="beat2022") == score
    # The correct computation differs (it reads every joint and converts at 16 kHz).
    assert beat_align(y, SR, motion, FPS) != pytest.approx(score)


def test_beat2022_counts_duplicate_backtracked_onsets():
    rng = np.random.default_rng(11)
    y = speech_like(30.0, rng)
    motion = np.cumsum(rng.normal(size=(30 * FPS, 141)), axis=0)
    cut = y[10 * SR :]
    analysis = onsets.analyse(cut, SR)
    raw = onsets.pick_peaks(analysis.envelope, onsets.PeakPicking.librosa_defaults(22050))
    backtracked = onsets.backtrack(raw, analysis.rms)
    stream = motion[:, 36:39]
    speed = np.linalg.norm(stream[1:] - stream[:-1], axis=1)[10 * FPS :]
    minima = [
        i for i in range(2, speed.size - 2) if all(speed[i] < speed[i + k] for k in (-2, -1, 1, 2))
    ]
    expected = reference_gahr(backtracked * HOP / 22050, np.array(minima) / FPS, SIGMA)
    assert beat_align(y, SR, motion, FPS, compat="beat2022") == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"sigma": 0}, "sigma must be positive"),
        ({"fps": -1}, "fps must be positive"),
        ({"compat": "beat2023"}, "compat must be None or 'beat2022'"),
        ({"sr": 0}, "sr must be a positive integer"),
        ({"motion": np.zeros((10,))}, r"motion has shape \(10,\)"),
        ({"audio": np.full(100, np.nan)}, "audio contains NaN"),
        ({"audio": np.zeros((2, 2, 2))}, r"audio has shape \(2, 2, 2\)"),
        ({"motion": np.zeros((30, 12)), "compat": "beat2022"}, "needs \\(T, 141\\)"),
    ],
)
def test_errors(kwargs, message):
    arguments = {"audio": np.zeros(SR), "sr": SR, "motion": np.zeros((15, 2, 3)), "fps": FPS}
    arguments.update(kwargs)
    compat = arguments.pop("compat", None)
    sigma = arguments.pop("sigma", SIGMA)
    with pytest.raises(ValueError, match=message):
        beat_align(**arguments, sigma=sigma, compat=compat)


# --- agreement with librosa 0.11 (values recorded from it; librosa is not a dependency) --------


def speech_like(seconds, rng):
    """Syllable-like harmonic bursts with random pitch, loudness and pauses, plus a noise floor."""
    n = int(seconds * SR)
    y = np.zeros(n)
    t = 0.1
    while t < seconds - 0.4:
        length = int(rng.uniform(0.08, 0.3) * SR)
        start = int(t * SR)
        time = np.arange(length) / SR
        pitch = rng.uniform(90, 220)
        tone = sum(np.sin(2 * np.pi * pitch * k * time) / k for k in range(1, 10))
        envelope = np.sin(np.pi * np.arange(length) / length) ** 2
        y[start : start + length] += envelope * tone * rng.uniform(0.05, 0.3)
        t += (
            length / SR
            + rng.exponential(0.12)
            + (rng.uniform(0.3, 0.8) if rng.random() < 0.1 else 0)
        )
    return (y + rng.normal(0, 0.002, n)).astype(np.float32)


# librosa.onset.onset_strength(y=y, sr=16000), onset_detect(onset_envelope=..., backtrack=False)
# with its default sr (22050, as the reference calls it) and with sr=16000, and onset_backtrack
# on librosa.feature.rms(S=|stft(y)|), for speech_like(8.0, default_rng(11)).
# fmt: off
LIBROSA_ENV_SUM = 328.6658935546875
LIBROSA_ENV_EVERY_25 = [0.0, 3.0362, 4.1391, 0.8624, 0.5464, 0.9629, 0.6105, 0.9444, 0.92, 3.7543, 0.9277]
LIBROSA_RMS_EVERY_25 = [0.000854, 0.078123, 0.116126, 0.02724, 0.001202, 0.001225, 0.001216, 0.001221, 0.001227, 0.070263, 0.000865]
LIBROSA_RAW_22050 = [3, 5, 11, 19, 25, 38, 46, 50, 57, 76, 86, 92, 97, 110, 116, 140, 160, 181, 190, 211, 225, 234]
LIBROSA_RAW_16000 = [3, 5, 11, 19, 20, 25, 26, 27, 38, 39, 46, 50, 51, 57, 58, 76, 77, 78, 86, 92, 93, 97, 110, 111, 116, 117, 140, 141, 160, 161, 181, 182, 190, 191, 212, 225, 226, 234, 235]
LIBROSA_BACKTRACKED_22050 = [0, 0, 7, 16, 23, 35, 42, 48, 54, 73, 86, 86, 94, 107, 113, 136, 156, 176, 187, 206, 221, 231]
# fmt: on


def test_onset_pipeline_matches_librosa():
    y = speech_like(8.0, np.random.default_rng(11))
    analysis = onsets.analyse(y, SR)
    assert analysis.envelope.shape == (251,)
    assert analysis.envelope.sum() == pytest.approx(LIBROSA_ENV_SUM, rel=1e-5)
    np.testing.assert_allclose(analysis.envelope[::25], LIBROSA_ENV_EVERY_25, atol=1e-4)
    np.testing.assert_allclose(analysis.rms[::25], LIBROSA_RMS_EVERY_25, atol=1e-6)
    raw = onsets.pick_peaks(analysis.envelope, onsets.PeakPicking.librosa_defaults(22050))
    assert raw.tolist() == LIBROSA_RAW_22050
    raw16 = onsets.pick_peaks(analysis.envelope, onsets.PeakPicking.librosa_defaults(16000))
    assert raw16.tolist() == LIBROSA_RAW_16000
    assert onsets.backtrack(raw, analysis.rms).tolist() == LIBROSA_BACKTRACKED_22050


def test_default_peak_picking_is_librosa_with_rounded_time_constants():
    # At 16 kHz librosa's floored 30 ms is 0 frames: every frame above the mean is an onset.
    # The default rounds it to 1 frame, as at 22050 Hz, and averages over 100 ms (3 + 4 frames).
    assert onsets.PeakPicking.librosa_defaults(16000).pre_max == 0
    rounded = onsets.PeakPicking.rounded(16000)
    assert rounded == onsets.PeakPicking(pre_max=1, post_max=1, pre_avg=3, post_avg=4, wait=1)
    y = speech_like(8.0, np.random.default_rng(11))
    beats = audio_beats(y, SR)
    assert np.all(np.diff(beats) > 0)  # backtracked duplicates are merged
    assert 15 <= beats.size <= len(set(LIBROSA_BACKTRACKED_22050)) + 2
