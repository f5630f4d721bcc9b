"""Curriculum heat-maps (the paper's Figure 6): sampling probability per level over training."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def heatmap_figure(steps: Sequence[int], labels: Sequence[str], probabilities: np.ndarray, title: str = ""):
    """A matplotlib figure: rows = levels, columns = log steps, colour = sampling probability.

    ``probabilities`` has shape [len(steps), len(labels)].
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    probs = np.asarray(probabilities, dtype=float)
    height = max(2.5, 0.3 * len(labels) + 1.2)
    fig, ax = plt.subplots(figsize=(8, height), dpi=100)
    extent = (steps[0], steps[-1] if len(steps) > 1 else steps[0] + 1, len(labels) - 0.5, -0.5)
    image = ax.imshow(probs.T, aspect="auto", interpolation="nearest", cmap="viridis", extent=extent)
    ax.set_yticks(range(len(labels)), labels=labels, fontsize=7)
    ax.set_xlabel("training agent steps")
    ax.set_title(title or "curriculum sampling probability")
    fig.colorbar(image, ax=ax, label="probability")
    fig.tight_layout()
    return fig


def figure_to_rgb(fig) -> np.ndarray:
    """Render a figure to an [H, W, 3] uint8 array (for TensorBoard's add_image) and close it."""
    from matplotlib import pyplot as plt

    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return rgb
