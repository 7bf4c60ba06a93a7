"""Pure conversions between the estimator's quantities and MAVLink fields (all tested)."""

from __future__ import annotations

import math

import numpy as np

UPPER_TRIANGLE_DIAGONAL = (0, 6, 11, 15, 18, 20)   # where the variances sit in MAVLink's 21 elements
STATUSTEXT_MAX = 50
UINT32_SPAN = 1 << 32


_TRIU_ROWS, _TRIU_COLS = (tuple(a) for a in np.triu_indices(6))   # constant data, no work to speak of


def upper_triangle_21(cov: np.ndarray) -> list[float]:
    """Row-major upper triangle of a 6×6 covariance: MAVLink's 21-element covariance field."""
    return cov[_TRIU_ROWS, _TRIU_COLS].tolist()


def unknown_covariance() -> list[float]:
    """MAVLink's 'unknown': NaN in the first element."""
    return [math.nan] + [0.0] * 20


def rotate_covariance(cov3: np.ndarray, c_ab: np.ndarray) -> np.ndarray:
    """Covariance of ``c_ab @ v`` given that of ``v``: ``C Σ Cᵀ``."""
    return c_ab @ cov3 @ c_ab.T


def velocity_and_covariance_in_body(vel_ned: np.ndarray, vel_cov6: np.ndarray, c_bn: np.ndarray):
    """ODOMETRY wants velocity in the child frame (BODY_FRD): rotate it and its covariance block."""
    c_nb = c_bn.T
    cov = vel_cov6.copy()
    cov[0:3, 0:3] = rotate_covariance(vel_cov6[0:3, 0:3], c_nb)
    cov[0:3, 3:6] = c_nb @ vel_cov6[0:3, 3:6]
    cov[3:6, 0:3] = cov[0:3, 3:6].T
    return c_nb @ vel_ned, cov


def normalized_quaternion(q: np.ndarray) -> list[float]:
    """Unit quaternion ``[w, x, y, z]`` with w ≥ 0 (autopilots check the norm to ~1e-5)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    return [float(v) for v in q]


def time_boot_ms(t_us: int) -> int:
    """A µs clock reading as MAVLink's uint32 ``time_boot_ms``: wraps every 2³² ms (49.7 days).

    The message definitions say the field is "time since system boot" in a uint32, so like an
    autopilot's own millis() it rolls over to 0; receivers difference it modulo 2³².
    """
    return (int(t_us) // 1000) % UINT32_SPAN


def metres_to_cm(metres: float, lo: int = 0, hi: int = 65535) -> int:
    """Distance in whole cm for uint16 fields, clamped (non-finite: the top of the range)."""
    if not math.isfinite(metres):
        return hi
    return max(lo, min(hi, round(metres * 100.0)))


def variance_cm2(sigma_m: float) -> int:
    """DISTANCE_SENSOR covariance (uint8, cm²; 255 = unknown)."""
    if not math.isfinite(sigma_m) or sigma_m <= 0:
        return 255
    return max(0, min(254, round((sigma_m * 100.0) ** 2)))


def statustext_chunks(text: str) -> list[bytes]:
    """ASCII text as STATUSTEXT chunks of at most 50 bytes (MAVLink 2 ``id``/``chunk_seq``).

    The receiver knows a text has ended at a chunk shorter than 50 bytes, so a text whose length
    is a multiple of 50 gets an empty last chunk (sent as NULs).
    """
    data = text.encode("ascii", "replace")
    chunks = [data[i:i + STATUSTEXT_MAX] for i in range(0, len(data), STATUSTEXT_MAX)] or [b""]
    if len(chunks) > 1 and len(chunks[-1]) == STATUSTEXT_MAX:
        chunks.append(b"")
    return chunks


def param_id(name: str) -> bytes:
    """A parameter name as MAVLink bytes (≤ 16, NUL padded by the packer)."""
    data = name.encode("ascii")
    if len(data) > 16:
        raise ValueError(f"parameter name {name!r} longer than 16 characters")
    return data


def param_name(raw) -> str:
    """A received param_id (bytes or str, NUL padded) as a name."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]
