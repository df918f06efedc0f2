"""Configs: every value names its source, the recipe config, and the ``config`` command."""

from __future__ import annotations

import dataclasses
import json

import pytest

from core_model.camn.config import (
    BEAT,
    BEAT_RECIPE,
    CONFIGS,
    TINY,
    CamnConfig,
    config_sources,
    get_config,
)

from .conftest import ROOT

FIELDS = [f.name for f in dataclasses.fields(CamnConfig)]


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_every_field_names_its_source(name):
    sources = config_sources(name)
    assert sorted(sources) == sorted(FIELDS)
    kinds = (
        "shipped yaml: ",
        "utils/config.py default: ",
        "reference code: ",
        "recipe (upstream issue #14): ",
        "ours: ",
    )
    for key, source in sources.items():
        assert source.startswith(kinds), (key, source)


def test_tiny_names_its_own_reason_wherever_it_differs_from_beat():
    sources = config_sources("tiny")
    changed = [key for key in FIELDS if getattr(TINY, key) != getattr(BEAT, key)]
    assert "hidden_size" in changed and "adv_warmup_epochs" in changed
    for key in changed:
        assert sources[key].startswith("ours: "), key
    for key in set(FIELDS) - set(changed):
        assert sources[key] == config_sources("beat")[key]


def test_beat_recipe_is_beat_with_the_recipes_adversarial_weight():
    assert get_config("beat_recipe") is BEAT_RECIPE
    differing = {key for key in FIELDS if getattr(BEAT_RECIPE, key) != getattr(BEAT, key)}
    assert differing == {"name", "adv_weight"}
    # Issue #14: "adam, lr 5e-4, batchsize 256, no adv epochs 40, adv weight 0.5".
    assert (BEAT_RECIPE.lr, BEAT_RECIPE.batch_size) == (5e-4, 256)
    assert (BEAT_RECIPE.adv_warmup_epochs, BEAT_RECIPE.adv_weight) == (40, 0.5)
    assert BEAT.adv_weight == 0.1  # the shipped yaml's
    sources = config_sources("beat_recipe")
    assert sources["adv_weight"].startswith("recipe (upstream issue #14)")
    assert "0.5" in config_sources("beat")["adv_weight"]
    assert "0.5" in config_sources("beat")["adv_warmup_epochs"]


def test_ablations_name_the_table_they_come_from():
    sources = config_sources("beat", ablations=["no_text"])
    assert sources["use_text"] == "ablation no_text (the paper's Table 5)"
    assert sources["use_audio"] == config_sources("beat")["use_audio"]


def test_config_command_prints_values_and_sources(capsys):
    from core_model.camn.__main__ import main

    assert main(["config", "--config", "beat_recipe", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["config"] == "beat_recipe"
    assert sorted(shown["fields"]) == sorted(FIELDS)
    assert shown["fields"]["adv_weight"]["value"] == 0.5
    assert main(["config", "--config", "beat"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(FIELDS)
    assert lines[FIELDS.index("static_filter")].split()[:3] == ["static_filter", "frozen", "ours:"]


def test_docs_show_the_beat_provenance_table(capsys):
    from core_model.camn.__main__ import main

    assert main(["config", "--config", "beat", "--markdown"]) == 0
    table = capsys.readouterr().out
    assert table.count("\n") == len(FIELDS) + 2
    assert table in (ROOT / "docs" / "camn.md").read_text(encoding="utf-8")
