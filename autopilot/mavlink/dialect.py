"""The MAVLink dialect the vehicle speaks: pymavlink's ``development`` (common plus the
standard-modes messages), MAVLink 2. PROTOCOL_VERSION (id 300), COMPONENT_INFORMATION (395)
and COMPONENT_METADATA (397) are not in pymavlink 2.4's XML; they are declared here from their
published definitions (MAVLink's common.xml: fields, wire order, CRC extra 217, 0 and 182, the
last two as pymavlink's generator computes them) so pymavlink can pack and decode them."""

from __future__ import annotations

import os
import struct

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import development as mavlink  # noqa: E402

MAVLINK_MSG_ID_PROTOCOL_VERSION = 300


class MAVLink_protocol_version_message(mavlink.MAVLink_message):
    """PROTOCOL_VERSION: version, min_version, max_version, spec_version_hash[8], library_version_hash[8]."""

    id = MAVLINK_MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version, min_version, max_version, spec_version_hash, library_version_hash):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.version = version
        self.min_version = min_version
        self.max_version = max_version
        self.spec_version_hash = spec_version_hash
        self.library_version_hash = library_version_hash

    def pack(self, mav, force_mavlink1=False):
        return self._pack(
            mav,
            self.crc_extra,
            self.unpacker.pack(
                self.version, self.min_version, self.max_version, *self.spec_version_hash, *self.library_version_hash
            ),
            force_mavlink1=force_mavlink1,
        )


mavlink.mavlink_map.setdefault(MAVLINK_MSG_ID_PROTOCOL_VERSION, MAVLink_protocol_version_message)


MAVLINK_MSG_ID_COMPONENT_INFORMATION = 395
MAVLINK_MSG_ID_COMPONENT_METADATA = 397
COMP_METADATA_TYPE_GENERAL, COMP_METADATA_TYPE_PARAMETER = 0, 1


def _text(raw) -> tuple[bytes, str]:
    """A char[] field: the bytes packed and the text shown (up to the first NUL)."""
    data = raw.encode("utf-8") if isinstance(raw, str) else bytes(raw)
    return data, data.split(b"\x00", 1)[0].decode("ascii", errors="replace")


