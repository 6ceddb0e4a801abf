"""Desired paths p_d(chi) = (x_d, z_d) with x_d = chi, z positive down.

theta_d(chi) = arctan(-z_d'(chi) / x_d'(chi)) (Sec. II-B); u_d*(chi) = sqrt(x_d'^2 + z_d'^2).
"""

from __future__ import annotations

import math

from study.scenario import PathSpec

__all__ = ["Path"]


class Path:
    """The path of a scenario: point, slope, and their derivatives at chi."""

    def __init__(self, spec: PathSpec) -> None:
        self.spec = spec
        if spec.kind == "polynomial":
            c = spec.coefficients
            self._z = c
            self._dz = tuple(k * c[k] for k in range(1, len(c)))
            self._ddz = tuple(k * self._dz[k] for k in range(1, len(self._dz)))

    @staticmethod
    def _poly(c, x: float) -> float:
        acc = 0.0
        for coef in reversed(c):
            acc = acc * x + coef
        return acc

    def z(self, chi: float) -> float:
        s = self.spec
        if s.kind == "polynomial":
            return self._poly(self._z, chi)
        if s.kind == "line":
            return s.depth + s.slope * chi
        return s.depth + s.amplitude * math.sin(2.0 * math.pi * chi / s.wavelength)

    def dz(self, chi: float) -> float:
        s = self.spec
        if s.kind == "polynomial":
            return self._poly(self._dz, chi) if self._dz else 0.0
        if s.kind == "line":
            return s.slope
        k = 2.0 * math.pi / s.wavelength
        return s.amplitude * k * math.cos(k * chi)

    def ddz(self, chi: float) -> float:
        s = self.spec
        if s.kind == "polynomial":
            return self._poly(self._ddz, chi) if self._ddz else 0.0
        if s.kind == "line":
            return 0.0
        k = 2.0 * math.pi / s.wavelength
        return -s.amplitude * k * k * math.sin(k * chi)

    def point(self, chi: float) -> tuple[float, float]:
        return chi, self.z(chi)

    def theta_d(self, chi: float) -> float:
        """arctan(-z_d'/x_d') with x_d' = 1."""
        return math.atan(-self.dz(chi))

    def dtheta_d(self, chi: float) -> float:
        """d theta_d / d chi = -z_d'' / (1 + z_d'^2)."""
        dz = self.dz(chi)
        return -self.ddz(chi) / (1.0 + dz * dz)

    def u_d_star(self, chi: float) -> float:
        """sqrt(x_d'^2 + z_d'^2) of (6)."""
        dz = self.dz(chi)
        return math.sqrt(1.0 + dz * dz)
