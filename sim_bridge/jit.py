"""The compile decorator used by every kernel: numba ``njit`` with an on-disk cache.

numba's own cache only notices a change in the file of the function it compiled, not in
the functions and module constants it calls from other files, so an edited layout in one
module could run with stale machine code from another. The cache therefore lives in a
folder named after a hash of all flight-stack sources: any edit starts a fresh cache.
Set ``QUADSIM_JIT_CACHE`` to choose the parent folder (default: the user cache dir).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba import njit

_ROOT = Path(__file__).resolve().parent.parent


def _source_hash() -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for pkg in ("autopilot", "sim_bridge"):
        for path in sorted((_ROOT / pkg).rglob("*.py")):
            h.update(str(path.relative_to(_ROOT)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _cache_dir() -> str:
    base = os.environ.get("QUADSIM_JIT_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "quadsim-jit"
    )
    return os.path.join(base, _source_hash())


numba.config.CACHE_DIR = _cache_dir()


def jit(func):
    """Compile ``func`` in nopython mode, cached on disk (see module docstring)."""
    return njit(cache=True)(func)
