"""hil_ecu: a hardware-in-the-loop ECU emulator for series-hybrid powertrain design.

Units: SI inside the plant (m, s, kg, N, W, rad/s) unless a name says otherwise
(``speed_kmh``, ``power_kw``, ``torque_nm``, ``engine_rpm``).
"""

__version__ = "0.1.0"
