"""Component metadata: what each parameter means, for a ground station's parameter editor.

MAVLink's component information service, as PX4 serves it and QGroundControl and MAVSDK read
it: ``COMPONENT_METADATA`` (or the older ``COMPONENT_INFORMATION``), answered to
MAV_CMD_REQUEST_MESSAGE, gives the MAVLink-FTP URI and CRC of a *general* metadata file
(``component_metadata/general.schema.json``); that file lists, per metadata type, the URI and
CRC of the type's own file, here only COMP_METADATA_TYPE_PARAMETER's *parameter* metadata
(``component_metadata/parameter.schema.json``). Both are generated from the one parameter table
(:mod:`autopilot.params`, controller plugins included) when first asked for, once per vehicle,
and served from memory by :mod:`autopilot.mavlink.ftp_service`.

Choices, and where they come from:

* Plain JSON under ``.json`` names (PX4 serves ``.json.xz``): QGroundControl 4.x inflates by the
  ``.xz`` suffix and 5.x by content (``QGCCompression::decompressIfNeeded``), MAVSDK by the suffix
  (``MavlinkComponentMetadata::extract_and_cache_file``), so a plain file named ``.json`` is read
  as it is by all of them. 40 kB over a loopback or a Wi-Fi link is nothing.
* ``"version": 1`` in both files: QGroundControl refuses any other (``CompInfoParam::setJson``,
  ``CompInfoGeneral::setJson``) and PX4 writes 1, although the published parameter schema says
  "minimum 2".
* CRCs are PX4's (``generate_crc.py``, the FTP server's ``crc32part``): the reflected CRC-32
  polynomial 0xEDB88320 started at 0 with no final inversion, over the file's bytes as served.
  The clients use it as a cache key (QGroundControl ``_getFileCacheTag``, MAVSDK
  ``get_file_cache_tag``), so it must change whenever the file does: it is a hash of the bytes,
  and the bytes hold nothing that changes between runs (no time, no values).
* QGroundControl needs ``fileCrc`` on every metadata type or ignores it (``CompInfoGeneral``).
* Units in QGroundControl's vocabulary: ASCII (``m/s^2``, ``sqrt(Hz)``, ``uT``); ``rad`` and
  ``deg`` as they are (QGroundControl shows ``rad`` in degrees and converts back).
* ``shortDesc`` is the description's first sentence (at most 100 characters), ``longDesc`` the
  whole description when it says more.
"""

from __future__ import annotations

import decimal
import json
import math
import re
import zlib
from dataclasses import dataclass

from .. import __version__
from .. import params as P

GENERAL_PATH = "etc/extras/component_general.json"
PARAMETER_PATH = "etc/extras/parameters.json"
SCHEME = "mftp://"
GENERAL_URI = SCHEME + GENERAL_PATH
PARAMETER_URI = SCHEME + PARAMETER_PATH
COMP_METADATA_TYPE_PARAMETER = 1
SHORT_DESC_MAX = 100
CATEGORY = "Standard"  # PX4's category of every parameter that does not say otherwise


def crc32(data: bytes, crc: int = 0) -> int:
    """PX4's CRC-32 (``crc32part``; MAVLink's for component metadata): reflected polynomial
    0xEDB88320, started at ``crc`` (0 for a whole file), no final inversion. zlib computes the
    same polynomial with inversion on entry and exit, which the two XORs undo."""
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


_SQRT = re.compile(r"√(\w+)")


def gcs_unit(unit: str) -> str:
    """The table's unit in QGroundControl's (ASCII) vocabulary: ``m/s²`` → ``m/s^2``,
    ``rad/s/√Hz`` → ``rad/s/sqrt(Hz)``, ``µT`` → ``uT``, ``σ`` → ``SD`` (PX4's gates)."""
    out = _SQRT.sub(r"sqrt(\1)", unit)
    for a, b in (("²", "^2"), ("³", "^3"), ("µ", "u"), ("σ", "SD")):
        out = out.replace(a, b)
    return out


