"""Bots that take part in a study through the real HTTP flow (Django's test Client), as oTree's.

A bot starts with a Prolific-style link, consents, reads the instructions, answers the
demographics, and for every clip loads the page, posts the play event and rates it. Its
ratings come from a hidden quality per stimulus kind (or per method label) plus a per-bot bias
and noise; it fails attention clips at a given rate. The bot reads its trial's stimulus from the
database the way oTree's bots read their player (to know what it "sees"); every write goes
through HTTP but one: a bot "watches" a clip instantly, so it moves the clip's first showing back
by the clip's length before reporting the play (the server refuses plays reported sooner).
"""

from __future__ import annotations

import html
import random
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import timedelta

from django.conf import settings
from django.test import Client
from django.urls import reverse
from django.utils import timezone

from studies.models import Participant, Study, Trial
from studies.services import trial_questions

# Hidden quality of each stimulus kind as a share of the scale (0 = lowest, 1 = highest).
DEFAULT_QUALITY = {
    "ground_truth": 0.85,
    "generated": 0.6,
    "uploaded_bvh": 0.6,
    "video": 0.6,
    "mismatched": 0.5,
    "noisy": 0.3,
    "mean_pose": 0.1,
}
_FINISH_LINK = re.compile(r'href="([^"]*)" id="finish-link"')
# The most requests one bot makes before it gives up (a flow that never ends is a bug).
_MAX_STEPS = 2000


class BotError(RuntimeError):
    """The flow answered something a participant could not get past."""


@dataclass
class BotResult:
    participant: Participant | None
    status: str
    ratings: int = 0
    attention_failed: int = 0
    finish: str = ""
    steps: list[str] = field(default_factory=list)


def _host() -> str:
    for host in settings.ALLOWED_HOSTS:
        if host == "*":
            return "localhost"
        if host and not host.startswith("."):
            return host
    return "localhost"


@dataclass
class Bot:
    """One simulated participant; `run` walks the study and returns what happened."""

    study: Study
    index: int
    rng: random.Random
    attention_fail_rate: float = 0.0
    quality: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_QUALITY))
    bias_sd: float = 0.08
    noise_sd: float = 0.12
    external_id: str | None = None

    def __post_init__(self) -> None:
        # Every bot has its own address, as separate people would (the start link is throttled
        # per address).
        address = f"10.{(self.index >> 16) & 255}.{(self.index >> 8) & 255}.{self.index & 255}"
        self.client = Client(HTTP_HOST=_host(), REMOTE_ADDR=address)
        self.bias = self.rng.gauss(0.0, self.bias_sd)

    def _value(self, trial: Trial, points: int) -> int:
        if trial.is_attention:
            expected = int(trial.expected_value or 1)
            if self.rng.random() < self.attention_fail_rate:
                return self.rng.choice([v for v in range(1, points + 1) if v != expected])
            return expected
        stimulus = trial.stimulus
        share = self.quality.get(stimulus.method, self.quality.get(stimulus.kind, 0.5))
        share += self.bias + self.rng.gauss(0.0, self.noise_sd)
        return max(1, min(points, round(1 + (points - 1) * share)))

    def _get(self, url: str):
        response = self.client.get(url)
        if response.status_code >= 400:
            raise BotError(f"GET {url} answered {response.status_code}")
        return response

    def _post(self, url: str, data: dict):
        response = self.client.post(url, data)
        if response.status_code >= 400:
            raise BotError(
                f"POST {url} answered {response.status_code}: {response.content[:200]!r}"
            )
        return response

    def run(self) -> BotResult:
        """Return the bot's result after walking the study from the start link to the end."""
        pid = (
            self.external_id or f"bot-{self.study.slug}-{self.index}-{self.rng.getrandbits(32):08x}"
        )
        start = reverse("studies:start", args=[self.study.slug])
        response = self.client.get(
            start, {"PROLIFIC_PID": pid, "STUDY_ID": "simulated", "SESSION_ID": f"s{self.index}"}
        )
        if response.status_code != 302:
            return BotResult(None, f"refused ({response.status_code})")
        participant = Participant.objects.get(study=self.study, external_id=pid)
        result = BotResult(participant, Participant.Status.ACTIVE)
        token = participant.token
        url = response["Location"]
        for _ in range(_MAX_STEPS):
            result.steps.append(url)
            response = self._get(url)
            if response.status_code == 302:
                location = response["Location"]
                if not location.startswith("/"):
                    result.finish = location  # the study's redirect, e.g. to Prolific
                    break
                url = location
                continue
            participant.refresh_from_db()
            stage = participant.stage
            if stage == Participant.Stage.CONSENT:
                response = self._post(url, {"consent": "yes"})
            elif stage == Participant.Stage.INSTRUCTIONS:
                response = self._post(url, {})
            elif stage == Participant.Stage.DEMOGRAPHICS:
                response = self._post(
                    url,
                    {
                        "age_range": self.rng.choice(Participant.AgeRange.values[:-1]),
                        "gender": self.rng.choice(Participant.Gender.values),
                        "first_language": self.rng.choice(["English", "Spanish", "German"]),
                    },
                )
            elif stage == Participant.Stage.TRIALS:
                seq = int(url.rstrip("/").rsplit("/", 1)[-1])
                trial = Trial.objects.select_related("stimulus", "participant__study").get(
                    participant=participant, seq=seq
                )
                _watch_instantly(trial)
                self._post(
                    reverse("participate:trial_played", args=[token, seq]),
                    {"play_seconds": f"{trial.stimulus.duration:.3f}"},
                )
                answers = {}
                for question in trial_questions(trial):
                    answers[f"q_{question.key}"] = self._value(trial, question.points)
                if trial.is_attention and any(v != trial.expected_value for v in answers.values()):
                    result.attention_failed += 1
                result.ratings += len(answers)
                response = self._post(url, answers)
            else:
                # The end page's button to the study's redirect (e.g. Prolific's completion URL).
                finish = _FINISH_LINK.search(response.content.decode())
                if finish:
                    result.finish = html.unescape(finish.group(1))
                break
            if response.status_code != 302:
                raise BotError(f"{url}: the page did not move on ({response.status_code})")
            url = response["Location"]
            if not url.startswith("/"):
                result.finish = url
                break
        participant.refresh_from_db()
        result.participant = participant
        result.status = participant.status
        return result


def _watch_instantly(trial: Trial) -> None:
    """Move the clip page's first showing back by the clip's length: a bot watches in no time,
    and the server's clock check (a clip cannot be reported played before it could have played)
    would refuse it. The only write a bot makes outside HTTP."""
    shown = timezone.now() - timedelta(seconds=trial.stimulus.duration + 1)
    Trial.objects.filter(pk=trial.pk).update(shown_at=shown)


def participants_simulate(
    *,
    study: Study,
    n: int,
    seed: int = 0,
    attention_fail_rate: float = 0.0,
    quality: Mapping[str, float] | None = None,
) -> list[BotResult]:
    """Return the results of n bots taking part in the study one after the other."""
    rng = random.Random(seed)
    table = dict(DEFAULT_QUALITY)
    table.update(quality or {})
    offset = Participant.objects.filter(study=study).count()
    results = []
    for i in range(n):
        bot = Bot(
            study=study,
            index=offset + i + 1,
            rng=random.Random(rng.getrandbits(64)),
            attention_fail_rate=attention_fail_rate,
            quality=table,
        )
        results.append(bot.run())
    return results
