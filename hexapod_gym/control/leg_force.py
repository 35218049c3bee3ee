"""Single leg force controllers (§6.1.4, §7.2.4), a stack of six, vectorised over the legs.

Both controllers turn the force error e_f = f_set - f_m [N] (eq 6.38; f_m = sensor z force)
into a foot z adjustment in {B} [m]: a positive error (more force wanted) pushes the foot
down (negative Δz), a negative error retracts it. Both run in the servo loop with the actual
loop period dt (eq 6.48 / 7.21 use Δt_k = t_k - t_{k-1}).

Proportional part
-----------------
Eq 6.48 and eq 7.21 print ``P_i(t_k) = -K_I e_f,i(t_k)``; the control laws they discretise
(eq 6.37, 6.42, 7.11) and Tables 6.2 / 7.2 (K_P in m/N) say ``-K_P e_f``. We follow the
control law: ``P = -K_P e_f``.

Standing controller (eq 6.37-6.48)
----------------------------------
PI with output saturation on Δz (±0.05 m) and back-calculation anti-windup, integrator by
forward difference:

    I_k   = I_{k-1} + dt (-K_I e_f,{k-1} + e_s,{k-1} / T_t)
    Δp_k  = -K_P e_f,k + I_k
    Δz_k  = clip(Δp_k, z_lower, z_upper)
    z_r,k = z_d,k + Δz_k                                 (eq 6.43)
    e_s,k = Δz_k - Δp_k                                  (eq 6.39)

Under saturation with a constant force error the output settles at
Δp = Δz_lim - K_I T_t e_f (eq 6.41).

Walking controller (eq 7.3-7.21)
--------------------------------
The saturation moves downstream of the gait command, the controller output is fed back
through the compliance gain K_C while the leg is in swing, and the tracking error is bounded:

    I_k   = I_{k-1} + dt (-K_I e_f,{k-1} - K_C e_c,{k-1} + e_s,{k-1} / T_t)
    Δp_k  = -K_P e_f,k + I_k
    z_t,k = z_d,k + Δp_k                                 (eq 7.3)
    z_r,k = clip(z_t,k, z_nom + z_lower, z_nom + z_upper)    (+0.08 / -0.02 m, §7.3.2)
    e_s,k = clip(z_r,k - z_t,k, ±0.015 m)                (eq 7.4, Table 7.3)
    e_c,k = K_S,k Δp_k,   K_S = 1 in swing, 0 in stance  (eq 7.12-7.14)

z_nom is the nominal standing foot z ("relative to the vertical position of the leg when the
robot stands at its nominal height", §7.3.2). A swing leg (setpoint 0) pressed with a force f
settles at Δp = (K_I / K_C) f (eq 7.10).

Stance/swing gain scheduling (§8.3.3, not in the dissertation; off by default): with
``LegForceParams.k_p_swing`` / ``k_i_swing`` set, a swing leg uses those K_P / K_I (K_I by
the phase of the sample whose error it integrates); None keeps the stance values.

Invalid force readings (not in the dissertation)
------------------------------------------------
``force_valid`` (6,) bool (None = all valid): a leg whose reading is invalid (a sensor fault)
holds its Δz and its integrator and stored errors - no integration on a wrong reading - until
its reading is valid again (:func:`hold_invalid`).

Note on the proportional path (standing gains)
----------------------------------------------
A change of the force setpoints moves the feet at once through -K_P e_f. If the body followed
the feet within one VMC period (0.05 s), the loop gain VMC -> P path -> posture would be
K_z K_P / 6 = 1.25 (height), K_phi K_P / sum(y_i^2) ~ 2.0 (roll) and
K_theta K_P / sum_corners(x_i^2) ~ 2.3 (pitch) with the standing gains and feet - above 1,
i.e. a ~10 Hz limit cycle. With the walking K_P = 2e-4 m/N these are 0.03-0.09. On the real
robot the servos' slew (hexapod_ros interpolates one tick per ~1.8 ms) and compliance slow
the response enough; a simulator with much faster, stiffer servos will show this.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexapod_gym.control.params import LegForceParams
from hexapod_gym.robot import geometry


@dataclass(frozen=True)
class LegForceOutput:
    """One update of the six leg force controllers.

    delta_z_m: (6,) applied adjustment z_r - z_d [m] (after saturation).
    delta_p_m: (6,) controller output Δp before saturation [m].
    z_ref_m: (6,) adjusted foot z references z_r in {B} [m].
    force_error_n: (6,) e_f = f_set - f_m [N].
    tracking_error_m: (6,) e_s (bounded, walking) [m].
    integral_m: (6,) integrator state I [m].
    saturated: (6,) bool, the saturation was active.
    """

    delta_z_m: np.ndarray
    delta_p_m: np.ndarray
    z_ref_m: np.ndarray
    force_error_n: np.ndarray
    tracking_error_m: np.ndarray
    integral_m: np.ndarray
    saturated: np.ndarray


def _vec6(x: np.ndarray | float, name: str) -> np.ndarray:
    if type(x) is np.ndarray and x.shape == (geometry.N_LEGS,) and x.dtype == np.float64:
        a = x.copy()  # the common case: the same copy, without broadcasting
    else:
        a = np.broadcast_to(np.asarray(x, dtype=float), (geometry.N_LEGS,)).copy()
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains NaN or inf: {a}")
    return a


# --------------------------------------------------------------------------- the laws
# Pure functions of the controller state, elementwise: every array may carry leading batch axes
# (shape (..., 6)), so the composite controller and the batched one
# (:mod:`hexapod_gym.control.posture_controller`) run the same arithmetic.


def integrate(params: LegForceParams, dt_s: float, integral_m: np.ndarray,
              e_f_prev_n: np.ndarray, e_c_prev_m: np.ndarray,
              e_s_prev_m: np.ndarray, swing_prev: np.ndarray | None = None) -> np.ndarray:
    """I_k = I_{k-1} + dt (-K_I e_f,{k-1} - K_C e_c,{k-1} + e_s,{k-1} / T_t) [m] (eq 6.47 /
    7.19; K_C e_c is 0 for the standing controller), shapes (..., 6); dt [s]. With gain
    scheduling (``params.k_i_swing`` set) K_I is the swing value where ``swing_prev`` (the
    phase of sample k-1, bool (..., 6)) is True."""
    p = params
    k_i = p.k_i if p.k_i_swing is None or swing_prev is None else \
        np.where(swing_prev, p.k_i_swing, p.k_i)
    return integral_m + dt_s * (
        -k_i * e_f_prev_n - p.k_c * e_c_prev_m + e_s_prev_m / p.tracking_time_s
    )


def standing_law(params: LegForceParams, integral_m: np.ndarray, f_set_n: np.ndarray,
                 f_m_n: np.ndarray) -> tuple[np.ndarray, ...]:
    """Eq 6.48 after the integration: (e_f [N], Δp [m], Δz = clip(Δp) [m], e_s = Δz - Δp [m])."""
    p = params
    e_f = f_set_n - f_m_n
    dp = -p.k_p * e_f + integral_m
    dz = np.clip(dp, p.z_lower_m, p.z_upper_m)
    return e_f, dp, dz, dz - dp


def walking_law(params: LegForceParams, nominal_z_m: np.ndarray, integral_m: np.ndarray,
                f_set_n: np.ndarray, f_m_n: np.ndarray, z_gait_m: np.ndarray,
                swing: np.ndarray) -> tuple[np.ndarray, ...]:
    """Eq 7.21 after the integration: (e_f [N], Δp, z_t, z_r, e_s, e_c [m]); ``swing`` bool
    sets K_S = 1 (compliance feedback e_c = Δp) for swing legs (and K_P = ``k_p_swing`` there
    with gain scheduling)."""
    p = params
    e_f = f_set_n - f_m_n
    k_p = p.k_p if p.k_p_swing is None else np.where(swing, p.k_p_swing, p.k_p)
    dp = -k_p * e_f + integral_m
    z_t = z_gait_m + dp
    z_r = np.clip(z_t, nominal_z_m + p.z_lower_m, nominal_z_m + p.z_upper_m)
    lim = p.tracking_error_limit_m
    e_s = np.clip(z_r - z_t, -lim, lim)
    e_c = np.where(swing, dp, 0.0)
    return e_f, dp, z_t, z_r, e_s, e_c


def hold_invalid(valid: np.ndarray, new: tuple[np.ndarray, ...],
                 old: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Elementwise ``where(valid, new, old)`` over matching tuples of (..., 6) arrays: legs
    with an invalid force reading keep their previous state (see the module docstring)."""
    return tuple(np.where(valid, a, b) for a, b in zip(new, old, strict=True))


