"""Layout of the 12-element plant state (paper frame: inertial, z up; ZYX Euler angles).

``[x, y, z, vx, vy, vz, phi, theta, psi, p, q, r]``: position (m) and velocity (m/s)
in the inertial frame, roll/pitch/yaw (rad), body rates (rad/s). This is the order
of the paper's LQR weight Q = diag(5, 5, 1, 5, 5, 15, ...), whose Q66 is the z velocity.
"""

X, Y, Z, VX, VY, VZ, PHI, THETA, PSI, P, Q, R = range(12)
N_STATE = 12
POS = slice(0, 3)
VEL = slice(3, 6)
ATT = slice(6, 9)
RATES = slice(9, 12)
NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
# The body rates under names that do not collide with P, Q, R matrices in the laws' modules.
P_RATE, Q_RATE, R_RATE = P, Q, R
