"""The virtual model controller (§6.1.2, eq 6.14-6.29) as a numba kernel: one robot's 20 Hz
update over explicit state rows.

The same arithmetic as :class:`hexapod_gym.control.vmc.VirtualModelController`: per axis
(height, roll, pitch), errors e = r - y (eq 6.4, 6.17), P = K e, the filtered derivative on the
measurement D_k = a (D_{k-1} - K N_f (y_k - y_{k-1})) with a = T_d / (T_d + N_f dt), T_d = C/K
(eq 6.27-6.29; D = 0 on the first update), u = P + D + F_ff (F_ff = f_s on the height, eq
6.14), plus the optional clamped integral term of §8.3.3. The coefficients ``k``, ``a``,
``k_nf`` and ``ff`` are computed by the caller with :class:`~hexapod_gym.control.vmc.
FilteredPD`'s numpy expressions.
"""

from __future__ import annotations

import numba

#: rows of the VMC coefficient array (6, 3) built by the caller
V_K, V_A, V_KNF, V_FF, V_KI, V_ILIM = range(6)


@numba.njit(cache=True, error_model="numpy")
def vmc_update(coef, integral_on, period_s, setpoints, y, d, y_prev, y_prev_set, integral,
               out, err):
    """One VMC sample (eq 6.29): setpoints (3,) [h_d, phi_d, theta_d], y (3,) measured
    [h, phi, theta]; state d (3,), y_prev (3,), y_prev_set (1,) bool, integral (3,) in place;
    writes out (3,) [F_VMC, M_phi, M_theta] and err (3,) e."""
    for j in range(3):
        e = setpoints[j] - y[j]
        p = coef[V_K, j] * e
        if y_prev_set[0]:
            dj = coef[V_A, j] * (d[j] - coef[V_KNF, j] * (y[j] - y_prev[j]))
        else:
            dj = 0.0
        d[j] = dj
        u = p + dj + coef[V_FF, j]
        if integral_on:
            v = integral[j] + coef[V_KI, j] * e * period_s
            lim = coef[V_ILIM, j]
            v = min(max(v, -lim), lim)  # np.clip
            integral[j] = v
            u = u + v
        out[j] = u
        err[j] = e
    for j in range(3):
        y_prev[j] = y[j]
    y_prev_set[0] = True
