"""matplotlib for the figures, loaded on first use (the ``plot`` extra), headless (Agg)."""

from __future__ import annotations

from pathlib import Path

from ..errors import RunFileError, require


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, or `MissingExtraError` naming the extra."""
    matplotlib = require("matplotlib", "plot", "drawing figures")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def image_format(path: str | Path) -> str:
    """The image format named by ``path``'s suffix ('png', 'pdf', 'svg', …), refused
    (`RunFileError`, before anything is drawn) when matplotlib cannot write it."""
    pyplot()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    formats = FigureCanvasAgg.get_supported_filetypes()
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in formats:
        raise RunFileError(f"{path}: unknown image format {suffix or '(no suffix)'!r}; "
                           f"expected a suffix of {', '.join(sorted(formats))}")
    return suffix
