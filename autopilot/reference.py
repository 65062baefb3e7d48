"""Layout of the reference vector every controller takes (paper frame: inertial, z up).

``[px, py, pz, vx, vy, vz, ax, ay, az, yaw, yaw_rate]`` in m, m/s, m/s², rad, rad/s.
"""

PX, PY, PZ, RVX, RVY, RVZ, AX, AY, AZ, YAW, YAW_RATE = range(11)
N_REF = 11
