"""read_wav / write_wav / resampling over every WAV sample format."""

from __future__ import annotations

import wave

import numpy as np
import pytest
from scipy.io import wavfile

from core_model.formats import (
    Audio,
    FormatError,
    audio_resample,
    audio_to_mono,
    read_wav,
    write_wav,
)

RATE = 8000
# Full scale, half scale, a quarter below zero, most negative.
LEVELS = np.array([0.0, 0.5, -0.25, -1.0])


def write_24bit(path, samples: np.ndarray, rate: int, channels: int = 1) -> None:
    ints = np.round(samples * 2**23).clip(-(2**23), 2**23 - 1).astype("<i4")
    raw = b"".join(int(v).to_bytes(3, "little", signed=True) for v in ints.reshape(-1))
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(3)
        w.setframerate(rate)
        w.writeframes(raw)


@pytest.mark.parametrize(
    ("kind", "data", "tolerance"),
    [
        ("pcm8", np.array([128, 192, 96, 0], dtype=np.uint8), 0),
        ("pcm16", np.array([0, 16384, -8192, -32768], dtype=np.int16), 0),
        ("pcm32", np.array([0, 2**30, -(2**29), -(2**31)], dtype=np.int32), 0),
        ("float32", LEVELS.astype(np.float32), 0),
        ("float64", LEVELS.astype(np.float64), 0),
    ],
)
def test_bit_depths_map_to_float32_full_scale(tmp_path, kind, data, tolerance):
    path = tmp_path / f"{kind}.wav"
    wavfile.write(path, RATE, data)
    audio = read_wav(path)
    assert audio.samples.dtype == np.float32 and audio.sample_rate == RATE
    np.testing.assert_allclose(audio.samples, LEVELS, atol=tolerance)


def test_24_bit_pcm(tmp_path):
    write_24bit(tmp_path / "a.wav", LEVELS, RATE)
    audio = read_wav(tmp_path / "a.wav")
    assert audio.samples.dtype == np.float32
    np.testing.assert_allclose(audio.samples, LEVELS, atol=2**-23)


def test_stereo_keeps_channels_and_mono_is_one_dimensional(tmp_path):
    left = np.linspace(-1, 1, 100, endpoint=False)
    stereo = np.stack([left, -left / 2], axis=1)
    wavfile.write(tmp_path / "s.wav", 48000, (stereo * 32768).astype(np.int16))
    audio = read_wav(tmp_path / "s.wav")
    assert audio.samples.shape == (100, 2) and audio.n_channels == 2
    np.testing.assert_allclose(audio.samples, stereo, atol=2**-15)
    assert audio.duration == pytest.approx(100 / 48000)
    mono = audio_to_mono(audio)
    assert mono.samples.shape == (100,) and mono.n_channels == 1
    np.testing.assert_allclose(mono.samples, left / 4, atol=2**-15)

    write_24bit(tmp_path / "s24.wav", stereo, 48000, channels=2)
    np.testing.assert_allclose(read_wav(tmp_path / "s24.wav").samples, stereo, atol=2**-23)
    wavfile.write(tmp_path / "m.wav", 16000, np.zeros(10, dtype=np.int16))
    assert read_wav(tmp_path / "m.wav").samples.shape == (10,)


def test_float_wav_beyond_full_scale_is_clipped(tmp_path):
    wavfile.write(tmp_path / "f.wav", RATE, np.array([1.5, -2.0, 0.25], dtype=np.float32))
    assert read_wav(tmp_path / "f.wav").samples.tolist() == [1.0, -1.0, 0.25]


def _peak_hz(samples: np.ndarray, rate: int) -> float:
    spectrum = np.abs(np.fft.rfft(samples * np.hanning(samples.size)))
    return float(np.fft.rfftfreq(samples.size, 1 / rate)[np.argmax(spectrum)])


@pytest.mark.parametrize(("source", "freq"), [(48000, 440.0), (48000, 3000.0), (44100, 1000.0)])
def test_resampling_to_16k_keeps_a_sines_frequency(source, freq):
    t = np.arange(2 * source) / source
    audio = Audio(0.8 * np.sin(2 * np.pi * freq * t), source)
    out = audio_resample(audio, 16000)
    assert out.sample_rate == 16000 and out.samples.shape == (32000,)
    assert out.samples.dtype == np.float32
    assert _peak_hz(out.samples, 16000) == pytest.approx(freq, abs=0.5)
    # The amplitude survives too (away from the filter's edge effects).
    assert np.abs(out.samples[1000:-1000]).max() == pytest.approx(0.8, abs=0.01)


