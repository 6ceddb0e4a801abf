"""Desired paths p_d(chi) = (x_d, z_d) with x_d = chi, z positive down.

``theta_d(chi) = arctan(-z_d'(chi) / x_d'(chi))`` (Sec. II-B) and ``u_d*(chi) = sqrt(x_d'^2 +
z_d'^2)`` of (6). :func:`path_point` is the kernel both loops call; :class:`DesiredPath` wraps
it for Python callers and shows the path protocol a user's own path implements (any object with
``point(chi) -> PathPoint``).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol, runtime_checkable

import numba
import numpy as np

from study.model.scenario import PathSpec

__all__ = ["DesiredPath", "PathParams", "PathPoint", "PathProtocol", "path_params", "path_point"]

POLYNOMIAL, LINE, SINE = 0, 1, 2
_KINDS = {"polynomial": POLYNOMIAL, "line": LINE, "sine": SINE}


class PathParams(NamedTuple):
    """A path for the kernels: its kind and numbers."""

    kind: int
    coefficients: np.ndarray  # polynomial: z_d = sum c_k chi^k
    depth: float
    slope: float
    amplitude: float
    wavenumber: float  # 2 pi / wavelength


class PathPoint(NamedTuple):
    """The path at one chi: the point, its slope angle and their derivatives in chi."""

    x_d: float
    z_d: float
    theta_d: float  # arctan(-z_d' / x_d')
    dtheta_d: float  # d theta_d / d chi
    u_d_star: float  # sqrt(x_d'^2 + z_d'^2)


def path_params(spec: PathSpec) -> PathParams:
    """The kernel record of a scenario's path."""
    # a registered (Python) path is evaluated by its own object; the kernel record is unused
    return PathParams(
        _KINDS.get(spec.kind, POLYNOMIAL),
        np.asarray(spec.coefficients or (0.0,), dtype=float),
        spec.depth,
        spec.slope,
        spec.amplitude,
        2.0 * math.pi / spec.wavelength,
    )


@numba.njit(cache=True)
def path_point(p: PathParams, chi: float) -> PathPoint:
    """The path at chi (x_d = chi, so x_d' = 1).

    NumPy math and no call to another kernel, so ``path_point.py_func`` also evaluates on
    CasADi symbols (the MPC's path).
    """
    if p.kind == POLYNOMIAL:
        c = p.coefficients
        z = 0.0 * chi
        dz = 0.0 * chi
        ddz = 0.0 * chi
        for k in range(len(c) - 1, -1, -1):  # Horner for the value and both derivatives
            ddz = ddz * chi + 2.0 * dz
            dz = dz * chi + z
            z = z * chi + c[k]
    elif p.kind == LINE:
        z = p.depth + p.slope * chi
        dz = p.slope + 0.0 * chi
        ddz = 0.0 * chi
    else:
        k = p.wavenumber
        z = p.depth + p.amplitude * np.sin(k * chi)
        dz = p.amplitude * k * np.cos(k * chi)
        ddz = -p.amplitude * k * k * np.sin(k * chi)
    return PathPoint(chi, z, np.arctan(-dz), -ddz / (1.0 + dz * dz), np.sqrt(1.0 + dz * dz))


@runtime_checkable
class PathProtocol(Protocol):
    """What the loop needs of a path: ``point(chi) -> PathPoint``."""

    def point(self, chi: float) -> PathPoint: ...


class DesiredPath:
    """A scenario's path for Python callers (the same kernel as the loops).

    Examples
    --------
    >>> from study.model.scenario import load_scenario
    >>> p = DesiredPath(load_scenario("paper").path)
    >>> round(math.degrees(p.point(-10.0).theta_d), 2)  # arctan(-10/90 - 1/3)
    -23.96
    """

    def __init__(self, spec: PathSpec) -> None:
        self.spec = spec
        self.params = path_params(spec)

    def point(self, chi: float) -> PathPoint:
        return path_point(self.params, float(chi))
