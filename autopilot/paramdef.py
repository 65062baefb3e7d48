"""What a parameter is (name, type, unit, range, default, description, group, enumerated values,
bit meanings, and what a ground station's editor needs besides: step, decimals, reboot, display
group), apart from the table itself (:mod:`autopilot.params`), so that the controllers, which
declare their own parameters (:mod:`autopilot.controllers.registry`), need not import the table."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    name: str
    type: str  # "int" or "float"
    unit: str
    min: float
    max: float
    default: float
    description: str
    group: str = "misc"
    values: tuple = ()  # ((value, meaning), ...) for an enumerated integer; () = any in range
    # For a ground station's parameter editor (the component metadata, autopilot.mavlink.metadata):
    bits: tuple = ()  # ((bit index, meaning), ...) for an integer that is a bit mask
    increment: float = 0.0  # step the editor offers (0: none given; integers step by 1)
    decimals: int = -1  # decimal places to show (-1: derived from the range and the default)
    reboot: bool = False  # a change takes effect only after a restart (none does so far)
    display_group: str = ""  # the editor's group ("": the group of the name's prefix, params.display_group)

    def meaning(self, value) -> str:
        return dict(self.values).get(value, "")

    def typed_default(self):
        return int(self.default) if self.type == "int" else float(self.default)


def fparam(name, unit, lo, hi, default, desc, group="misc", **editor) -> Param:
    """A float parameter (``editor``: ``increment``, ``decimals``, ``reboot``, ``display_group``)."""
    return Param(name, "float", unit, lo, hi, default, desc, group, **editor)


def iparam(name, unit, lo, hi, default, desc, group="misc", values=(), **editor) -> Param:
    """An integer parameter (``editor`` as :func:`fparam`'s, and ``bits`` for a bit mask)."""
    if "bits" in editor:
        editor["bits"] = tuple(editor["bits"])
    return Param(name, "int", unit, lo, hi, default, desc, group, tuple(values), **editor)


def eparam(name, default, desc, group, values, **editor) -> Param:
    """An enumerated integer: its range is that of its values."""
    keys = [v for v, _ in values]
    return Param(name, "int", "", min(keys), max(keys), default, desc, group, tuple(values), **editor)
