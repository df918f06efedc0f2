"""Writing the demo folder: per take its BVH, WAV, TextGrid, facial JSON and raters' labels."""

from __future__ import annotations

from pathlib import Path

from core_model.demo.face import _make_facial
from core_model.demo.gestures import _make_gestures
from core_model.demo.motion import _make_motion
from core_model.demo.plan import _plan_takes, _rng
from core_model.demo.raters import _RATERS, _rate_emotion, _rate_gestures
from core_model.demo.speech import SAMPLE_RATE, _synthesise_speech
from core_model.demo.transcript import _make_timeline, _write_textgrid
from core_model.formats import (
    Audio,
    write_bvh,
    write_emo,
    write_facial,
    write_sem,
    write_wav,
)

# Stream ids for the per-take random generators, so each part is independent of the others.
_TIMELINE, _EVENTS, _MOTION, _AUDIO, _FACE, _EMOTION, _RATER_BASE = range(7)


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
