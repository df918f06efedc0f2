"""The CaMN generator and discriminator: reference sizes, ablations, output layout."""

from __future__ import annotations

import math
import warnings

import pytest
import torch
from torch import nn

from core_model.camn.config import ABLATIONS, BEAT, TINY, apply_ablations, get_config
from core_model.camn.discriminator import ConvDiscriminator
from core_model.camn.model import CaMN, TemporalBlock, parameter_breakdown, parameter_count
from core_model.skeleton import BEAT_BODY_JOINTS, BEAT_TRAIN_JOINTS

REFERENCE_TOTAL = 16_365_225
# The reference's counts per module, computed from its layer definitions (docs/camn.md).
REFERENCE_BREAKDOWN = {
    "WavEncoder": 833_280,
    "Face encoder": 23_872,
    "Word embedding": 1_737_900,
    "Text TCN + Linear": 1_185_152,
    "Speaker emb": 312,
    "Emotion emb + conv tail": 5_464,
    "Body BiLSTM": 6_172_672,
    "Body MLP": 36_379,
    "Hands BiLSTM": 6_227_968,
    "Hands MLP": 47_602,
    "Audio fusion MLP": 51_456,
    "Face fusion MLP": 43_168,
}
# Which breakdown rows an ablation must empty.
REMOVED = {
    "no_cascade": ("Audio fusion MLP", "Face fusion MLP"),
    "no_text": ("Word embedding", "Text TCN + Linear"),
    "no_audio": ("WavEncoder", "Audio fusion MLP"),
    "no_speaker": ("Speaker emb",),
    "no_face": ("Face encoder", "Face fusion MLP"),
    "no_emotion": ("Emotion emb + conv tail",),
    "no_semantic_weighting": (),
}


def batch_for(config, batch: int = 3, frames: int = 34) -> dict[str, torch.Tensor]:
    generator = torch.Generator().manual_seed(0)
    seed = torch.zeros(batch, frames, 142)
    seed[:, :4, :141] = torch.randn(batch, 4, 141, generator=generator)
    seed[:, :4, 141] = 1
    return {
        "seed": seed,
        "audio": torch.randn(batch, config.audio_samples, generator=generator) * 0.1,
        "facial": torch.rand(batch, frames, 51, generator=generator),
        "words": torch.randint(0, config.vocab_size, (batch, frames), generator=generator),
        "speaker": torch.randint(0, config.speakers, (batch,), generator=generator),
        "emotion": torch.randint(0, 8, (batch, frames), generator=generator),
    }


def test_beat_config_has_the_reference_parameter_count():
    model = CaMN(BEAT)
    total = parameter_count(model)
    assert abs(total - REFERENCE_TOTAL) / REFERENCE_TOTAL < 0.01
    assert total == REFERENCE_TOTAL
    assert dict(parameter_breakdown(model)) == REFERENCE_BREAKDOWN
    assert sum(count for _, count in parameter_breakdown(model)) == total
    assert parameter_count(ConvDiscriminator(BEAT)) == 343_390


def test_beat_forward_shapes_one_feature_per_frame():
    model = CaMN(BEAT).eval()
    inputs = batch_for(BEAT, batch=2)
    assert model.audio_encoder(inputs["audio"], 34).shape == (2, 34, 128)
    # 36266 samples give exactly 34 features before any cropping.
    assert model.audio_encoder.blocks(inputs["audio"].unsqueeze(1)).shape == (2, 128, 34)
    with torch.no_grad():
        out = model(**inputs)
    assert out.shape == (2, 34, 141)
    assert model.decoder_in == 446
    assert ConvDiscriminator(BEAT)(out).shape == (2,)


@pytest.mark.parametrize("ablation", sorted(ABLATIONS))
def test_beat_ablation_removes_the_branch(ablation):
    config = apply_ablations(BEAT, [ablation])
    rows = dict(parameter_breakdown(CaMN(config)))
    for name in REMOVED[ablation]:
        assert rows[name] == 0, name
    kept = set(REFERENCE_BREAKDOWN) - set(REMOVED[ablation])
    # The decoders and fusions shrink with their inputs; the other encoders stay as they are.
    for name in kept - {"Body BiLSTM", "Hands BiLSTM", "Audio fusion MLP", "Face fusion MLP"}:
        assert rows[name] == REFERENCE_BREAKDOWN[name], name
    if REMOVED[ablation] or ablation == "no_cascade":
        assert sum(rows.values()) < REFERENCE_TOTAL
    else:
        assert sum(rows.values()) == REFERENCE_TOTAL
        assert config.semantic_weighting == "none"
    assert config.ablations == (ablation,)


