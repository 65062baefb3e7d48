"""Named slots in the flat float arrays the compiled kernels share.

A kernel reads ``a[S_GPS_VEL + 1]``, never ``a[37]``: each module declares its slots in
order with a :class:`Layout`, which hands out offsets as plain ints (so numba folds them
into constants) and remembers names, sizes and units for documentation and tests.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Slot:
    name: str
    offset: int
    size: int
    unit: str
    doc: str


class Layout:
    def __init__(self, name: str) -> None:
        self.name = name
        self.slots: list[Slot] = []
        self.size = 0

    def __call__(self, name: str, size: int = 1, unit: str = "", doc: str = "") -> int:
        """Reserve ``size`` consecutive floats; return the first one's offset."""
        offset = self.size
        self.slots.append(Slot(name, offset, size, unit, doc))
        self.size += size
        return offset

    def by_name(self, name: str) -> Slot:
        for s in self.slots:
            if s.name == name:
                return s
        raise KeyError(f"{self.name} has no slot {name!r}")

    def markdown(self) -> str:
        """The layout as a Markdown table (offset, name, size, unit, meaning)."""
        rows = ["| offset | slot | size | unit | meaning |", "|---|---|---|---|---|"]
        rows += [f"| {s.offset} | `{s.name}` | {s.size} | {s.unit or '—'} | {s.doc} |" for s in self.slots]
        return "\n".join(rows)
