"""A vectorised sum tree: batched priority updates and batched prefix-sum search, in numpy."""

from __future__ import annotations

import numpy as np

from rainbow.errors import RainbowError


class SumTree:
    """Binary tree whose leaves hold non-negative priorities and whose nodes hold subtree sums.

    Node 1 is the root; node i has children 2i and 2i+1; leaf j is node ``leaf_offset + j``.
    Updates rewrite the leaves and then recompute each ancestor from its two children, level by level,
    so repeated indices in one batch are harmless (the last value wins).
    """

    def __init__(self, capacity: int) -> None:
        if capacity <= 0:
            raise RainbowError(f"sum tree capacity must be positive, got {capacity}")
        self.capacity = capacity
        self.depth = max(1, int(np.ceil(np.log2(capacity))))
        self.leaf_offset = 1 << self.depth
        self.nodes = np.zeros(2 * self.leaf_offset, dtype=np.float64)

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(self.nodes[1])

    def get(self, indices: np.ndarray) -> np.ndarray:
        """Priorities of the given leaves."""
        return self.nodes[self.leaf_offset + np.asarray(indices, dtype=np.int64)]

    def update(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set the priorities of the given leaves (arrays of equal length)."""
        nodes = self.leaf_offset + np.asarray(indices, dtype=np.int64).ravel()
        values = np.asarray(priorities, dtype=np.float64).ravel()
        if nodes.shape != values.shape:
            raise RainbowError(f"got {nodes.size} indices but {values.size} priorities")
        if nodes.size == 0:
            return
        if np.any(values < 0) or not np.all(np.isfinite(values)):
            raise RainbowError("priorities must be finite and non-negative")
        self.nodes[nodes] = values
        for _ in range(self.depth):
            nodes = nodes >> 1
            self.nodes[nodes] = self.nodes[2 * nodes] + self.nodes[2 * nodes + 1]

    def find(self, masses: np.ndarray) -> np.ndarray:
        """For each mass u in [0, total], the leaf j with prefix(j) <= u < prefix(j) + p_j.

        Never returns a zero-priority leaf while the total is positive: when rounding pushes u past a
        subtree's sum, the search stays in the non-empty child.
        """
        u = np.asarray(masses, dtype=np.float64).copy()
        nodes = np.ones(u.shape, dtype=np.int64)
        for _ in range(self.depth):
            left = self.nodes[2 * nodes]
            right = self.nodes[2 * nodes + 1]
            go_right = (u >= left) & (right > 0)
            u = np.where(go_right, u - left, u)
            nodes = 2 * nodes + go_right
        return nodes - self.leaf_offset
