"""What the optional extras bring, and the one line that says how to get a missing one.

The main install (``python3 -m pip install -e .``) carries what the vehicle uses. The
``[sweep]`` extra adds what only ``python -m autopilot sweep`` needs: dask.distributed (the
``dask`` engine), pyarrow (Parquet results) and PyYAML (YAML study files). A sweep that needs
none of them (``--engine local``, ``--format csv``, a TOML study file) runs without it.
"""

from __future__ import annotations

import importlib
import importlib.util
from importlib import metadata
from pathlib import Path

#: import name -> (the extra that brings it, the package it comes from)
PROVIDED = {
    "dask": ("sweep", "dask[distributed]"),
    "distributed": ("sweep", "dask[distributed]"),
    "pyarrow": ("sweep", "pyarrow"),
    "yaml": ("sweep", "PyYAML"),
}


class MissingExtra(ImportError):
    """A command needs a module of an extra that is not installed; ``str()`` is the one line to print."""


def installed(module: str) -> bool:
    """Whether ``module`` can be imported, without importing it (a ``None`` in ``sys.modules`` counts as absent)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def install_command(extra: str) -> str:
    """The command that installs ``extra`` into this environment."""
    root = Path(__file__).resolve().parent.parent
    if (root / "pyproject.toml").is_file():  # a checkout, installed with -e
        where = "." if root == Path.cwd().resolve() else str(root)
        return f'python3 -m pip install -e "{where}[{extra}]"'
    # Installed from a wheel: the extra's own requirements (the project is not on PyPI).
    try:
        reqs = metadata.requires("quadsim-autopilot") or []
    except metadata.PackageNotFoundError:
        reqs = []
    wanted = [r.split(";")[0].strip() for r in reqs if f'extra == "{extra}"' in r.replace("'", '"')]
    wanted = wanted or sorted({pkg for e, pkg in PROVIDED.values() if e == extra})
    return "python3 -m pip install " + " ".join(f'"{r}"' for r in wanted)


def message(command: str, needs: list[tuple[str, str, str]]) -> str:
    """One line: ``command`` needs the extra of ``needs`` = [(module, what needs it, how to do without)]."""
    extras = sorted({PROVIDED[m][0] for m, _, _ in needs})
    what = ", ".join(dict.fromkeys(PROVIDED[m][1] + (f" for {why}" if why else "") for m, why, _ in needs))
    line = f"{command} needs the {', '.join(f'[{e}]' for e in extras)} extra ({what}): "
    line += " and ".join(install_command(e) for e in extras)
    without = list(dict.fromkeys(alt for _, _, alt in needs if alt))
    return line + (f"; or use {', '.join(without)}" if without else "")


def require(command: str, needs: list[tuple[str, str, str]]) -> None:
    """Raise :class:`MissingExtra` naming every module of ``needs`` that is not installed."""
    missing = [n for n in needs if not installed(n[0])]
    if missing:
        raise MissingExtra(message(command, missing))


def need(module: str, command: str, alternative: str = ""):
    """Import and return ``module``, or raise :class:`MissingExtra` saying which extra brings it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if exc.name and exc.name.split(".")[0] != module.split(".")[0]:
            raise  # the module is there but something it imports is broken: show that
        raise MissingExtra(message(command, [(module.split(".")[0], "", alternative)])) from None