@pytest.mark.parametrize(
    "ablations",
    [[name] for name in sorted(ABLATIONS)] + [sorted(ABLATIONS)],
    ids=[*sorted(ABLATIONS), "all"],
)
def test_tiny_ablation_forward_and_backward(ablations):
    torch.manual_seed(0)
    config = get_config("tiny", ablations=ablations)
    model = CaMN(config)
    inputs = batch_for(config)
    out = model(**inputs)
    assert out.shape == (3, 34, 141)
    out.square().mean().backward()
    grads = [p.grad for p in model.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert any(g.abs().sum() > 0 for g in grads)
    # Inputs of removed branches may be left out altogether.
    skip = {
        "no_text": "words",
        "no_audio": "audio",
        "no_speaker": "speaker",
        "no_face": "facial",
        "no_emotion": "emotion",
    }
    reduced = {k: v for k, v in inputs.items() if k not in {skip.get(a) for a in ablations}}
    with torch.no_grad():
        model.eval()
        assert model(**reduced).shape == (3, 34, 141)


def test_no_cascade_feeds_raw_features_and_no_body_output_to_the_hands():
    full, flat = CaMN(TINY), CaMN(apply_ablations(TINY, ["no_cascade"]))
    assert flat.audio_fusion is None and flat.face_fusion is None
    assert flat.decoder_in == full.decoder_in
    assert flat.hands_lstm.input_size == full.hands_lstm.input_size - 27


def test_a_missing_input_of_a_present_branch_is_an_error():
    model = CaMN(TINY)
    inputs = batch_for(TINY)
    del inputs["audio"]
    with pytest.raises(ValueError, match="audio branch"):
        model(**inputs)


def test_output_layout_puts_body_joints_where_the_reference_does():
    """Body outputs land in dims 0:18 and 75:84 (Spine..RightForeArm, LeftShoulder..ForeArm)."""
    model = CaMN(TINY)
    body_dims = [
        3 * BEAT_TRAIN_JOINTS.index(name) + k for name in BEAT_BODY_JOINTS for k in range(3)
    ]
    assert body_dims == [*range(0, 18), *range(75, 84)]
    body = torch.arange(27.0).expand(1, 1, 27)
    hands = 100 + torch.arange(114.0).expand(1, 1, 114)
    placed = torch.cat([body, hands], dim=2)[:, :, model.output_order][0, 0]
    assert placed[0:18].tolist() == list(range(18))
    assert placed[75:84].tolist() == list(range(18, 27))
    assert placed[18:75].tolist() == [100 + i for i in range(57)]
    assert placed[84:141].tolist() == [100 + i for i in range(57, 114)]


def pytorch_conv_std(fan_in: int) -> float:
    """The std of PyTorch's Conv1d weight init: U(-1/sqrt(fan_in), 1/sqrt(fan_in))."""
    return 1 / math.sqrt(fan_in) / math.sqrt(3)


def reference_style_conv(i: int, o: int) -> nn.Module:
    """The reference's TCN conv: old-style weight norm, then N(0, 0.01) written into weight."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torch.nn.utils.weight_norm is deprecated
        conv = torch.nn.utils.weight_norm(nn.Conv1d(i, o, 2, padding=1))
    conv.weight.data.normal_(0, 0.01)
    return conv


def test_the_references_normal_init_is_discarded_at_the_first_forward():
    torch.manual_seed(0)
    conv = reference_style_conv(300, 256)
    assert conv.weight.std().item() == pytest.approx(0.01, rel=0.02)
    conv(torch.zeros(1, 300, 5))
    # Weight norm recomputed weight from the untouched g and v: PyTorch's init is what trains.
    assert conv.weight.std().item() == pytest.approx(pytorch_conv_std(300 * 2), rel=0.02)


@pytest.mark.parametrize("conv_init", ["pytorch", "normal"])
def test_text_tcn_weights_after_the_first_forward(conv_init):
    torch.manual_seed(0)
    block = TemporalBlock(300, 256, 2, 1, 0.3, conv_init=conv_init)
    block(torch.zeros(2, 300, 34))
    for conv, fan_in in ((block.conv1, 300 * 2), (block.conv2, 256 * 2)):
        expected = pytorch_conv_std(fan_in) if conv_init == "pytorch" else 0.01
        assert conv.weight.std().item() == pytest.approx(expected, rel=0.02)
        assert abs(conv.weight.mean().item()) < 0.1 * expected
    # The 1x1 shortcut is not weight-normed: its N(0, 0.01) applies, as in the reference.
    assert block.shortcut.weight.std().item() == pytest.approx(0.01, rel=0.02)


def test_config_picks_the_text_conv_init():
    stds = {}
    for conv_init in ("pytorch", "normal"):
        torch.manual_seed(0)
        model = CaMN(TINY.replace(text_conv_init=conv_init))
        conv = model.text_encoder.tcn[0].conv1
        stds[conv_init] = conv.weight.std().item()
    # tiny: 16 word dims x kernel 2 in, so PyTorch's std is 0.102, ten times N(0, 0.01)'s.
    assert stds["pytorch"] == pytest.approx(pytorch_conv_std(32), rel=0.1)
    assert stds["normal"] == pytest.approx(0.01, rel=0.1)
    assert BEAT.text_conv_init == "pytorch"
    with pytest.raises(ValueError, match="text_conv_init"):
        TINY.replace(text_conv_init="xavier")
