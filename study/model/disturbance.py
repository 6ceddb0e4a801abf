"""External disturbances: seeded, band-limited Gauss-Markov processes plus sudden changes.

Per channel a first-order Gauss-Markov process ``b1' = -b1/T + sqrt(2/T) xi`` (T the correlation
time, xi white noise) drives a second first-order stage ``b2' = (b1 - b2)/T_b``; b2, scaled so
that its stationary standard deviation is sigma, is the disturbance. The second stage makes the
force differentiable (a real sea does not push with a white-noise rate), so the disturbance
rate of Theorem 1 (sigma*) is a property of the process, not of the sampling period. With
``band = 0`` the process is the plain first-order one. The two-state linear system is sampled
exactly (zero-order hold of nothing: the exact transition and the exact covariance of the noise
over one period, Van Loan's method), from its stationary distribution, so the statistics are the
same for any dt.

The sudden changes (the paper's, during 20-30 s) are ``(step_u, step_w, step_q)`` times the
envelope :func:`sudden_change_envelope`: zero outside ``[step_start, step_end)``, one inside,
entered and left by a raised cosine of ``step_ramp`` seconds inside the window,
``(1 - cos(pi s / step_ramp)) / 2`` at ``s`` seconds into the onset (and as far before the end
in the offset). The envelope is C1 (its rate, at most ``pi / (2 step_ramp)``, is zero at both
ends of each ramp), so the disturbance's rate is bounded as Assumption 2 asks and sigma* of
Theorem 1 is a property of the disturbance, not of the sampling period. ``step_ramp = 0`` is
the hard step of the earlier versions, sample for sample. The envelope is evaluated in closed
form at every sample instant ``k dt`` and held over the period, like the random part.
"""

from __future__ import annotations

import functools

import numba
import numpy as np
from scipy.linalg import cholesky, expm, solve_continuous_lyapunov

from study.model.scenario import Disturbance

__all__ = ["disturbance_sequence", "shaping_filter", "sudden_change_envelope"]


@functools.lru_cache(maxsize=256)
def shaping_filter(
    T: float, band: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``(Ad, Ld, L0, gain)``: exact transition, noise factor, stationary factor, output scale.

    The state is (b1, b2); the output is ``gain * b2``, whose stationary variance is 1. Cached
    (its matrix exponentials were most of a short run's set-up); the arrays are read-only.
    """
    if band <= 0.0:
        A = np.array([[-1.0 / T]])
        G = np.array([[np.sqrt(2.0 / T)]])
    else:
        A = np.array([[-1.0 / T, 0.0], [1.0 / band, -1.0 / band]])
        G = np.array([[np.sqrt(2.0 / T)], [0.0]])
    n = A.shape[0]
    Q = G @ G.T
    M = np.zeros((2 * n, 2 * n))  # Van Loan: exp([[-A, Q], [0, A']] dt)
    M[:n, :n], M[:n, n:], M[n:, n:] = -A * dt, Q * dt, A.T * dt
    E = expm(M)
    Ad = E[n:, n:].T
    Qd = Ad @ E[:n, n:]
    P = solve_continuous_lyapunov(A, -Q)
    jitter = 1e-300  # Qd is positive definite; this only guards a rounded zero
    Ld = cholesky(0.5 * (Qd + Qd.T) + jitter * np.eye(n), lower=True)
    L0 = cholesky(0.5 * (P + P.T), lower=True)
    for a in (Ad, Ld, L0):
        a.flags.writeable = False
    return Ad, Ld, L0, float(1.0 / np.sqrt(P[-1, -1]))


@numba.njit(cache=True)
def _propagate(
    Ad: np.ndarray, Ld: np.ndarray, x0: np.ndarray, normals: np.ndarray, gain: float
) -> np.ndarray:
    n = normals.shape[0]
    k = Ad.shape[0]
    out = np.empty(n)
    x = x0.copy()
    y = np.empty(k)
    for i in range(n):
        out[i] = gain * x[k - 1]
        for r in range(k):  # x <- Ad x + Ld n_i, written out (k is 1 or 2)
            acc = 0.0
            for c in range(k):
                acc += Ad[r, c] * x[c] + Ld[r, c] * normals[i, c]
            y[r] = acc
        x[:] = y
    return out


def sudden_change_envelope(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """The sudden changes' shape at the instants ``t``: 0 outside ``[start, end)``, 1 inside.

    With ``ramp > 0`` (and ``2 ramp < end - start``) the onset over ``[start, start + ramp)`` is
    ``(1 - cos(pi (t - start) / ramp)) / 2`` and the offset over ``[end - ramp, end)`` is
    ``(1 - cos(pi (end - t) / ramp)) / 2``; ``ramp = 0`` is the indicator of ``[start, end)``.
    """
    t = np.asarray(t, dtype=float)
    inside = (t >= start) & (t < end)
    if ramp <= 0.0:
        return inside.astype(float)
    # the distance into the window from its nearer edge, capped at the ramp: the plateau is 1
    s = np.clip(np.minimum(t - start, end - t), 0.0, ramp)
    return np.where(inside, 0.5 * (1.0 - np.cos(np.pi * s / ramp)), 0.0)


def disturbance_sequence(d: Disturbance, n_steps: int, dt: float) -> np.ndarray:
    """(n_steps, 3) array of (tau_du, tau_dw, tau_dq), held over each control period.

    Deterministic for a given seed; each channel draws from its own stream, so setting one
    channel's sigma to zero leaves the others' realisations unchanged.
    """
    streams = np.random.SeedSequence(d.seed).spawn(3)
    out = np.zeros((n_steps, 3))
    for j, ((T, s), seq) in enumerate(
        zip(
            ((d.tau_u, d.sigma_u), (d.tau_w, d.sigma_w), (d.tau_q, d.sigma_q)), streams, strict=True
        )
    ):
        if s == 0.0:
            continue
        rng = np.random.default_rng(seq)
        Ad, Ld, L0, gain = shaping_filter(T, d.band, dt)
        k = Ad.shape[0]
        x0 = L0 @ rng.standard_normal(k)  # start in the stationary distribution
        normals = rng.standard_normal((n_steps, k))
        out[:, j] = s * _propagate(Ad, Ld, x0, normals, gain)
    t = np.arange(n_steps) * dt
    env = sudden_change_envelope(t, d.step_start, d.step_end, d.step_ramp)
    out += env[:, None] * np.array([d.step_u, d.step_w, d.step_q])  # 1.0 x step: exact
    return out
