"""Virtual model controller (§6.1.2, eq 6.14-6.29): three decoupled PD laws at 20 Hz.

Control laws (eq 6.14), with errors e = setpoint - measurement (eq 6.4):

    F_VMC   = K_z   e_z     - C_z   dh_f/dt     + f_s      [N]
    M_phi   = K_phi e_phi   - C_phi dphi_f/dt              [N·m]
    M_theta = K_th  e_theta - C_th  dtheta_f/dt            [N·m]

The derivative acts on the *measurement* (not the error, to avoid derivative kick, §6.1.2.1)
through a first-order filter with time constant T_d / N_f, T_d = C / K (eq 6.8-6.9),
discretised with a backward difference (eq 6.27-6.29):

    P(t_k) = K (r_k - y_k)
    D(t_k) = T_d / (T_d + N_f dt) * (D(t_{k-1}) - K N_f (y_k - y_{k-1}))
    u(t_k) = P(t_k) + D(t_k) + F_ff,       F_ff = f_s (height), 0 (roll, pitch)

with the fixed dt = 0.05 s of §6.1.2.2. On the first update there is no previous measurement
and D = 0.

Optional integral term (§8.3.3 recommendation, off by default; not in the dissertation's
controller): with ``VmcParams.integral_gains`` K_I non-zero,
``I(t_k) = clip(I(t_{k-1}) + K_I e_k dt, +-integral_limits)`` is added to u (forward Euler,
clamped against windup). With K_I = 0 the law above is computed unchanged.

Sign conventions of the outputs (eq 6.30): F_VMC is the upward force on the body, the sum of
the foot z forces; M_phi = sum f_i * y_i is the moment about +x (positive raises the left
side, i.e. increases roll); M_theta = -sum f_i * x_i is the moment about +y (positive pushes
the nose down, i.e. increases pitch). So a positive roll error (phi_d > phi) asks for more
force on the left feet, and a positive pitch error asks for more force on the rear feet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexapod_gym.control.params import AxisGains, Setpoints, VmcParams


@dataclass(frozen=True)
class VmcOutput:
    """VMC output F_VMC (eq 6.16) with its parts.

    force_n: F_VMC [N]; roll_moment_nm: M_phi [N·m]; pitch_moment_nm: M_theta [N·m].
    error: (3,) e = [e_z [m], e_phi [rad], e_theta [rad]] (eq 6.17).
    proportional, derivative: (3,) P and D parts (eq 6.29), feedforward excluded.
    """

    force_n: float
    roll_moment_nm: float
    pitch_moment_nm: float
    error: np.ndarray
    proportional: np.ndarray
    derivative: np.ndarray

    def as_array(self) -> np.ndarray:
        """(3,) [F_VMC, M_phi, M_theta]."""
        return np.array([self.force_n, self.roll_moment_nm, self.pitch_moment_nm])


def derivative_coefficient(gains: AxisGains, dt_s: float) -> float:
    """a = T_d / (T_d + N_f dt), the filter pole of eq 6.28 (in [0, 1))."""
    td = gains.derivative_time_s
    return td / (td + gains.filter_n * dt_s)


class FilteredPD:
    """PD law with a filtered derivative on the measurement, vectorised over axes (eq 6.29).

    ``stiffness``, ``damping``, ``filter_n`` are arrays of K, C, N_f; ``feedforward`` F_ff.
    """

    def __init__(
        self,
        stiffness: np.ndarray,
        damping: np.ndarray,
        filter_n: np.ndarray,
        feedforward: np.ndarray,
        dt_s: float,
    ) -> None:
        self.k = np.asarray(stiffness, dtype=float)
        c = np.asarray(damping, dtype=float)
        nf = np.asarray(filter_n, dtype=float)
        self.ff = np.asarray(feedforward, dtype=float)
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self.dt_s = float(dt_s)
        td = c / self.k
        self.a = td / (td + nf * self.dt_s)  # eq 6.28 coefficient
        self.k_nf = self.k * nf
        self.reset()

    def reset(self) -> None:
        """Clear the derivative state and the previous measurement."""
        self._d = np.zeros_like(self.k)
        self._y_prev: np.ndarray | None = None

    def update(self, reference: np.ndarray, measurement: np.ndarray) -> tuple[np.ndarray, ...]:
        """One sample of eq 6.29: returns (u, P, D, e)."""
        r = np.asarray(reference, dtype=float)
        y = np.asarray(measurement, dtype=float)
        e = r - y
        p = self.k * e
        if self._y_prev is None:
            d = np.zeros_like(self.k)
        else:
            d = self.a * (self._d - self.k_nf * (y - self._y_prev))
        self._d = d
        self._y_prev = y.copy()
        return p + d + self.ff, p, d, e


class VirtualModelController:
    """The VMC block of Figure 7.4 (eq 6.14-6.29); call :meth:`update` every 0.05 s."""

    def __init__(self, params: VmcParams) -> None:
        self.params = params
        axes = (params.height, params.roll, params.pitch)
        self._pd = FilteredPD(
            stiffness=np.array([a.stiffness for a in axes]),
            damping=np.array([a.damping for a in axes]),
            filter_n=np.array([a.filter_n for a in axes]),
            feedforward=np.array([params.static_force_n, 0.0, 0.0]),
            dt_s=params.period_s,
        )
        self._ki = np.asarray(params.integral_gains, dtype=float)
        self._i_lim = np.asarray(params.integral_limits, dtype=float)
        self._integral_on = bool(np.any(self._ki > 0))
        self._integral = np.zeros(3)

    def reset(self) -> None:
        """Clear the derivative filters and the integral term."""
        self._pd.reset()
        self._integral = np.zeros(3)

    @property
    def integral(self) -> np.ndarray:
        """(3,) the integral term [N, N m, N m] (zeros when off)."""
        return self._integral.copy()

    def update(
        self, setpoints: Setpoints, height_m: float, roll_rad: float, pitch_rad: float
    ) -> VmcOutput:
        """F_VMC, M_phi, M_theta from the setpoints and the posture estimate (eq 6.14)."""
        y = np.array([height_m, roll_rad, pitch_rad], dtype=float)
        if not np.isfinite(y).all():
            raise ValueError(f"posture estimate contains NaN or inf: {y}")
        r = np.array([setpoints.height_m, setpoints.roll_rad, setpoints.pitch_rad])
        u, p, d, e = self._pd.update(r, y)
        if self._integral_on:
            self._integral = np.clip(self._integral + self._ki * e * self.params.period_s,
                                     -self._i_lim, self._i_lim)
            u = u + self._integral
        return VmcOutput(
            force_n=float(u[0]),
            roll_moment_nm=float(u[1]),
            pitch_moment_nm=float(u[2]),
            error=e,
            proportional=p,
            derivative=d,
        )
