"""
Kinematic controller of point h, Eqs. 4-8.

References
----------
Rossomando, Soria, Carelli (2013), Eqs. 4-8; gains kx = ky = 0.7 from Sect. 5.

"""

from __future__ import annotations

from dataclasses import dataclass
import math

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.filters import all_finite

__all__ = ['KinematicController']


@dataclass(frozen=True)
class KinematicController:
    """
    ``x_ref = H^-1 (dh_d/dt + L(h~))`` (Eqs. 4-6) with saturating gains L of tanh form.

    ``kx, ky`` (1/s) are the small-error gains, ``lx, ly`` (m/s) bound the corrective velocity
    (the paper gives no values for them: 0.3 m/s is this package's default). Under perfect
    velocity tracking the error obeys ``dh~/dt = -L(h~)`` (Eq. 8).
    """

    a: float = 0.2
    kx: float = 0.7
    ky: float = 0.7
    lx: float = 0.3
    ly: float = 0.3

    def __post_init__(self) -> None:
        """Every gain and the offset a must be a positive finite number."""
        for name in ('a', 'kx', 'ky', 'lx', 'ly'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f'kinematic controller {name} must be > 0, got {value!r}')

    def compute(self, x: float, y: float, psi: float, xd: float, yd: float,
                vxd: float, vyd: float) -> tuple[float, float, float, float]:
        """
        Return ``(u_ref, omega_ref, h~x, h~y)`` for axle pose ``(x, y, psi)``.

        ``(xd, yd)`` is the desired position of point h and ``(vxd, vyd)`` its velocity, both
        in the odom frame. Raises :class:`SampleError` for a non-finite input or a result that
        is not finite (a finite input so huge that the arithmetic overflows).
        """
        if not all_finite(x, y, psi, xd, yd, vxd, vyd):
            raise SampleError(f'kinematic controller: non-finite input rejected: pose '
                              f'({x}, {y}, {psi}), reference ({xd}, {yd}), velocity '
                              f'({vxd}, {vyd})')
        c, s = math.cos(psi), math.sin(psi)
        hx_err = xd - (x + self.a * c)
        hy_err = yd - (y + self.a * s)
        vx = vxd + self.lx * math.tanh(self.kx / self.lx * hx_err)
        vy = vyd + self.ly * math.tanh(self.ky / self.ly * hy_err)
        u_ref = c * vx + s * vy
        omega_ref = (-s * vx + c * vy) / self.a
        if not all_finite(u_ref, omega_ref, hx_err, hy_err):
            raise SampleError(f'kinematic controller: pose ({x}, {y}, {psi}) and reference '
                              f'({xd}, {yd}), velocity ({vxd}, {vyd}) give a non-finite '
                              'result: rejected')
        return u_ref, omega_ref, hx_err, hy_err
