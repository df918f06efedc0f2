"""Training: the adversarial term after the warm-up, checkpoints, resume, fine-tuning, progress."""

from __future__ import annotations

import json
import shutil

import pytest
import torch

from core_model.camn.config import TINY, CamnConfig
from core_model.camn.data import CamnData
from core_model.camn.discriminator import ConvDiscriminator
from core_model.camn.model import CaMN
from core_model.camn.train import (
    TorchWindows,
    latest_checkpoint,
    load_checkpoint,
    seed_input,
    train,
    train_step,
)


def _state(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def _changed(before: dict, module: torch.nn.Module) -> bool:
    return any(not torch.equal(before[k], v) for k, v in module.state_dict().items())


@pytest.fixture(scope="module")
def windows(beat_folder, tmp_path_factory):
    data = CamnData.build(beat_folder, cache_dir=tmp_path_factory.mktemp("cache"))
    config = TINY.replace(vocab_size=len(data.vocabulary), speakers=data.speakers.size)
    return config, data.windows("train", config)


@pytest.mark.slow
def test_discriminator_trains_only_when_adversarial(windows):
    config, train_windows = windows
    torch.manual_seed(0)
    generator, discriminator = CaMN(config), ConvDiscriminator(config)
    g_opt = torch.optim.Adam(generator.parameters(), lr=config.lr, betas=config.betas)
    d_opt = torch.optim.Adam(discriminator.parameters(), lr=config.d_lr, betas=config.betas)
    batch = next(iter(torch.utils.data.DataLoader(TorchWindows(train_windows), batch_size=8)))
    cpu = torch.device("cpu")

    d_before, g_before = _state(discriminator), _state(generator)
    warm = train_step(
        generator, discriminator, g_opt, d_opt, batch, config, adversarial=False, device=cpu
    )
    assert set(warm) == {"rec", "loss"} and warm["loss"] == warm["rec"]
    assert not _changed(d_before, discriminator)
    assert _changed(g_before, generator)

    d_before = _state(discriminator)
    adv = train_step(
        generator, discriminator, g_opt, d_opt, batch, config, adversarial=True, device=cpu
    )
    assert set(adv) == {"rec", "adv", "d_loss", "loss"}
    assert adv["adv"] > 0 and adv["d_loss"] > 0
    assert adv["loss"] == pytest.approx(adv["rec"] + adv["adv"])
    assert _changed(d_before, discriminator)


@pytest.mark.slow
def test_discriminator_sees_generated_windows_alone_in_both_steps(windows):
    """Its train-mode logits of the generated batch are the same in the D and the G step.

    Batch norm normalises by the batch's statistics, so a generated batch put through the
    discriminator together with real windows gets other logits than alone. With the
    discriminator's learning rate 0 its weights are the same in both steps, and the
    generated batch is the same tensor, so only batch composition could tell them apart.
    """
    config, train_windows = windows
    assert config.d_layers == 1  # no dropout in the discriminator's LSTM: calls are comparable
    torch.manual_seed(0)
    generator, discriminator = CaMN(config), ConvDiscriminator(config)
    g_opt = torch.optim.Adam(generator.parameters(), lr=config.lr, betas=config.betas)
    d_opt = torch.optim.Adam(discriminator.parameters(), lr=0.0, betas=config.betas)
    batch = next(iter(torch.utils.data.DataLoader(TorchWindows(train_windows), batch_size=8)))
    calls = []
    discriminator.register_forward_hook(
        lambda module, args, logits: calls.append((args[0].detach(), logits.detach()))
    )
    train_step(
        generator,
        discriminator,
        g_opt,
        d_opt,
        batch,
        config,
        adversarial=True,
        device=torch.device("cpu"),
    )
    *d_step, (generated, g_logits) = calls  # the generator step's call comes last
    d_logits = None
    for inputs, logits in d_step:
        # The discriminator step's rows that hold the generated windows, wherever they sit.
        rows = [k for k in range(inputs.shape[0]) if torch.equal(inputs[k], generated[0])]
        if rows:
            d_logits = logits[rows[0] : rows[0] + generated.shape[0]]
            assert torch.equal(inputs[rows[0] : rows[0] + generated.shape[0]], generated)
    assert d_logits is not None
    torch.testing.assert_close(d_logits, g_logits, rtol=1e-6, atol=1e-6)
    # The real batch differs from the generated one, so mixing them would change the logits.
    mixed = discriminator(torch.cat([batch["pose"], generated]))[batch["pose"].shape[0] :]
    assert (mixed - g_logits).abs().max() > 1e-4


def test_seed_input_flags_the_seed_frames():
    pose = torch.arange(2 * 34 * 141, dtype=torch.float32).reshape(2, 34, 141)
    seed = seed_input(pose, 4)
    assert seed.shape == (2, 34, 142)
    assert torch.equal(seed[:, :4, :141], pose[:, :4])
    assert seed[:, :4, 141].eq(1).all() and seed[:, 4:].eq(0).all()


@pytest.mark.slow
def test_cli_run_writes_checkpoints_history_and_plot(tiny_run):
    assert sorted(p.name for p in (tiny_run / "checkpoints").iterdir()) == [
        "epoch_0001.pt",
        "epoch_0002.pt",
    ]
    assert (tiny_run / "best.pt").is_file()
    assert (tiny_run / "history.png").is_file() or (tiny_run / "history.svg").is_file()
    svg = tiny_run / "history.svg"
    if svg.is_file():
        assert svg.read_text().startswith("<svg") and "polyline" in svg.read_text()
    history = json.loads((tiny_run / "history.json").read_text())
    assert [e["epoch"] for e in history["epochs"]] == [1, 2]
    assert history["selection"] == "val_fgd"
    assert history["takes"] == {"train": 2, "val": 1, "test": 0}
    assert history["static_filter"] == "frozen"
    assert history["dropped_static_windows"] == {"train": 0, "val": 0}
    first, second = history["epochs"]
    # tiny warms up for 1 epoch: then the discriminator trains and the generator loss has the term.
    assert not first["adversarial"] and "adv" not in first["train"]
    assert second["adversarial"] and second["train"]["adv"] > 0 and second["train"]["d_loss"] > 0
    assert second["train"]["loss"] == pytest.approx(second["train"]["rec"] + second["train"]["adv"])
    for entry in history["epochs"]:
        assert entry["val"]["loss"] > 0 and entry["val"]["fgd"] >= 0
    assert history["best"]["metric"] == "val_fgd"
    assert (tiny_run / "fgd_ae" / "autoencoder.json").is_file()
    fgd_manifest = json.loads((tiny_run / "fgd_ae" / "autoencoder.json").read_text())
    assert fgd_manifest["training"]["takes"] == ["2_scott_0_70_70", "4_lawrence_0_47_47"]

    one, two = (load_checkpoint(tiny_run / "checkpoints" / f"epoch_000{k}.pt") for k in (1, 2))
    assert {"model", "discriminator", "optimizer", "d_optimizer", "epoch", "config"} <= set(one)
    assert {"normalisation", "vocabulary", "speakers", "split"} <= set(one)
    assert one["vocabulary"][:4] == ["<pad>", "<sos>", "<eos>", "<unk>"]
    # The discriminator is untouched in the warm-up epoch (it equals a fresh one from the run's
    # seed) and trained in the second.
    config = CamnConfig.from_dict(one["config"])
    torch.manual_seed(config.seed)
    CaMN(config)
    fresh = ConvDiscriminator(config).state_dict()
    assert all(torch.equal(fresh[k], v) for k, v in one["discriminator"].items())
    assert any(not torch.equal(v, two["discriminator"][k]) for k, v in one["discriminator"].items())
    assert one["d_optimizer"]["state"] == {} and two["d_optimizer"]["state"]


@pytest.mark.slow
def test_resume_continues_at_the_next_epoch_with_the_optimizer_state(
    tiny_run, tmp_path, beat_folder
):
    from core_model.camn.__main__ import main

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    before = load_checkpoint(latest_checkpoint(run))
    args = ["train", "--data", str(beat_folder), "--out", str(run), "--epochs", "3", "--quiet"]
    assert main(args) == 1  # the folder holds a run: refuse to start over without --resume
    assert main([*args, "--resume"]) == 0
    assert latest_checkpoint(run).name == "epoch_0003.pt"
    after = load_checkpoint(run / "checkpoints" / "epoch_0003.pt")
    history = json.loads((run / "history.json").read_text())
    assert [e["epoch"] for e in history["epochs"]] == [1, 2, 3]
    assert history["epochs"][:2] == json.loads((tiny_run / "history.json").read_text())["epochs"]
    # Adam's step counts carry on from the checkpoint rather than restarting.
    step_before = float(before["optimizer"]["state"][0]["step"])
    assert float(after["optimizer"]["state"][0]["step"]) == pytest.approx(step_before * 3 / 2)
    assert after["vocabulary"] == before["vocabulary"]


@pytest.mark.slow
def test_init_fine_tunes_and_progress_callback(tiny_run, beat_folder, tmp_path):
    events = []
    summary = train(
        "tiny",
        beat_folder,
        tmp_path / "fine",
        epochs=1,
        init=tiny_run,
        on_progress=events.append,
        progress_bar=False,
        fgd_dir=tiny_run / "fgd_ae",
        cache_dir=tiny_run / "cache",
        log=lambda message: None,
    )
    assert summary["epochs_run"] == 1
    history = json.loads((tmp_path / "fine" / "history.json").read_text())
    assert history["init"] == str(tiny_run)
    steps = [e for e in events if e["event"] == "step"]
    assert steps and {"epoch", "epochs", "step", "steps", "losses", "eta_seconds"} <= set(steps[0])
    assert steps[-1]["step"] == steps[-1]["steps"]
    assert events[-1]["event"] == "epoch" and events[-1]["val"]["fgd"] is not None
    best = load_checkpoint(tiny_run / "best.pt")
    fine = load_checkpoint(tmp_path / "fine" / "checkpoints" / "epoch_0001.pt")
    assert fine["vocabulary"][: len(best["vocabulary"])] == best["vocabulary"]
    assert torch.equal(fine["normalisation"]["mean"], best["normalisation"]["mean"])


@pytest.mark.slow
def test_progress_callback_can_stop_a_run(beat_folder, tmp_path, tiny_run):
    def stop(event):
        if event["event"] == "epoch":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(
            "tiny",
            beat_folder,
            tmp_path / "stopped",
            epochs=3,
            on_progress=stop,
            progress_bar=False,
            fgd_dir=tiny_run / "fgd_ae",
            cache_dir=tiny_run / "cache",
            log=lambda message: None,
        )
    assert latest_checkpoint(tmp_path / "stopped").name == "epoch_0001.pt"


@pytest.mark.slow
def test_static_filter_option_reaches_the_run_and_its_autoencoder(beat_folder, tmp_path, tiny_run):
    from core_model.camn.__main__ import main

    out = tmp_path / "reference"
    args = ["train", "--data", str(beat_folder), "--out", str(out), "--epochs", "1", "--quiet"]
    cache = ["--cache-dir", str(tiny_run / "cache")]
    assert main([*args, *cache, "--static-filter", "reference"]) == 0
    assert json.loads((out / "config.json").read_text())["static_filter"] == "reference"
    assert json.loads((out / "history.json").read_text())["static_filter"] == "reference"
    fgd = json.loads((out / "fgd_ae" / "autoencoder.json").read_text())["training"]
    assert fgd["static_filter"] == "reference" and fgd["dropped_static_windows"] == 0
