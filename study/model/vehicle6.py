"""A 6-DOF model of REMUS 100: Fossen's matrix equations with Prestero's data.

Self-contained: the vertical-plane study (:mod:`study.model.vehicle`, :mod:`study.model.kinematics`
and the loop of :mod:`study.sim`) neither imports nor calls it. The equations, in Fossen's
vector notation (T. I. Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*,
2nd ed., Wiley 2021), numbered S1-S7 here (not the paper's numbers)::

    eta_dot = J(eta) nu,   J = diag(R_zyx(phi, theta, psi), T_Theta(phi, theta))       # S1
    M nu_dot + C_RB(nu) nu + C_A(nu) nu + D(nu) nu + g(eta) = tau                      # S2
    M = M_RB + M_A                                                                     # S3
    C_RB(nu) = [[m S(w), -m S(w) S(r_G)], [m S(r_G) S(w), -S(I_o w)]]                  # S4
    -C_A(nu) nu = [a1 x w, a1 x v1 + a2 x w],  (a1, a2) = M_A nu                       # S5
    -D(nu) nu: Prestero's quadratic cross-flow drag, body and fin lift (see damping)   # S6
    g(eta): weight W at r_G and buoyancy B at r_B (see restoring)                      # S7

with eta = (x, y, z, phi, theta, psi) (NED position, zyx Euler angles), nu = (u, v, w, p, q, r)
(body frame, origin CO at the centre of buoyancy), v1 = (u, v, w), w = (p, q, r) and S the
skew-symmetric cross-product matrix. S1: Fossen (2021, Ch. 2), MSS ``Rzyx.m``, ``Tzyx.m``. S4:
Fossen's linear-velocity-independent parametrisation of the rigid-body Coriolis-centripetal
matrix (Fossen 2021, Ch. 3); S5: the added-mass Coriolis-centripetal matrix of Fossen (2021,
Theorem 3.2, the form of MSS ``m2c.m``), expanded by hand below. Both are skew-symmetric, so
with D = g = tau = 0 the kinetic energy 1/2 nu^T M nu is a constant of the motion.

The coefficients are those of T. Prestero, *Verification of a six-degree of freedom simulation
model for the REMUS autonomous underwater vehicle*, MS thesis, MIT/WHOI (2001). The table
numbers below are those of a public transcription of his Appendices A-C (his simulation code
with the tables as comments), not re-read against the thesis; the values agree with the combined
coefficients the vertical-plane scenario quotes (``study/scenarios/paper.toml``). Prestero lumps
the added-mass cross terms (his Tables C.6 and C.8: ``X_wq``, ``Z_uq,a``, the Munk moment
``M_uw,a``, ...) into his force equations; here they come from C_A of S5 instead, computed from
his added masses (Table C.5), and only the non-added-mass remainder (body and fin lift, Tables
C.4 and C.10) is in D. Fossen's formula reproduces his cross terms to their three printed digits
except ``M_rp`` and ``N_pq``: ``K_pdot - N_rdot = 4.81`` against his 4.86 kg m^2
(``tests/test_vehicle6.py`` checks each).

Fossen's own REMUS 100 (MSS ``remus100.m``, PythonVehicleSimulator ``remus100.py``) uses none
of Prestero's hydrodynamic derivatives: a spheroid's rigid-body and Imlay's added mass, linear
damping from time constants, Hoerner cross-flow drag and a lift/drag law, m = 31.9 kg, and it
zeroes some C_A terms (the Munk moments) to keep that model stable. We keep Prestero's full
derivative set, so the vertical-plane restriction maps onto the study's coefficients, which are
Prestero's; from Fossen we take the equations (S1-S5, S7), the sign conventions, and the
actuator limits where Prestero's code gives none usable (see :class:`Remus6Params`).

With these coefficients the open-loop vehicle is unstable at Prestero's 1.5 m/s trim: the
linearised heave-pitch dynamics have eigenvalues 0.46 +- 0.16i (the Munk moment against the fin
lift and z_G W), and a fin step ends in a pitch limit cycle bounded by the quadratic damping.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from study.model.scenario import Vehicle

__all__ = [
    "FinCommand",
    "Remus6",
    "Remus6Params",
    "actuator_forces",
    "added_mass",
    "coriolis_added_mass",
    "coriolis_rigid_body",
    "damping",
    "dynamics6",
    "euler_rate_matrix",
    "kinematics6",
    "mass_matrix",
    "paper_inputs",
    "planar_compatible",
    "restoring",
    "rigid_body_mass",
    "rk4_step6",
    "rotation_zyx",
    "vertical_plane_vehicle",
]

G = 9.81  # m/s^2, Prestero's gravity (W = m g)


@dataclass(frozen=True)
class Remus6Params:
    """REMUS 100's 6-DOF parameters, SI units; defaults from Prestero (2001) unless noted.

    Added masses follow the SNAME sign convention (negative on the diagonal); M_A is built
    from them with a minus sign. Quadratic terms multiply ``x abs(x)``.
    """

    # --- mass properties (Prestero App. A) ---
    m: float = 30.48  # kg, W / g with W = 299 N (Prestero's measured weight; code: 30.4791)
    W: float = 299.0  # N, weight (Prestero App. A)
    # N, buoyancy. Prestero measured B > W (transcriptions give 306-310 N); the default is
    # neutral buoyancy, as the study's vertical-plane scenarios (W_minus_B = 0)
    B: float = 299.0
    x_G: float = 0.0  # m, CG w.r.t. CO (= CB), Table A.4
    y_G: float = 0.0  # m, Table A.4
    z_G: float = 0.0196  # m, Table A.4 (REMUS's own trim; the paper scenario uses 5 mm)
    x_B: float = (
        0.0  # m, CB w.r.t. CO: the origin is the CB (Table A.3 places it 0.611 m aft of the nose)
    )
    y_B: float = 0.0  # m
    z_B: float = 0.0  # m
    I_xx: float = 0.177  # kg m^2, about the CO (= CB), App. A
    I_yy: float = 3.45  # kg m^2, App. A
    I_zz: float = 3.45  # kg m^2, App. A
    # --- added mass, Table C.5 ---
    X_udot: float = -0.930  # kg
    Y_vdot: float = -35.5  # kg
    Y_rdot: float = 1.93  # kg m/rad
    Z_wdot: float = -35.5  # kg
    Z_qdot: float = -1.93  # kg m/rad
    K_pdot: float = -0.0704  # kg m^2/rad
    M_wdot: float = -1.93  # kg m
    M_qdot: float = -4.88  # kg m^2/rad
    N_vdot: float = 1.93  # kg m
    N_rdot: float = -4.88  # kg m^2/rad
    # --- axial drag (Prestero Sec. 4 / Table B.1) and cross-flow drag, Table C.2 ---
    X_uu: float = -1.62  # kg/m
    Y_vv: float = -1310.0  # kg/m
    Y_rr: float = 0.632  # kg m/rad^2
    Z_ww: float = -131.0  # kg/m
    Z_qq: float = -0.632  # kg m/rad^2
    M_ww: float = 3.18  # kg
    # kg m^2/rad^2. Prestero's table value; the study's paper scenario uses -9.4 (a strip-theory
    # estimate, see study/scenarios/paper.toml) and runs -188 as "pitch-damping-188"
    M_qq: float = -188.0
    N_vv: float = -3.18  # kg
    N_rr: float = -94.0  # kg m^2/rad^2
    K_pp: float = -0.130  # kg m^2/rad^2, rolling resistance, Table C.3
    # --- lift, the part of Prestero's combined terms that is not added mass ---
    Y_uv: float = -28.6  # kg/m, body and fin lift (Table B.1 combined; Table C.4 with C.10)
    Z_uw: float = -28.6  # kg/m, body and fin lift (Table B.1)
    M_uw_lift: float = -10.62  # kg, body lift moment -4.47 (Table C.4) + fin -6.15 (Table C.10)
    N_uv_lift: float = 10.62  # kg, +4.47 (Table C.4) + 6.15 (Table C.10)
    Y_ur_fin: float = 6.15  # kg/rad, fin lift, Table C.10
    Z_uq_fin: float = -6.15  # kg/rad, Table C.10
    M_uq_fin: float = -3.93  # kg m/rad, Table C.10
    N_ur_fin: float = -3.93  # kg m/rad, Table C.10
    # --- control fins, Table C.10: force = coefficient u^2 delta ---
    Y_uudr: float = 9.64  # kg/(m rad), rudder sway force
    N_uudr: float = -6.15  # kg/rad, rudder yaw moment (positive rudder: nose to port, r < 0)
    Z_uuds: float = -9.64  # kg/(m rad), stern-plane heave force
    M_uuds: float = -6.15  # kg/rad, stern-plane pitch moment (positive: nose down)
    # --- propeller, Table C.9 (Prestero's constant thrust and torque at 1500 rpm, 1.5 m/s) ---
    X_prop: float = 3.86  # N
    K_prop: float = -0.543  # N m; the fin variant scales it with the thrust (both go as n^2)
    # --- actuator limits (not Prestero's: his code's limits are unusable in the copies) ---
    # rad, fin deflection limit: MSS remus100.m (2025) delta_max = 20 deg; PythonVehicleSimulator
    # uses 15 deg, public copies of Prestero's code 30 (no unit, compared with radians) or 45
    delta_max: float = float(np.deg2rad(20.0))
    # N, thrust limit: the thrust that balances Prestero's axial drag at REMUS 100's top speed
    # 2.5 m/s (Fossen's remus100 docstring): -X_uu * 2.5^2
    thrust_max: float = 1.62 * 2.5**2
    thrust_min: float = 0.0  # N, Prestero's propeller model has no reverse thrust

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if not np.isfinite(getattr(self, f.name)):
                raise ValueError(
                    f"Remus6Params.{f.name} must be finite, got {getattr(self, f.name)}"
                )
        for name in ("m", "W", "B", "I_xx", "I_yy", "I_zz", "delta_max"):
            if getattr(self, name) <= 0:
                raise ValueError(f"Remus6Params.{name} must be positive, got {getattr(self, name)}")
        if self.X_prop == 0:
            raise ValueError("Remus6Params.X_prop must be nonzero (it scales the propeller torque)")
        if self.thrust_min > self.thrust_max:
            raise ValueError(
                f"Remus6Params.thrust_min {self.thrust_min} exceeds thrust_max {self.thrust_max}"
            )
        if self.Y_rdot != self.N_vdot or self.Z_qdot != self.M_wdot:
            raise ValueError(
                "Remus6Params: M_A must be symmetric (Y_rdot = N_vdot, Z_qdot = M_wdot)"
            )


@dataclass(frozen=True)
class FinCommand:
    """The actuated variant's inputs: rudder, stern planes (rad) and propeller thrust (N)."""

    delta_r: float
    delta_s: float
    thrust: float


