"""Where a study's chunks are flown: this machine's cores, or a Dask cluster.

Both engines run the same :func:`autopilot.sweep.flights.fly_chunk` on the same chunks
and hand back each chunk's rows as it finishes; since flights do not interact, the rows
are the same whatever the engine, the number of workers or the order of completion.

* :class:`LocalEngine`: a pool of ``workers`` processes (default: every core), one core
  each; ``workers = 1`` flies in this process.
* :class:`DaskEngine`: a ``dask.distributed`` ``LocalCluster`` of ``workers`` one-thread
  processes, or the running cluster whose scheduler is at ``scheduler`` (its workers need
  this package installed).
"""

from __future__ import annotations

import multiprocessing
import os
from abc import ABC, abstractmethod
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

ENGINES = ("local", "dask")


class EngineError(RuntimeError):
    """The engine could not run the study (no scheduler, no workers, a worker failed)."""


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class Engine(ABC):
    name: str
    workers: int

    @abstractmethod
    def run(self, fn, spec: dict, chunks: list[list]) -> Iterator[list[dict]]:
        """Yield ``fn(spec, chunk)`` for every chunk, in order of completion."""

    def close(self) -> None:  # noqa: B027 - most engines hold nothing to release
        """Release what the engine holds (processes, a cluster)."""

    def describe(self) -> str:
        return f"{self.name}, {self.workers} worker{'s' if self.workers != 1 else ''}"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalEngine(Engine):
    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = cores() if workers is None else int(workers)
        if self.workers < 1:
            raise ValueError(f"--workers {workers}: need at least 1")

    def run(self, fn, spec, chunks):
        if self.workers == 1 or len(chunks) == 1:
            for chunk in chunks:
                yield fn(spec, chunk)
            return
        # spawn, not fork: a forked numba thread pool is not safe.
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(self.workers, len(chunks)), mp_context=ctx) as pool:
            futures = [pool.submit(fn, spec, chunk) for chunk in chunks]
            try:
                for fut in as_completed(futures):
                    try:
                        yield fut.result()
                    except BrokenProcessPool as exc:
                        raise EngineError(f"a worker process died ({exc}); the study was not finished") from None
            finally:
                for fut in futures:
                    fut.cancel()


class DaskEngine(Engine):
    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None, timeout: float = 10.0) -> None:
        from ..extras import MissingExtra, need

        try:
            need("distributed", "--engine dask", "--engine local")
        except MissingExtra as exc:  # the [sweep] extra is not installed
            raise EngineError(str(exc)) from None
        from dask.distributed import Client, LocalCluster

        self.scheduler, self.cluster, self.timeout = scheduler, None, float(timeout)
        if scheduler:
            try:
                self.client = Client(scheduler, timeout=f"{timeout:g}s")
            except (OSError, TimeoutError) as exc:
                raise EngineError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
            try:
                self.client.wait_for_workers(1, timeout=timeout)
            except TimeoutError:
                self.client.close()
                raise EngineError(f"the Dask scheduler at {scheduler} has no workers (waited {timeout:g} s)") from None
            self.workers = len(self.client.scheduler_info(n_workers=-1)["workers"])
        else:
            self.workers = cores() if workers is None else int(workers)
            if self.workers < 1:
                raise ValueError(f"--workers {workers}: need at least 1")
            import logging

            self.cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self.client = Client(self.cluster)

    def describe(self) -> str:
        where = f"scheduler {self.scheduler}" if self.scheduler else "LocalCluster"
        return f"dask ({where}), {self.workers} worker{'s' if self.workers != 1 else ''}"

    def run(self, fn, spec, chunks):
        from dask.distributed import wait

        futures = [self.client.submit(fn, spec, chunk, pure=False) for chunk in chunks]
        pending = futures
        try:
            while pending:
                try:
                    done, pending = wait(pending, timeout=self.timeout, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    # Slow chunks are fine; a cluster with no worker left would wait for ever.
                    if not self.client.scheduler_info(n_workers=-1)["workers"]:
                        raise EngineError(
                            f"the Dask cluster has had no workers for {self.timeout:g} s; the study was not finished"
                        ) from None
                    continue
                pending = list(pending)
                for fut in done:
                    try:
                        yield fut.result()
                    except ModuleNotFoundError as exc:
                        raise EngineError(
                            f"a Dask worker cannot import {exc.name!r}: every worker needs this project installed"
                        ) from None
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_engine(name: str, scheduler: str | None = None, workers: int | None = None, timeout: float = 10.0) -> Engine:
    if name not in ENGINES:
        raise ValueError(f"--engine {name!r}: choose one of {', '.join(ENGINES)}")
    if scheduler and name != "dask":
        raise ValueError("--scheduler is for --engine dask")
    if name == "dask":
        return DaskEngine(scheduler, workers, timeout)
    return LocalEngine(workers)
