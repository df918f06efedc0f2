"""core_model.normalisation: the per-dim statistics CaMN and the FGD autoencoder share."""

import numpy as np
import pytest

from core_model.normalisation import Normalisation


def test_statistics_pool_every_frame_and_constant_dims_divide_by_one(tmp_path):
    rng = np.random.default_rng(0)
    takes = [rng.normal(3.0, 2.0, (50, 4)), rng.normal(3.0, 2.0, (30, 4))]
    for take in takes:
        take[:, 2] = 7.0  # a locked joint
    stats = Normalisation.fit(takes)
    pooled = np.concatenate(takes)
    np.testing.assert_allclose(stats.mean, pooled.mean(axis=0))
    assert stats.std[2] == 1.0
    np.testing.assert_allclose(stats.std[[0, 1, 3]], pooled.std(axis=0)[[0, 1, 3]])
    normalised = stats.apply(takes[0])
    assert normalised.dtype == np.float32
    np.testing.assert_array_equal(normalised[:, 2], 0.0)
    np.testing.assert_allclose(stats.invert(normalised), takes[0], atol=1e-5)
    stats.save(tmp_path / "stats.npz")
    again = Normalisation.load(tmp_path / "stats.npz")
    np.testing.assert_array_equal(again.mean, stats.mean)
    np.testing.assert_array_equal(again.std, stats.std)


def test_no_frames_is_refused_with_a_reason():
    with pytest.raises(ValueError, match="no training frames"):
        Normalisation.fit([])
