"""The estimator's configuration array from parameter values (the EKF_* rows of the table)."""

from __future__ import annotations

import numpy as np

from ..geo import EXPECTED_FIELD_NED_UT
from .layout import CONFIG, EC_GRAVITY, EC_MAG_FIELD, EC_ORIGIN_ALT, N_ECONFIG, N_PARAM_SLOTS


def ekf_config(values, gravity: float = 9.81, origin_alt: float = 0.0) -> np.ndarray:
    """Pack ``values`` (a ParamStore or a dict holding every EKF_* parameter) for the kernels."""
    ec = np.zeros(N_ECONFIG)
    for slot in CONFIG.slots[:N_PARAM_SLOTS]:
        ec[slot.offset] = float(values[slot.name])
    ec[EC_GRAVITY] = float(gravity)
    n, e, d = EXPECTED_FIELD_NED_UT
    ec[EC_MAG_FIELD : EC_MAG_FIELD + 3] = (e, n, -d)  # local ENU
    ec[EC_ORIGIN_ALT] = float(origin_alt)
    return ec
