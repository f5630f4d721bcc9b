"""The C51 projection of a shifted, shrunk return distribution back onto the fixed support."""

from __future__ import annotations

import torch

from rainbow.errors import RainbowError


def categorical_projection(
    next_probs: torch.Tensor, returns: torch.Tensor, discounts: torch.Tensor, support: torch.Tensor
) -> torch.Tensor:
    """Project ``returns + discounts * support`` (with probabilities ``next_probs``) onto ``support``.

    Shapes: next_probs [B, Z], returns [B], discounts [B], support [Z] (evenly spaced, increasing)
    -> [B, Z]. Each target atom's mass is split linearly between its two neighbouring atoms; a target
    exactly on an atom gives all its mass to that atom, targets beyond the support are clamped to the
    end atoms, and discount 0 (terminal) puts everything on the atoms around ``returns``. Every row
    of the result sums to the row sum of ``next_probs`` (1 for probabilities).
    """
    if next_probs.dim() != 2 or support.dim() != 1 or next_probs.shape[1] != support.shape[0]:
        raise RainbowError(
            f"categorical_projection expects next_probs [B, Z] and support [Z], got "
            f"{tuple(next_probs.shape)} and {tuple(support.shape)}"
        )
    batch, num_atoms = next_probs.shape
    if returns.shape != (batch,) or discounts.shape != (batch,):
        raise RainbowError(
            f"categorical_projection expects returns and discounts of shape ({batch},), got "
            f"{tuple(returns.shape)} and {tuple(discounts.shape)}"
        )
    v_min, v_max = support[0], support[-1]
    delta = (v_max - v_min) / (num_atoms - 1)
    target = (returns[:, None] + discounts[:, None] * support[None, :]).clamp(v_min, v_max)
    position = ((target - v_min) / delta).clamp(0, num_atoms - 1)
    lower = position.floor()
    upper_weight = position - lower
    lower_index = lower.long()
    upper_index = (lower_index + 1).clamp(max=num_atoms - 1)
    projected = torch.zeros_like(next_probs)
    projected.scatter_add_(1, lower_index, next_probs * (1.0 - upper_weight))
    projected.scatter_add_(1, upper_index, next_probs * upper_weight)
    return projected