def _skew(a: np.ndarray) -> np.ndarray:
    """S(a), with S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_zyx, body to NED (S1; Fossen 2021 Ch. 2, MSS ``Rzyx.m``)."""
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
    )
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """T_Theta: (p, q, r) to the Euler-angle rates (S1; MSS ``Tzyx.m``), singular at +-90 deg."""
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return np.array([[1.0, sf * st / ct, cf * st / ct], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def kinematics6(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """eta_dot = J(eta) nu (S1)."""
    out = np.empty(6)
    out[:3] = rotation_zyx(eta[3], eta[4], eta[5]) @ nu[:3]
    out[3:] = euler_rate_matrix(eta[3], eta[4]) @ nu[3:]
    return out


def rigid_body_mass(p: Remus6Params) -> np.ndarray:
    """M_RB about the CO: ``[[m I, -m S(r_G)], [m S(r_G), I_o]]``, I_o about the CO (S3)."""
    s = _skew(np.array([p.x_G, p.y_G, p.z_G]))
    out = np.zeros((6, 6))
    out[:3, :3] = p.m * np.eye(3)
    out[:3, 3:] = -p.m * s
    out[3:, :3] = p.m * s
    out[3:, 3:] = np.diag([p.I_xx, p.I_yy, p.I_zz])
    return out


def added_mass(p: Remus6Params) -> np.ndarray:
    """M_A from Prestero's added masses (S3), symmetric since Y_rdot = N_vdot, Z_qdot = M_wdot."""
    out = -np.diag([p.X_udot, p.Y_vdot, p.Z_wdot, p.K_pdot, p.M_qdot, p.N_rdot])
    out[1, 5], out[5, 1] = -p.Y_rdot, -p.N_vdot
    out[2, 4], out[4, 2] = -p.Z_qdot, -p.M_wdot
    return out


def mass_matrix(p: Remus6Params) -> np.ndarray:
    """M = M_RB + M_A (S3)."""
    return rigid_body_mass(p) + added_mass(p)


def coriolis_rigid_body(p: Remus6Params, nu: np.ndarray) -> np.ndarray:
    """C_RB(nu), linear-velocity-independent form (S4), skew-symmetric."""
    w = nu[3:]
    sw = _skew(w)
    sg = _skew(np.array([p.x_G, p.y_G, p.z_G]))
    io = np.array([p.I_xx * w[0], p.I_yy * w[1], p.I_zz * w[2]])
    out = np.zeros((6, 6))
    out[:3, :3] = p.m * sw
    out[:3, 3:] = -p.m * sw @ sg
    out[3:, :3] = p.m * sg @ sw
    out[3:, 3:] = -_skew(io)
    return out


def coriolis_added_mass(p: Remus6Params, nu: np.ndarray) -> np.ndarray:
    """C_A(nu) (S5), written out from M_A nu = (a1, a2): ``[[0, -S(a1)], [-S(a1), -S(a2)]]``."""
    u, v, w, pp, q, r = nu
    a1 = np.array([-p.X_udot * u, -p.Y_vdot * v - p.Y_rdot * r, -p.Z_wdot * w - p.Z_qdot * q])
    a2 = np.array([-p.K_pdot * pp, -p.M_wdot * w - p.M_qdot * q, -p.N_vdot * v - p.N_rdot * r])
    out = np.zeros((6, 6))
    out[:3, 3:] = -_skew(a1)
    out[3:, :3] = -_skew(a1)
    out[3:, 3:] = -_skew(a2)
    return out


def damping(p: Remus6Params, nu: np.ndarray) -> np.ndarray:
    """-D(nu) nu (S6): Prestero's cross-flow drag, rolling resistance, body and fin lift.

    The force on the vehicle (N, N, N, N m, N m, N m); the fin deflections are in
    :func:`actuator_forces`.
    """
    u, v, w, pp, q, r = nu
    return np.array(
        [
            p.X_uu * u * abs(u),
            p.Y_vv * v * abs(v) + p.Y_rr * r * abs(r) + p.Y_uv * u * v + p.Y_ur_fin * u * r,
            p.Z_ww * w * abs(w) + p.Z_qq * q * abs(q) + p.Z_uw * u * w + p.Z_uq_fin * u * q,
            p.K_pp * pp * abs(pp),
            p.M_ww * w * abs(w) + p.M_qq * q * abs(q) + p.M_uw_lift * u * w + p.M_uq_fin * u * q,
            p.N_vv * v * abs(v) + p.N_rr * r * abs(r) + p.N_uv_lift * u * v + p.N_ur_fin * u * r,
        ]
    )


def restoring(p: Remus6Params, eta: np.ndarray) -> np.ndarray:
    """g(eta) (S7; Fossen 2021 Ch. 4, MSS ``gvect.m``): enters S2 as ``-g``."""
    ph, th = eta[3], eta[4]
    sth, cth, sph, cph = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    wb = p.W - p.B
    gx = p.x_G * p.W - p.x_B * p.B
    gy = p.y_G * p.W - p.y_B * p.B
    gz = p.z_G * p.W - p.z_B * p.B
    return np.array(
        [
            wb * sth,
            -wb * cth * sph,
            -wb * cth * cph,
            -gy * cth * cph + gz * cth * sph,
            gz * sth + gx * cth * cph,
            -gx * cth * sph - gy * sth,
        ]
    )


def paper_inputs(surge: float, pitch: float, yaw: float = 0.0) -> np.ndarray:
    """The paper's generalised inputs extended by a yaw moment: tau = (X, 0, 0, 0, M, N)."""
    return np.array([surge, 0.0, 0.0, 0.0, pitch, yaw])


def actuator_forces(p: Remus6Params, nu: np.ndarray, cmd: FinCommand) -> np.ndarray:
    """tau of the fins and the propeller, each saturated (Prestero Tables C.9, C.10).

    Fin force = coefficient ``u^2 delta`` with delta clipped to ``+-delta_max``; the thrust is
    clipped to ``[thrust_min, thrust_max]`` and its roll torque is Prestero's ``K_prop`` scaled
    by ``thrust / X_prop``.
    """
    dr = float(np.clip(cmd.delta_r, -p.delta_max, p.delta_max))
    ds = float(np.clip(cmd.delta_s, -p.delta_max, p.delta_max))
    thrust = float(np.clip(cmd.thrust, p.thrust_min, p.thrust_max))
    uu = nu[0] * nu[0]
    return np.array(
        [
            thrust,
            p.Y_uudr * uu * dr,
            p.Z_uuds * uu * ds,
            p.K_prop * thrust / p.X_prop,
            p.M_uuds * uu * ds,
            p.N_uudr * uu * dr,
        ]
    )


def dynamics6(
    eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, params: Remus6Params
) -> tuple[np.ndarray, np.ndarray]:
    """(eta_dot, nu_dot) of S1-S2 under the generalised force tau (6-vector, N and N m)."""
    eta, nu, tau = np.asarray(eta, float), np.asarray(nu, float), np.asarray(tau, float)
    c = coriolis_rigid_body(params, nu) + coriolis_added_mass(params, nu)
    rhs = tau - c @ nu + damping(params, nu) - restoring(params, eta)
    return kinematics6(eta, nu), np.linalg.solve(mass_matrix(params), rhs)  # S2


def rk4_step6(
    eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, params: Remus6Params, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """One classical Runge-Kutta step of length h with tau held."""
    k1 = dynamics6(eta, nu, tau, params)
    k2 = dynamics6(eta + 0.5 * h * k1[0], nu + 0.5 * h * k1[1], tau, params)
    k3 = dynamics6(eta + 0.5 * h * k2[0], nu + 0.5 * h * k2[1], tau, params)
    k4 = dynamics6(eta + h * k3[0], nu + h * k3[1], tau, params)
    w = h / 6.0
    return (
        eta + w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
        nu + w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
    )


def planar_compatible(p: Remus6Params) -> Remus6Params:
    """``p`` without the in-plane terms the vertical-plane model (2) has no place for.

    Those are the heave-pitch added-mass coupling ``Z_qdot = M_wdot`` (with it the surge term
    ``Z_qdot q^2`` and the ``-Z_qdot u q`` part of ``M_uq``), the surge-pitch mass coupling
    ``m z_G`` (with the Coriolis terms ``m z_G q^2`` in heave and ``-m z_G w q`` in pitch), the
    cross-flow terms ``Z_qq``, ``M_ww`` and the longitudinal offsets ``x_G``, ``x_B``. The
    restoring moment ``z_G W - z_B B`` is kept by moving it to the CB: ``z_B = -z_G W / B``.
    The out-of-plane coupling ``Y_rdot = N_vdot`` goes too, to keep M_A symmetric.
    """
    return dataclasses.replace(
        p,
        Z_qdot=0.0,
        M_wdot=0.0,
        Y_rdot=0.0,
        N_vdot=0.0,
        Z_qq=0.0,
        M_ww=0.0,
        x_G=0.0,
        x_B=0.0,
        z_G=0.0,
        z_B=p.z_B - p.z_G * p.W / p.B,
    )


def vertical_plane_vehicle(
    p: Remus6Params, label: str = "REMUS 100 6-DOF, in the plane"
) -> Vehicle:
    """The study's vertical-plane :class:`~study.model.scenario.Vehicle` from 6-DOF parameters.

    The mapping (v = p = r = phi = psi = 0): masses from M's diagonal, the surge Coriolis
    ``-m_w w q`` from C_RB + C_A, the heave ``u q`` term ``m - X_udot + Z_uq,fin`` (rigid-body
    Coriolis, C_A, fin lift), the pitch ``u w`` term the Munk moment ``X_udot - Z_wdot`` plus
    lift, the pitch ``u q`` term ``-Z_qdot + M_uq,fin``. Exact for :func:`planar_compatible`
    parameters; for others the terms listed there are left out.
    """
    return Vehicle(
        label=label,
        m_u=p.m - p.X_udot,
        m_w=p.m - p.Z_wdot,
        m_q=p.I_yy - p.M_qdot,
        X_uu=p.X_uu,
        Z_ww=p.Z_ww,
        Z_uw=p.Z_uw,
        Z_uq=p.m - p.X_udot + p.Z_uq_fin,
        M_qq=p.M_qq,
        M_uw=p.X_udot - p.Z_wdot + p.M_uw_lift,
        M_uq=-p.Z_qdot + p.M_uq_fin,
        BG_W=p.z_G * p.W - p.z_B * p.B,
        W_minus_B=p.W - p.B,
        nominal_m_u=p.m - p.X_udot,
        nominal_m_q=p.I_yy - p.M_qdot,
    )


class Remus6:
    """REMUS 100 in 6 DOF (registry :data:`study.registry.VEHICLES6`, name ``remus100-6dof``).

    Not a :class:`~study.model.vehicle.VehicleProtocol`: that protocol is the vertical plane's
    (diagonal masses, forces of theta, u, w, q), and the 6-DOF mass matrix couples surge, heave
    and pitch.
    """

    def __init__(self, params: Remus6Params | None = None) -> None:
        self.params = Remus6Params() if params is None else params

    def derivatives(
        self, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:func:`dynamics6` with this vehicle's parameters."""
        return dynamics6(eta, nu, tau, self.params)

    def step(
        self, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """:func:`rk4_step6` with this vehicle's parameters."""
        return rk4_step6(eta, nu, tau, self.params, h)

    def step_fins(
        self, eta: np.ndarray, nu: np.ndarray, cmd: FinCommand, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step with fin and propeller inputs (saturated, held over the step)."""
        p = self.params

        def f(e, n):
            return dynamics6(e, n, actuator_forces(p, n, cmd), p)

        k1 = f(eta, nu)
        k2 = f(eta + 0.5 * h * k1[0], nu + 0.5 * h * k1[1])
        k3 = f(eta + 0.5 * h * k2[0], nu + 0.5 * h * k2[1])
        k4 = f(eta + h * k3[0], nu + h * k3[1])
        w = h / 6.0
        return (
            eta + w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            nu + w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
        )
