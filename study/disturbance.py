"""External disturbances: seeded first-order Gauss-Markov processes plus sudden changes.

Per channel, ``db/dt = -b/T + sqrt(2 s^2 / T) xi`` with white noise xi. It is sampled exactly at
the control period, ``b[k+1] = a b[k] + s sqrt(1 - a^2) n[k]`` with ``a = exp(-dt/T)``, so the
stationary standard deviation is s for any dt. A constant step is added in
``[step_start, step_end)`` (the paper's sudden changes during 20-30 s).
"""

from __future__ import annotations

import numpy as np

from study.scenario import Disturbance

__all__ = ["disturbance_sequence"]


def disturbance_sequence(d: Disturbance, n_steps: int, dt: float) -> np.ndarray:
    """(n_steps, 3) array of (tau_du, tau_dw, tau_dq), held over each control period."""
    rng = np.random.default_rng(d.seed)
    out = np.zeros((n_steps, 3))
    for j, (T, s) in enumerate(((d.tau_u, d.sigma_u), (d.tau_w, d.sigma_w), (d.tau_q, d.sigma_q))):
        if s == 0.0:
            continue
        a = np.exp(-dt / T)
        noise = rng.standard_normal(n_steps) * s * np.sqrt(1.0 - a * a)
        b = rng.standard_normal() * s  # start in the stationary distribution
        for k in range(n_steps):
            out[k, j] = b
            b = a * b + noise[k]
    t = np.arange(n_steps) * dt
    window = (t >= d.step_start) & (t < d.step_end)
    out[window] += (d.step_u, d.step_w, d.step_q)
    return out
