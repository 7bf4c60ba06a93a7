"""A block of IMU samples as arrays (replay's unit of work): what a list of ImuSample holds,
one numpy array per field, and the ImuSample of any one row when a caller needs the object."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from mavnav.drivers.samples import ImuSample

SUPPLY_V = 5.0      # HIGHRES_IMU has no supply voltage: the ADIS16407's nominal, as the decode has always set


@dataclass(frozen=True)
class ImuBlock:
    """N samples in time order.

    Attributes
    ----------
    t_us : (N,) int64, acquisition time, µs
    gyro_rad_s, accel_m_s2, mag_gauss : (N, 3) float64, FRD body rate rad/s, specific force m/s², field gauss
    pressure_pa, temperature_c : (N,) float64, Pa and °C
    saturated : (N,) bool, a gyro or accelerometer axis at full scale
    """

    t_us: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    mag_gauss: np.ndarray
    pressure_pa: np.ndarray
    temperature_c: np.ndarray
    saturated: np.ndarray

    def __len__(self) -> int:
        return len(self.t_us)

    def rows(self, index) -> ImuBlock:
        """The block of the rows ``index`` selects (a slice, a boolean mask or indices)."""
        return ImuBlock(self.t_us[index], self.gyro_rad_s[index], self.accel_m_s2[index], self.mag_gauss[index],
                        self.pressure_pa[index], self.temperature_c[index], self.saturated[index])

    @cached_property
    def _lists(self) -> tuple[list, ...]:
        """The fields as flat Python lists, converted once per block (a row's own conversion costs
        ~10× as much; nested lists would be one GC-tracked object per row)."""
        return (self.t_us.tolist(), self.gyro_rad_s.ravel().tolist(), self.accel_m_s2.ravel().tolist(),
                self.mag_gauss.ravel().tolist(), self.pressure_pa.tolist(), self.temperature_c.tolist(),
                self.saturated.tolist())

    def sample(self, i: int) -> ImuSample:
        """Row ``i`` as the ImuSample a one-by-one decode gives (Python ints and floats, same values)."""
        t, g, a, m, p, c, s = self._lists
        j = 3 * i
        return ImuSample(t[i], (g[j], g[j + 1], g[j + 2]), (a[j], a[j + 1], a[j + 2]), (m[j], m[j + 1], m[j + 2]),
                         p[i], c[i], SUPPLY_V, saturated=s[i])

    def samples(self) -> list[ImuSample]:
        """Every row as an ImuSample."""
        return [self.sample(i) for i in range(len(self))]
