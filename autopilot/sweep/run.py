"""Running a study: cut its flights into chunks, fly them on an engine, report progress."""

from __future__ import annotations

import math
import sys
import time

from .engines import Engine
from .flights import fly_chunk
from .study import Study

CHUNK_BYTES = 64e6  # positions kept per chunk: 24 bytes per flight and step


def chunked(flights: list, workers: int, steps: int = 12_000, most: int = 48) -> list[list]:
    """Contiguous chunks: about eight per worker (for balance and progress), at most ``most``
    flights, and few enough that a chunk's kept positions stay within ``CHUNK_BYTES``."""
    most = max(1, min(most, int(CHUNK_BYTES // (24 * (steps + 1)))))
    size = max(1, min(most, math.ceil(len(flights) / (8 * max(1, workers)))))
    return [flights[i : i + size] for i in range(0, len(flights), size)]


class Progress:
    """One line per update on ``stream``: done, rate, time left, failures (at most every ``every`` s)."""

    def __init__(self, total: int, stream=sys.stderr, every: float = 1.0) -> None:
        self.total, self.stream, self.every = total, stream, every
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.last = -math.inf

    def update(self, rows: list[dict]) -> None:
        self.done += len(rows)
        self.failed += sum(1 for r in rows if not r["ok"])
        now = time.perf_counter()
        if now - self.last >= self.every or self.done == self.total:
            self.last = now
            self.stream.write(self.line(now) + "\n")
            self.stream.flush()

    def line(self, now: float | None = None) -> str:
        el = (now or time.perf_counter()) - self.t0
        rate = self.done / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        eta = f"{left:.0f} s left" if math.isfinite(left) else "…"
        pct = 100.0 * self.done / self.total if self.total else 100.0
        return (
            f"sweep: {self.done}/{self.total} flights ({pct:.0f} %), {rate:.1f} flights/s, {eta}, {self.failed} failed"
        )


def run_study(study: Study, engine: Engine, progress: Progress | None = None) -> list[dict]:
    """Fly every flight of ``study`` on ``engine``; rows sorted by flight number."""
    flights = study.flights()
    rows = []
    steps = int(round(study.duration / study.dt))
    for chunk_rows in engine.run(fly_chunk, study.spec(), chunked(flights, engine.workers, steps)):
        rows.extend(chunk_rows)
        if progress:
            progress.update(chunk_rows)
    rows.sort(key=lambda r: r["flight"])
    return rows
