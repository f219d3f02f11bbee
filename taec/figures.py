"""The one place that sets matplotlib up: the Agg backend (no display), and PNG output.

Every figure of the pipeline (skill library, VAE, scenarios, training curves, report)
imports ``plt`` and :func:`save_figure` from here, so that the backend is chosen before
``pyplot`` is first imported and every PNG is written the same way: atomically, and
without the timestamp metadata that would make identical figures differ in bytes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from taec.io import atomic_path  # noqa: E402

__all__ = ["plt", "save_figure", "subsample"]

_MAX_LINES = 3000


def save_figure(fig: plt.Figure, final: str | Path) -> None:
    """Save ``fig`` as PNG atomically, with no timestamp metadata, and close it."""
    with atomic_path(final) as tmp:
        fig.savefig(tmp, format="png", dpi=120, metadata={"Software": None})
    plt.close(fig)


def subsample(n: int, k: int = _MAX_LINES) -> np.ndarray:
    """Evenly spaced indices ``(<= k,)``, at most ``k`` of ``n`` (deterministic)."""
    if n <= k:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, k).astype(np.int64))