def _valid6(force_valid: np.ndarray | None) -> np.ndarray | None:
    """(6,) bool or None (None also when every reading is valid: the unchanged path)."""
    if force_valid is None:
        return None
    v = np.asarray(force_valid, dtype=bool)
    if v.shape != (geometry.N_LEGS,):
        raise ValueError(f"force_valid must have shape (6,), got {v.shape}")
    return None if v.all() else v


class _LegForceBase:
    def __init__(self, params: LegForceParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Zero integrators and the stored errors of the previous sample."""
        self._i = np.zeros(geometry.N_LEGS)
        self._e_f_prev = np.zeros(geometry.N_LEGS)
        self._e_s_prev = np.zeros(geometry.N_LEGS)
        self._e_c_prev = np.zeros(geometry.N_LEGS)
        self._dz_last = np.zeros(geometry.N_LEGS)
        self._dp_last = np.zeros(geometry.N_LEGS)
        self._swing_prev = np.zeros(geometry.N_LEGS, dtype=bool)

    @property
    def integral_m(self) -> np.ndarray:
        """(6,) integrator state I [m]."""
        return self._i.copy()

    def _integrate(self, dt_s: float, swing_prev: np.ndarray | None = None) -> None:
        if not (dt_s > 0 and np.isfinite(dt_s)):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
        self._i = integrate(self.params, dt_s, self._i, self._e_f_prev, self._e_c_prev,
                            self._e_s_prev, swing_prev)


class StandingLegForceController(_LegForceBase):
    """Six standing force controllers, eq 6.48 (with P = -K_P e_f, see the module docstring)."""

    def update(
        self,
        dt_s: float,
        force_setpoint_n: np.ndarray,
        force_measured_n: np.ndarray,
        z_gait_m: np.ndarray,
        force_valid: np.ndarray | None = None,
    ) -> LegForceOutput:
        """One servo-loop sample: dt [s], setpoints and sensor z forces (6,) [N], z_d (6,) [m];
        ``force_valid`` (6,) bool: invalid legs hold (module docstring)."""
        f_set = _vec6(force_setpoint_n, "force_setpoint_n")
        f_m = _vec6(force_measured_n, "force_measured_n")
        z_d = _vec6(z_gait_m, "z_gait_m")
        valid = _valid6(force_valid)
        p = self.params
        old = (self._i, self._e_f_prev, self._e_s_prev, self._dp_last, self._dz_last)
        self._integrate(dt_s)  # I_k from the errors of t_{k-1} (eq 6.47)
        e_f, dp, dz, e_s = standing_law(p, self._i, f_set, f_m)
        if valid is not None:
            self._i, e_f, e_s, dp, dz = hold_invalid(valid, (self._i, e_f, e_s, dp, dz), old)
        self._e_f_prev, self._e_s_prev = e_f, e_s
        self._dp_last, self._dz_last = dp, dz
        return LegForceOutput(
            delta_z_m=dz,
            delta_p_m=dp,
            z_ref_m=z_d + dz,
            force_error_n=e_f,
            tracking_error_m=e_s,
            integral_m=self._i.copy(),
            saturated=dz != dp,
        )


class WalkingLegForceController(_LegForceBase):
    """Six walking force/compliance controllers, eq 7.21 (P = -K_P e_f, see module docstring).

    nominal_z_m: the nominal standing foot z in {B} [m] the saturation is relative to (§7.3.2).
    """

    def __init__(self, params: LegForceParams, nominal_z_m: float | np.ndarray) -> None:
        self.nominal_z_m = _vec6(nominal_z_m, "nominal_z_m")
        super().__init__(params)

    def update(
        self,
        dt_s: float,
        force_setpoint_n: np.ndarray,
        force_measured_n: np.ndarray,
        z_gait_m: np.ndarray,
        swing: np.ndarray,
        force_valid: np.ndarray | None = None,
    ) -> LegForceOutput:
        """One servo-loop sample; ``swing`` (6,) bool sets K_S = 1 (compliance) for swing legs;
        ``force_valid`` (6,) bool: invalid legs hold their Δz (module docstring)."""
        f_set = _vec6(force_setpoint_n, "force_setpoint_n")
        f_m = _vec6(force_measured_n, "force_measured_n")
        z_d = _vec6(z_gait_m, "z_gait_m")
        k_s = np.asarray(swing, dtype=bool)
        if k_s.shape != (geometry.N_LEGS,):
            raise ValueError(f"swing must have shape (6,), got {k_s.shape}")
        valid = _valid6(force_valid)
        p = self.params
        old = (self._i, self._e_f_prev, self._e_s_prev, self._e_c_prev, self._dp_last,
               self._dz_last)
        self._integrate(dt_s, self._swing_prev)  # eq 7.19 with the signals of t_{k-1}
        self._swing_prev = k_s.copy()
        e_f, dp, z_t, z_r, e_s, e_c = walking_law(p, self.nominal_z_m, self._i, f_set, f_m,
                                                  z_d, k_s)
        dz = z_r - z_d
        if valid is not None:
            self._i, e_f, e_s, e_c, dp, dz = hold_invalid(
                valid, (self._i, e_f, e_s, e_c, dp, dz), old)
            z_r = np.where(valid, z_r, z_d + dz)
            z_t = np.where(valid, z_t, z_r)
        self._e_f_prev, self._e_s_prev, self._e_c_prev = e_f, e_s, e_c
        self._dp_last, self._dz_last = dp, dz
        return LegForceOutput(
            delta_z_m=dz,
            delta_p_m=dp,
            z_ref_m=z_r,
            force_error_n=e_f,
            tracking_error_m=e_s,
            integral_m=self._i.copy(),
            saturated=z_r != z_t,
        )
