"""matplotlib for the figures, loaded on first use (the ``plot`` extra), headless (Agg)."""

from __future__ import annotations

from ..errors import require


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, or `MissingExtraError` naming the extra."""
    matplotlib = require("matplotlib", "plot", "drawing figures")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
