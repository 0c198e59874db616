"""Independent calls run here, in spawned processes or on a Dask scheduler, each result
yielded with its call's index as it completes: how the robustness study spreads its runs.

The calls must be module-level functions of picklable arguments. Whoever collects the
results orders them by index, so what is computed does not depend on where or in which
order the calls ran; only the wall time does.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from typing import Any

from ..errors import ScenarioError, require


def connect(scheduler: str, timeout_s: float = 30.0):
    """A Dask client of the scheduler at ``scheduler`` (``tcp://HOST:PORT``, the ``sweep``
    extra), or `ScenarioError` naming ``--scheduler`` where the address is malformed or no
    scheduler answers there within ``timeout_s``."""
    distributed = require("distributed", "sweep", f"the Dask scheduler {scheduler}")
    try:
        return distributed.Client(scheduler, timeout=timeout_s)
    except (ValueError, OSError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ScenarioError("--scheduler", scheduler, f"a Dask scheduler's address "
                            f"tcp://HOST:PORT that answers ({why})") from None


class Pool:
    """Where calls run: inline (``workers`` ≤ 1, no ``scheduler``), ``workers`` spawned
    processes, or the Dask scheduler at ``scheduler`` (``tcp://HOST:PORT``, the ``sweep``
    extra). A context manager: the processes or the scheduler's client live inside it.

    Processes are spawned, not forked: the parent may hold a Taichi runtime and its threads.
    """

    def __init__(self, workers: int = 1, scheduler: str | None = None) -> None:
        self.workers, self.scheduler = workers, scheduler
        self._processes = self._client = None

    def __enter__(self) -> Pool:
        if self.scheduler:
            self._client = connect(self.scheduler)
        elif self.workers > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._processes = ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context("spawn"))
        return self

    def __exit__(self, *exc: object) -> None:
        if self._client is not None:
            self._client.close()
        if self._processes is not None:
            self._processes.shutdown()
        self._processes = self._client = None

    def where(self) -> str:
        """Where the calls run, in words."""
        if self.scheduler:
            return f"on the Dask scheduler {self.scheduler}"
        return f"{self.workers} at a time" if self.workers > 1 else "one at a time"

    def completed(self, fn: Callable[..., Any], calls: list[tuple]) -> Iterator[tuple[int, Any]]:
        """(index, ``fn(*calls[index])``) for every call, as each completes."""
        if self._client is None and (self._processes is None or len(calls) < 2):
            for k, args in enumerate(calls):
                yield k, fn(*args)
            return
        if self._client is not None:
            from distributed import as_completed

            submit = functools.partial(self._client.submit, pure=False)
        else:
            from concurrent.futures import as_completed

            submit = self._processes.submit
        futures = {submit(fn, *args): k for k, args in enumerate(calls)}
        for future in as_completed(futures):
            yield futures[future], future.result()

    def map(self, fn: Callable[..., Any], calls: list[tuple]) -> list[Any]:
        """``[fn(*args) for args in calls]``, the calls spread as the pool spreads them."""
        done = dict(self.completed(fn, calls))
        return [done[k] for k in range(len(calls))]