class MAVLink_component_information_message(mavlink.MAVLink_message):
    """COMPONENT_INFORMATION (deprecated since 2022-04 for COMPONENT_METADATA, still asked for by
    QGroundControl when COMPONENT_METADATA is refused): time_boot_ms, general_metadata_file_crc,
    general_metadata_uri[100], peripherals_metadata_file_crc, peripherals_metadata_uri[100]."""

    id = MAVLINK_MSG_ID_COMPONENT_INFORMATION
    msgname = "COMPONENT_INFORMATION"
    fieldnames = [
        "time_boot_ms",
        "general_metadata_file_crc",
        "general_metadata_uri",
        "peripherals_metadata_file_crc",
        "peripherals_metadata_uri",
    ]
    ordered_fieldnames = [
        "time_boot_ms",
        "general_metadata_file_crc",
        "peripherals_metadata_file_crc",
        "general_metadata_uri",
        "peripherals_metadata_uri",
    ]
    fieldtypes = ["uint32_t", "uint32_t", "char", "uint32_t", "char"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {"time_boot_ms": "ms"}
    native_format = bytearray(b"<IIIcc")
    orders = [0, 1, 3, 2, 4]
    lengths = [1, 1, 1, 1, 1]
    array_lengths = [0, 0, 0, 100, 100]
    crc_extra = 0
    unpacker = struct.Struct("<III100s100s")
    instance_field = None
    instance_offset = -1

    def __init__(
        self,
        time_boot_ms,
        general_metadata_file_crc,
        general_metadata_uri,
        peripherals_metadata_file_crc=0,
        peripherals_metadata_uri=b"",
    ):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.time_boot_ms = time_boot_ms
        self.general_metadata_file_crc = general_metadata_file_crc
        self._general_raw, self.general_metadata_uri = _text(general_metadata_uri)
        self.peripherals_metadata_file_crc = peripherals_metadata_file_crc
        self._peripherals_raw, self.peripherals_metadata_uri = _text(peripherals_metadata_uri)

    def pack(self, mav, force_mavlink1=False):
        return self._pack(
            mav,
            self.crc_extra,
            self.unpacker.pack(
                self.time_boot_ms,
                self.general_metadata_file_crc,
                self.peripherals_metadata_file_crc,
                self._general_raw,
                self._peripherals_raw,
            ),
            force_mavlink1=force_mavlink1,
        )


class MAVLink_component_metadata_message(mavlink.MAVLink_message):
    """COMPONENT_METADATA: time_boot_ms, file_crc (of the general metadata file), uri[100] (its
    MAVLink FTP URI)."""

    id = MAVLINK_MSG_ID_COMPONENT_METADATA
    msgname = "COMPONENT_METADATA"
    fieldnames = ["time_boot_ms", "file_crc", "uri"]
    ordered_fieldnames = ["time_boot_ms", "file_crc", "uri"]
    fieldtypes = ["uint32_t", "uint32_t", "char"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {"time_boot_ms": "ms"}
    native_format = bytearray(b"<IIc")
    orders = [0, 1, 2]
    lengths = [1, 1, 1]
    array_lengths = [0, 0, 100]
    crc_extra = 182
    unpacker = struct.Struct("<II100s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms, file_crc, uri):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.time_boot_ms = time_boot_ms
        self.file_crc = file_crc
        self._uri_raw, self.uri = _text(uri)

    def pack(self, mav, force_mavlink1=False):
        return self._pack(
            mav, self.crc_extra, self.unpacker.pack(self.time_boot_ms, self.file_crc, self._uri_raw), force_mavlink1
        )


mavlink.mavlink_map.setdefault(MAVLINK_MSG_ID_COMPONENT_INFORMATION, MAVLink_component_information_message)
mavlink.mavlink_map.setdefault(MAVLINK_MSG_ID_COMPONENT_METADATA, MAVLink_component_metadata_message)

MAVLINK_MSG_ID_ESC_STATUS = 291


class MAVLink_esc_status_message(mavlink.MAVLink_message):
    """ESC_STATUS (common.xml; not in this pymavlink's XML): index, time_usec, rpm[4], voltage[4],
    current[4]. Wire order and CRC extra (10) as pymavlink's generator makes them from common.xml."""

    id = MAVLINK_MSG_ID_ESC_STATUS
    msgname = "ESC_STATUS"
    fieldnames = ["index", "time_usec", "rpm", "voltage", "current"]
    ordered_fieldnames = ["time_usec", "rpm", "voltage", "current", "index"]
    fieldtypes = ["uint8_t", "uint64_t", "int32_t", "float", "float"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name = {"time_usec": "us", "rpm": "rpm", "voltage": "V", "current": "A"}
    native_format = bytearray(b"<BQifff")
    orders = [4, 0, 1, 2, 3]
    lengths = [1, 4, 4, 4, 1]
    array_lengths = [0, 4, 4, 4, 0]
    crc_extra = 10
    unpacker = struct.Struct("<Q4i4f4fB")
    instance_field = "index"
    instance_offset = 56

    def __init__(self, index, time_usec, rpm, voltage, current):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.index = index
        self.time_usec = time_usec
        self.rpm = rpm
        self.voltage = voltage
        self.current = current

    def pack(self, mav, force_mavlink1=False):
        return self._pack(
            mav,
            self.crc_extra,
            self.unpacker.pack(self.time_usec, *self.rpm, *self.voltage, *self.current, self.index),
            force_mavlink1=force_mavlink1,
        )


mavlink.mavlink_map.setdefault(MAVLINK_MSG_ID_ESC_STATUS, MAVLink_esc_status_message)