def test_resampling_removes_content_above_the_new_nyquist():
    t = np.arange(48000) / 48000
    audio = Audio(0.5 * np.sin(2 * np.pi * 12000 * t), 48000)
    out = audio_resample(audio, 16000)
    assert np.abs(out.samples[500:-500]).max() < 0.01


def test_resampling_stereo_and_same_rate():
    audio = Audio(np.zeros((4800, 2)), 48000)
    assert audio_resample(audio, 16000).samples.shape == (1600, 2)
    assert audio_resample(audio, 48000) is audio


def test_write_read_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    pcm = Audio(np.round(rng.uniform(-1, 1, 500) * 2**15) / 2**15, 22050)
    write_wav(pcm, tmp_path / "p.wav")
    again = read_wav(tmp_path / "p.wav")
    assert again.sample_rate == 22050
    np.testing.assert_array_equal(again.samples, pcm.samples)
    assert wavfile.read(tmp_path / "p.wav")[1].dtype == np.int16

    floats = Audio(rng.uniform(-1, 1, (300, 2)), 44100)
    write_wav(floats, tmp_path / "f.wav", subtype="float32")
    np.testing.assert_array_equal(read_wav(tmp_path / "f.wav").samples, floats.samples)
    with pytest.raises(ValueError, match="subtype"):
        write_wav(floats, tmp_path / "x.wav", subtype="pcm24")


def test_full_scale_positive_is_clipped_when_written_as_pcm16(tmp_path):
    write_wav(Audio(np.array([1.0, -1.0, 0.0]), 8000), tmp_path / "c.wav")
    assert wavfile.read(tmp_path / "c.wav")[1].tolist() == [32767, -32768, 0]


@pytest.mark.parametrize(
    ("blob", "reason"),
    [
        (b"", "empty file"),
        (b"hello world, not a wav file at all", "not a readable WAV"),
        (b"RIFF\x24\x00\x00\x00WAVE", "not a readable WAV"),
        # RIFF size 0: scipy itself fails with UnboundLocalError (found by the fuzz tests).
        (
            b"RIFF\x00\x00\x00\x00WAVEfmt \x10\x00\x00\x00\x01\x00\x01\x00\x80>\x00\x00"
            b"\x00}\x00\x00\x02\x00\x10\x00data\x04\x00\x00\x00\x00\x00\x00\x00",
            "not a readable WAV file: its header is damaged",
        ),
        # 0 channels / 0-bit samples: scipy divides by them ("integer division or modulo by zero").
        (
            b"RIFF\x28\x00\x00\x00WAVEfmt \x10\x00\x00\x00\x01\x00\x00\x00\x80>\x00\x00"
            b"\x00}\x00\x00\x02\x00\x10\x00data\x04\x00\x00\x00\x00\x00\x00\x00",
            "the WAV header declares 0 audio channels",
        ),
        (
            b"RIFF\x28\x00\x00\x00WAVEfmt \x10\x00\x00\x00\x01\x00\x01\x00\x80>\x00\x00"
            b"\x00}\x00\x00\x00\x00\x00\x00data\x04\x00\x00\x00\x00\x00\x00\x00",
            "the WAV header declares 0-bit samples in 0-byte frames",
        ),
    ],
)
def test_bad_files(tmp_path, blob, reason):
    (tmp_path / "bad.wav").write_bytes(blob)
    with pytest.raises(FormatError) as err:
        read_wav(tmp_path / "bad.wav")
    assert reason in err.value.reason and err.value.path == str(tmp_path / "bad.wav")
    assert "division" not in err.value.reason and "local variable" not in err.value.reason


def test_truncated_files(tmp_path):
    wavfile.write(tmp_path / "ok.wav", RATE, np.zeros(1000, dtype=np.int16))
    data = (tmp_path / "ok.wav").read_bytes()
    for cut, reason in [
        (len(data) // 2, "truncated"),
        (30, "truncated WAV file: it ends inside the format chunk"),
    ]:
        (tmp_path / "cut.wav").write_bytes(data[:cut])
        with pytest.raises(FormatError, match=reason):
            read_wav(tmp_path / "cut.wav")


def test_audio_is_checked_on_creation():
    with pytest.raises(ValueError, match="sample_rate"):
        Audio(np.zeros(3), 0)
    with pytest.raises(ValueError, match="samples"):
        Audio(np.zeros((2, 2, 2)), 8000)
