"""categorical_projection against a brute-force per-atom reference, plus edge cases."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rainbow import RainbowError, categorical_projection


def brute_force(next_probs, returns, discounts, support):
    """Per atom: move its mass to Tz clipped to the support, split linearly between neighbours."""
    probs, support = next_probs.double().numpy(), support.double().numpy()
    z = len(support)
    delta = (support[-1] - support[0]) / (z - 1)
    out = np.zeros_like(probs)
    for b in range(probs.shape[0]):
        for j in range(z):
            tz = min(max(float(returns[b]) + float(discounts[b]) * support[j], support[0]), support[-1])
            pos = (tz - support[0]) / delta
            for i in range(z):
                out[b, i] += probs[b, j] * max(0.0, 1.0 - abs(pos - i))
    return torch.from_numpy(out)


def test_matches_brute_force_on_random_inputs():
    gen = torch.Generator().manual_seed(0)
    support = torch.linspace(-10, 10, 21, dtype=torch.float64)
    probs = torch.softmax(torch.randn(64, 21, generator=gen, dtype=torch.float64), dim=1)
    returns = torch.randn(64, generator=gen, dtype=torch.float64) * 8
    discounts = torch.rand(64, generator=gen, dtype=torch.float64) * 1.2
    discounts[:8] = 0.0
    got = categorical_projection(probs, returns, discounts, support)
    torch.testing.assert_close(got, brute_force(probs, returns, discounts, support), atol=1e-10, rtol=0)
    torch.testing.assert_close(got.sum(1), torch.ones(64, dtype=torch.float64))


def test_target_exactly_on_an_atom_keeps_all_mass():
    support = torch.linspace(-2, 2, 5)
    probs = torch.tensor([[0.1, 0.2, 0.3, 0.25, 0.15]])
    got = categorical_projection(probs, torch.tensor([1.0]), torch.tensor([1.0]), support)
    torch.testing.assert_close(got, torch.tensor([[0.0, 0.1, 0.2, 0.3, 0.4]]))


def test_targets_beyond_the_support_are_clamped():
    support = torch.linspace(-1, 1, 3)
    probs = torch.tensor([[0.2, 0.3, 0.5], [0.2, 0.3, 0.5]])
    got = categorical_projection(probs, torch.tensor([50.0, -50.0]), torch.tensor([0.99, 0.99]), support)
    torch.testing.assert_close(got, torch.tensor([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))


def test_discount_zero_puts_mass_around_the_return():
    support = torch.linspace(-2, 2, 5)
    probs = torch.full((1, 5), 0.2)
    got = categorical_projection(probs, torch.tensor([0.25]), torch.tensor([0.0]), support)
    torch.testing.assert_close(got, torch.tensor([[0.0, 0.0, 0.75, 0.25, 0.0]]))


def test_rows_sum_to_one_in_float32():
    gen = torch.Generator().manual_seed(1)
    support = torch.linspace(-200, 200, 51)
    probs = torch.softmax(torch.randn(256, 51, generator=gen), dim=1)
    got = categorical_projection(
        probs, torch.randn(256, generator=gen) * 300, torch.full((256,), 0.97), support
    )
    torch.testing.assert_close(got.sum(1), torch.ones(256))
    assert (got >= 0).all()


def test_bad_shapes_raise():
    with pytest.raises(RainbowError, match="next_probs"):
        categorical_projection(torch.ones(2, 3), torch.zeros(2), torch.zeros(2), torch.zeros(4))
    with pytest.raises(RainbowError, match="returns and discounts"):
        categorical_projection(torch.ones(2, 3), torch.zeros(3), torch.zeros(2), torch.zeros(3))
