"""Serve the viewer on this machine (`ppc-swarm view RUN.h5`).

The file is opened once before the server starts, so a missing, foreign or damaged file is
refused with one line before anything listens; then each browser session opens it again,
read-only. The server listens on 127.0.0.1 only.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Callable
from pathlib import Path

from ...errors import require
from .data import RunView

#: The extra that brings the viewer's libraries.
EXTRA = "view"


def require_libraries() -> None:
    """`MissingExtraError` naming the extra when a library of the page is missing."""
    for module in ("panel", "holoviews", "datashader", "bokeh"):
        require(module, EXTRA, "ppc-swarm view")


class _ClosedTabs(logging.Filter):
    """Drops asyncio's report of a message to a browser tab that was closed meanwhile
    (tornado's WebSocketClosedError): a closed tab is not an error of the viewer's."""

    def filter(self, record: logging.LogRecord) -> bool:
        from tornado.iostream import StreamClosedError
        from tornado.websocket import WebSocketClosedError

        exc = record.exc_info[1] if record.exc_info else None
        text = record.getMessage()
        closed = (WebSocketClosedError.__name__ in text or StreamClosedError.__name__ in text
                  or isinstance(exc, WebSocketClosedError | StreamClosedError))
        return not closed


def free_port(address: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as sock:
        sock.bind((address, 0))
        return int(sock.getsockname()[1])


def serve(path: str | Path, port: int = 0, address: str = "127.0.0.1", show: bool = False,
          ready: Callable[[str], None] | None = None) -> None:
    """Serve the viewer of a run file on this machine until interrupted.

    The file is opened once first, so a missing, foreign or damaged file is refused with one
    line before anything listens; each browser session then opens it again, read-only.

    Parameters
    ----------
    path : str or Path
        The run file, live or finished.
    port : int
        The TCP port; 0 takes a free one.
    address : str
        The address to listen on (this machine only, by default).
    show : bool
        Open the system's browser on the page.
    ready : callable, optional
        ``ready(url)`` once the server listens.

    Raises
    ------
    MissingExtraError
        panel, holoviews, datashader or bokeh is not installed (the ``view`` extra).
    RunFileError
        The file cannot be viewed.
    """
    require_libraries()
    with RunView(path):  # refuse a bad file before anything listens
        pass
    import panel as pn

    from .app import build_page

    logging.getLogger("asyncio").addFilter(_ClosedTabs())
    port = port or free_port(address)
    url = f"http://{address}:{port}/"
    server = pn.serve({"/": lambda: build_page(path)}, port=port, address=address,
                      show=False, start=False, verbose=False,
                      title=f"ppc-swarm view {Path(path).name}",
                      websocket_origin=[f"{address}:{port}", f"localhost:{port}"])
    server.start()
    if ready is not None:
        ready(url)
    if show:
        import webbrowser

        webbrowser.open(url)
    server.io_loop.start()