def short_description(text: str) -> str:
    """The first sentence (ending in '.' before a space or the end), without its full stop, cut
    at a word to at most SHORT_DESC_MAX characters."""
    m = re.match(r"(.+?)\.(?:\s|$)", text)
    first = m.group(1) if m else text.rstrip(".")
    if len(first) > SHORT_DESC_MAX:
        first = first[: SHORT_DESC_MAX - 1].rsplit(" ", 1)[0].rstrip(",;:") + "…"
    return first


def _places(x: float) -> int:
    """Decimal places that show ``x`` to 6 significant digits."""
    if not x or not math.isfinite(x):
        return 0
    exponent = decimal.Decimal(f"{abs(x):.6g}").normalize().as_tuple().exponent
    return max(0, -int(exponent))


def decimal_places(p: P.Param) -> int:
    """The table's ``decimals``, else 0 for an integer, and for a float enough for its range and
    default (at least 1, at most 7: the schema's default)."""
    if p.decimals >= 0:
        return p.decimals
    if p.type == "int":
        return 0
    return min(7, max(1, *(_places(v) for v in (p.min, p.max, p.default))))


def _number(p: P.Param, v):
    return int(v) if p.type == "int" else float(v)


def parameter_entry(p: P.Param) -> dict:
    """One parameter of the parameter metadata (parameter.schema.json's keys only)."""
    short = short_description(p.description)
    entry = {"name": p.name, "type": "Int32" if p.type == "int" else "Float", "shortDesc": short}
    if p.description.rstrip(".") != short:
        entry["longDesc"] = p.description
    if p.unit:
        entry["units"] = gcs_unit(p.unit)
    entry["default"] = _number(p, p.default)
    entry["min"] = _number(p, p.min)
    entry["max"] = _number(p, p.max)
    entry["decimalPlaces"] = decimal_places(p)
    if p.increment > 0 or p.type == "int":
        entry["increment"] = _number(p, p.increment if p.increment > 0 else 1)
    entry["rebootRequired"] = bool(p.reboot)
    entry["group"] = P.display_group(p)
    entry["category"] = CATEGORY
    if p.values:
        entry["values"] = [{"value": int(v), "description": meaning} for v, meaning in p.values]
    if p.bits:
        entry["bitmask"] = [{"index": int(i), "description": meaning} for i, meaning in p.bits]
    return entry


def _dump(obj) -> bytes:
    return json.dumps(obj, ensure_ascii=False, separators=(",", ":")).encode("utf-8")


def parameter_metadata(table=None) -> bytes:
    """The parameter metadata file of ``table`` (default: the vehicle's, plugins included)."""
    table = P.TABLE if table is None else table
    return _dump({"version": 1, "parameters": [parameter_entry(p) for p in table]})


def general_metadata(parameters: bytes) -> bytes:
    """The general metadata file: who we are, and where the parameter metadata is."""
    version = ".".join(__version__.split(".")[:3])
    return _dump(
        {
            "version": 1,
            "vendorName": "quadsim",
            "modelName": "quadsim simulated quadrotor",
            "firmwareVersion": version,
            "metadataTypes": [
                {"type": COMP_METADATA_TYPE_PARAMETER, "uri": PARAMETER_URI, "fileCrc": crc32(parameters)}
            ],
        }
    )


@dataclass(frozen=True)
class ComponentMetadata:
    """Both files, as served."""

    general: bytes
    parameters: bytes

    @property
    def general_crc(self) -> int:
        return crc32(self.general)

    @property
    def files(self) -> dict[str, bytes]:
        """The served tree: path (no leading '/') → content."""
        return {GENERAL_PATH: self.general, PARAMETER_PATH: self.parameters}


def build(table=None) -> ComponentMetadata:
    """The component metadata of ``table`` (default: the parameter table)."""
    parameters = parameter_metadata(table)
    return ComponentMetadata(general_metadata(parameters), parameters)
