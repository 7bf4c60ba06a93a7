"""Frames, units and signs used everywhere in mavnav, stated once.

Frames
------
- Navigation frame: local **NED** (x north, y east, z down), metres, origin at the first good GPS
  fix or at the configured origin. Geodetic ↔ NED is exact WGS-84 (pymap3d), not the thesis's
  small-displacement formula (2.5).
- Body frame: **FRD** (x forward, y right, z down), the ADIS16407's axes as mounted.
- ``c_bn`` rotates body vectors into NED: ``v_ned = c_bn @ v_frd``.

Attitude
--------
- Unit quaternion, **Hamilton** product, **scalar first**: ``q = [w, x, y, z]`` (the thesis's
  ``[q1 q2 q3 q4]``). ``q`` maps body to navigation: ``v_ned = q ⊗ v_frd ⊗ q*``.
- Euler angles are ZYX (yaw ψ, pitch θ, roll φ), radians, as (2.6).
- Gyro rates ``ω`` are body FRD, rad/s; propagation is ``q ← q ⊗ Δq(ω dt)``.

Accelerometer
-------------
The accelerometer measures **specific force** ``f = a − g`` in body FRD, m/s². At rest and level
it reads ``f ≈ [0, 0, −9.81]``. The velocity equation is therefore
``v̇_ned = c_bn f + [0, 0, +g]`` (SPEC.md §3 erratum: the thesis's (2.2) and (2.13) disagree on
the sign of gⁿ; this is the physically right one and a test at rest proves it).

Units
-----
SI inside (m, m/s, m/s², rad, rad/s, Pa, K, gauss for the magnetometer). Unit suffixes on names at
the boundaries (``range_cm``, ``lat_deg``, ``time_usec``, ``alt_m``). Times are integer
microseconds (``t_us``) from the injected clock (:mod:`mavnav.drivers.clock`); durations given to the
filter are float seconds (``dt_s``).
"""

STANDARD_GRAVITY_M_S2 = 9.80665
"""g0, used both for mg → m/s² and as the gravity magnitude in NED (ISA value)."""

GRAVITY_NED_M_S2 = (0.0, 0.0, STANDARD_GRAVITY_M_S2)
"""Gravity vector in NED: +g on the down axis."""
