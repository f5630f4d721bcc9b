"""SumTree: sums, batched updates, proportional prefix-sum search."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from rainbow import RainbowError, SumTree


def test_total_and_updates_with_repeated_indices():
    tree = SumTree(10)
    tree.update(np.arange(10), np.arange(10, dtype=float))
    assert tree.total == 45.0
    tree.update(np.array([3, 3, 7]), np.array([100.0, 1.0, 0.0]))
    assert tree.total == 45.0 - 3 + 1 - 7
    np.testing.assert_array_equal(tree.get(np.array([3, 7])), [1.0, 0.0])


def test_find_returns_the_leaf_holding_each_mass():
    tree = SumTree(5)
    tree.update(np.arange(5), np.array([1.0, 0.0, 2.0, 0.0, 3.0]))
    masses = np.array([0.0, 0.5, 1.0, 2.9, 3.0, 5.99, 6.0])
    np.testing.assert_array_equal(tree.find(masses), [0, 0, 2, 2, 4, 4, 4])


def test_sampling_is_proportional_to_priority():
    rng = np.random.default_rng(0)
    priorities = rng.random(37) ** 2
    priorities[[3, 20]] = 0.0
    tree = SumTree(37)
    tree.update(np.arange(37), priorities)
    draws = tree.find(rng.random(200_000) * tree.total)
    counts = np.bincount(draws, minlength=37)
    assert counts[3] == 0 and counts[20] == 0
    nonzero = priorities > 0
    expected = priorities[nonzero] / priorities.sum() * draws.size
    assert stats.chisquare(counts[nonzero], expected).pvalue > 0.01


def test_bad_priorities_raise():
    tree = SumTree(4)
    with pytest.raises(RainbowError, match="non-negative"):
        tree.update(np.array([0]), np.array([-1.0]))
    with pytest.raises(RainbowError, match="capacity must be positive"):
        SumTree(0)
