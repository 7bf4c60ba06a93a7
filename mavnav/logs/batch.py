"""Run one function over many inputs in parallel: a local process pool, or a Dask cluster.

The same call runs on either engine and returns the results in the order of the inputs, so a
table built from them is the same whichever ran it (replays and SITL seeds are deterministic;
two different machines can still differ in the last bits if their numpy/BLAS builds differ).

- :class:`LocalEngine`: :class:`concurrent.futures.ProcessPoolExecutor` with ``workers``
  processes on this machine; ``workers=1`` runs in this process (no pickling, easy to debug).
- :class:`DaskEngine`: a ``distributed.Client`` on a running scheduler
  (``tcp://HOST:8786``), from the optional ``cluster`` extra (``pip install 'mavnav[cluster]'``).
  Every worker needs the same mavnav installed and the inputs (logs, config files) at the same
  paths: a shared filesystem or the same checkout on every machine.

The function and its inputs must pickle: a module-level function and frozen dataclasses of paths
and numbers (see :mod:`mavnav.logs.evaluate`). Benchmarks use it as::

    with open_engine(workers=2) as engine:
        rows = engine.map(run_once_job, jobs)
"""

from __future__ import annotations

import concurrent.futures
import os
from collections.abc import Callable, Sequence


class BatchError(RuntimeError):
    """The engine could not start, or a job failed; the message names the job."""


def _map(executor, fn: Callable, items: Sequence, on_done: Callable | None) -> list:
    """``[fn(item) for item in items]`` through a concurrent.futures executor, in input order."""
    items = list(items)
    results: list = [None] * len(items)
    if executor is None:
        for i, item in enumerate(items):
            results[i] = _run(fn, item)
            if on_done is not None:
                on_done(i, item, results[i])
        return results
    futures = {executor.submit(fn, item): i for i, item in enumerate(items)}
    try:
        for future in concurrent.futures.as_completed(futures):
            i = futures[future]
            results[i] = _result(future, items[i])
            if on_done is not None:
                on_done(i, items[i], results[i])
    except BaseException:
        for future in futures:
            future.cancel()
        raise
    return results


class LocalEngine:
    """Jobs in ``workers`` processes of this machine (``None``: one per CPU core)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self._pool = concurrent.futures.ProcessPoolExecutor(self.workers) if self.workers > 1 else None
        self.name = f"local pool, {self.workers} process{'es' if self.workers > 1 else ''}"

    def map(self, fn: Callable, items: Sequence, on_done: Callable | None = None) -> list:
        """``[fn(item) for item in items]``, computed in parallel; ``on_done(index, item, result)``
        is called in this thread as each one finishes (for progress and caches)."""
        return _map(self._pool, fn, items, on_done)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> LocalEngine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class DaskEngine:
    """Jobs on the workers of a Dask distributed scheduler at ``address`` (``tcp://HOST:8786``)."""

    def __init__(self, address: str, timeout_s: float = 10.0) -> None:
        """Connect within ``timeout_s``; :class:`BatchError` if the scheduler does not answer."""
        try:
            from distributed import Client
        except ImportError:
            raise BatchError("--scheduler needs Dask distributed: pip install 'mavnav[cluster]'") from None
        try:
            self._client = Client(address, timeout=timeout_s, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise BatchError(f"--scheduler {address}: cannot connect ({exc})") from None
        # the client's concurrent.futures face; pure=False: every submission runs (no result reuse)
        self._executor = self._client.get_executor(pure=False)
        workers = len(self._client.scheduler_info().get("workers", {}))
        self.name = f"dask scheduler {address}, {workers} worker{'s' if workers != 1 else ''}"

    def map(self, fn: Callable, items: Sequence, on_done: Callable | None = None) -> list:
        """As :meth:`LocalEngine.map`."""
        return _map(self._executor, fn, items, on_done)

    def close(self) -> None:
        self._client.close()

    def __enter__(self) -> DaskEngine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _run(fn: Callable, item):
    try:
        return fn(item)
    except Exception as exc:
        raise BatchError(f"job {item!r} failed: {type(exc).__name__}: {exc}") from exc


def _result(future, item):
    try:
        return future.result()
    except Exception as exc:
        raise BatchError(f"job {item!r} failed: {type(exc).__name__}: {exc}") from exc


def open_engine(workers: int | None = None, scheduler: str = "", timeout_s: float = 10.0) -> LocalEngine | DaskEngine:
    """The Dask engine when ``scheduler`` is given, else a local pool of ``workers`` processes."""
    return DaskEngine(scheduler, timeout_s) if scheduler else LocalEngine(workers)
