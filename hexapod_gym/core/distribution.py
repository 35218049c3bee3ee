"""Foot force distribution (§6.1.3, §7.2.3) as numba kernels: one robot's wrench
[F_VMC, M_phi, M_theta] -> six foot z force setpoints.

The same arithmetic as :mod:`hexapod_gym.control.force_distribution` (which has the
derivations): the standing rule eq 6.35-6.36, the tripod solve f = P^-1 F_VMC of eq 7.2 with
P = [1; p'_y; -p'_x] of eq 6.32, the §7.2.3.2 walking cases (3 stance legs: tripod; more: all
six with eq 6.35; fewer: the previous set again), and the general support-set method of
§8.3.3 (closed-form minimum change of the restricted rule, else the box-constrained weighted
least squares by a primal active set). numba's ``np.linalg`` calls the same LAPACK routines
(gesv, gelsd, getrf) as numpy's, and its matrix products BLAS gemv/gemm on the same memory
layouts, so the results are numpy's to the last bit on this build (checked by
``tests/core/test_controller_kernels.py``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: distribution cases (ControllerDiagnostics.distribution_case), by code
CASES = ("standing", "tripod", "all_six", "reuse_previous", "general", "none")
CASE_STANDING, CASE_TRIPOD, CASE_ALL_SIX, CASE_REUSE, CASE_GENERAL, CASE_NONE = range(6)
#: |coordinate| [m] below which a foot counts as on an axis in eq 6.35 (force_distribution)
MIN_LEVER_M = 1e-3
#: det(P P^T) / (trace / 3)^3 below which a support is rank deficient (force_distribution)
RANK_TOL = 1e-9
#: the general method's pull towards the rule (force_distribution._EPS_RULE)
EPS_RULE = 1e-6


@numba.njit(cache=True, error_model="numpy")
def _inv_lever(c):
    return 1.0 / c if abs(c) > MIN_LEVER_M else 0.0


@numba.njit(cache=True, error_model="numpy")
def standing_distribution(w, xy, middle, out):
    """Eq 6.35-6.36 on all six legs: out (6,) [N] from w (3,) and feet xy (6, 2) [m];
    ``middle`` (6,) bool, the legs that take no pitch moment."""
    f_avg = w[0] / 6.0
    m_phi_avg = w[1] / 6.0
    m_theta_avg = w[2] / 4.0
    for leg in range(6):
        o = f_avg + m_phi_avg * _inv_lever(xy[leg, 1])
        out[leg] = o if middle[leg] else o - m_theta_avg * _inv_lever(xy[leg, 0])


@numba.njit(cache=True, error_model="numpy")
def _equilibrium(xy, legs, n):
    """P of eq 6.32 over the legs of ``legs`` (bool (6,)), (3, n) C-ordered."""
    p = np.empty((3, n))
    j = 0
    for leg in range(6):
        if legs[leg]:
            p[0, j] = 1.0
            p[1, j] = xy[leg, 1]
            p[2, j] = -xy[leg, 0]
            j += 1
    return p


@numba.njit(cache=True, error_model="numpy")
def tripod_distribution(w, xy, legs, out):
    """Eq 7.2: f = P^-1 w on the three legs of ``legs``, zero elsewhere (minimum-norm least
    squares if P is singular, cond > 1e12, as force_distribution.tripod_distribution).
    Raises ValueError unless ``legs`` has exactly three legs (as the reference: reached when
    a support of the general method, force readings invalid, is reused by the dissertation
    rule's fewer-than-three case)."""
    n = 0
    for leg in range(6):
        if legs[leg]:
            n += 1
    if n != 3:
        raise ValueError("tripod_distribution needs exactly 3 legs")
    p = _equilibrium(xy, legs, 3)
    if np.linalg.cond(p) > 1e12:
        sol = np.linalg.lstsq(p, w, np.finfo(np.float64).eps * 3.0)[0]
    else:
        sol = np.linalg.solve(p, w)
    j = 0
    for leg in range(6):
        if legs[leg]:
            out[leg] = sol[j]
            j += 1
        else:
            out[leg] = 0.0


@numba.njit(cache=True, error_model="numpy")
def restricted_rule(w, xy, legs, middle, n):
    """Eq 6.35-6.36 restricted to ``legs`` (force_distribution.restricted_rule), over the
    selected legs only: (n,)."""
    nn = max(n, 1)
    n_c = 0
    for leg in range(6):
        if legs[leg] and not middle[leg]:
            n_c += 1
    n_c = max(n_c, 1)
    out = np.empty(n)
    j = 0
    for leg in range(6):
        if legs[leg]:
            o = w[0] / nn + (w[1] / nn) * _inv_lever(xy[leg, 1])
            if not middle[leg]:
                o = o - (w[2] / n_c) * _inv_lever(xy[leg, 0])
            out[j] = o
            j += 1
    return out


@numba.njit(cache=True, error_model="numpy")
def general_distribution(w, xy, legs, middle, lo, hi, force_priority, lever_ref_m, out):
    """The general support-set distribution (force_distribution.general_distribution, §8.3.3):
    minimise ||f - f_rule||^2 s.t. P f = w, lo <= f <= hi over the legs of ``legs``; out (6,)
    [N], zero outside the set."""
    for leg in range(6):
        out[leg] = 0.0
    n = 0
    for leg in range(6):
        if legs[leg]:
            n += 1
    if n == 0:
        return
    p = _equilibrium(xy, legs, n)
    f_rule = restricted_rule(w, xy, legs, middle, n)
    done = False
    f = f_rule
    if n >= 3:
        ppt = p @ p.T
        tr = (ppt[0, 0] + ppt[1, 1]) + ppt[2, 2]
        if np.linalg.det(ppt) > RANK_TOL * math.pow(tr / 3.0, 3.0):
            f = f_rule + p.T @ np.linalg.solve(ppt, w - p @ f_rule)
            done = True
            for j in range(n):
                if not (f[j] >= lo and f[j] <= hi):
                    done = False
    if not done:
        f = _box_least_squares(p, w, f_rule, lo, hi, force_priority, lever_ref_m)
    j = 0
    for leg in range(6):
        if legs[leg]:
            out[leg] = f[j]
            j += 1


@numba.njit(cache=True, error_model="numpy")
def _columns(a, mask, k):
    """a[:, mask] as numpy lays it out (Fortran order), (m, k)."""
    m = a.shape[0]
    sub = np.empty((k, m)).T
    j = 0
    for c in range(a.shape[1]):
        if mask[c]:
            for i in range(m):
                sub[i, j] = a[i, c]
            j += 1
    return sub


@numba.njit(cache=True, error_model="numpy")
def _box_least_squares(p, w, f_rule, lo, hi, force_priority, lever_ref_m):
    """The weighted, box-constrained least squares of the general method
    (force_distribution._box_least_squares), primal active set."""
    n = p.shape[1]
    m = 3 + n
    row_w = np.array([force_priority, 1.0 / lever_ref_m, 1.0 / lever_ref_m])
    ridge = math.sqrt(EPS_RULE)
    a = np.zeros((m, n))
    b = np.empty(m)
    for i in range(3):
        for j in range(n):
            a[i, j] = row_w[i] * p[i, j]
        b[i] = row_w[i] * w[i]
    for j in range(n):
        a[3 + j, j] = ridge * 1.0
        b[3 + j] = ridge * f_rule[j]
    x = np.empty(n)
    at_lo = np.empty(n, dtype=np.bool_)
    at_hi = np.empty(n, dtype=np.bool_)
    for j in range(n):
        x[j] = min(max(f_rule[j], lo), hi)
        at_lo[j] = x[j] <= lo
        at_hi[j] = x[j] >= hi
    atb = np.abs(a.T @ b)
    tol = 1e-10 * max(1.0, atb.max())
    eps = np.finfo(np.float64).eps
    free = np.empty(n, dtype=np.bool_)
    fixed = np.empty(n, dtype=np.bool_)
    for _ in range(6 * n + 6):
        n_free = 0
        for j in range(n):
            free[j] = not (at_lo[j] or at_hi[j])
            fixed[j] = not free[j]
            if free[j]:
                n_free += 1
        z = x.copy()
        if n_free > 0:
            if n_free < n:
                xf = np.empty(n - n_free)
                k = 0
                for j in range(n):
                    if fixed[j]:
                        xf[k] = x[j]
                        k += 1
                rhs = b - _columns(a, fixed, n - n_free) @ xf
            else:
                rhs = b - np.zeros(m)
            sol = np.linalg.lstsq(_columns(a, free, n_free), rhs, eps * max(m, n_free))[0]
            k = 0
            for j in range(n):
                if free[j]:
                    z[j] = sol[k]
                    k += 1
        inside = True
        for j in range(n):
            if free[j] and not (z[j] >= lo and z[j] <= hi):
                inside = False
        if inside:
            x = z
            grad = a.T @ (a @ x - b)
            best = 0
            vbest = -np.inf
            for j in range(n):
                v = -grad[j] if at_lo[j] else (grad[j] if at_hi[j] else 0.0)
                if v > vbest:  # np.argmax: the first maximum
                    vbest = v
                    best = j
            if vbest <= tol:
                break
            at_lo[best] = False
            at_hi[best] = False
            continue
        d = z - x
        best = 0
        sbest = np.inf
        for j in range(n):
            if not free[j]:
                s = np.inf
            elif d[j] < 0:
                s = (lo - x[j]) / d[j]
            elif d[j] > 0:
                s = (hi - x[j]) / d[j]
            else:
                s = np.inf
            if s < sbest:  # np.argmin: the first minimum
                sbest = s
                best = j
        alpha = sbest if sbest > 0.0 else 0.0  # noqa: FURB136 - Python max(0.0, step)
        alpha = alpha if alpha < 1.0 else 1.0  # noqa: FURB136 - min(1.0, ...)
        x = x + alpha * d
        if d[best] < 0:
            x[best] = lo
            at_lo[best] = True
        else:
            x[best] = hi
            at_hi[best] = True
    for j in range(n):
        x[j] = min(max(x[j], lo), hi)
    return x


@numba.njit(cache=True, error_model="numpy")
def distribute(w, xy, stance, valid, any_invalid, walking, general, prev_legs, middle, lo, hi,
               force_priority, lever_ref_m, legs_out, f_out):
    """The Foot Force Distribution block (force_distribution.ForceDistributor.distribute) of
    one robot: w (3,), measured feet xy (6, 2) [m], stance (6,) bool, valid (6,) bool force
    readings (``any_invalid``: some reading is invalid). State prev_legs (6,) bool in place.
    Writes legs_out (6,) bool and the unlimited setpoints f_out (6,) [N]; returns the case
    code (CASE_*)."""
    if general or any_invalid:
        n_cand = 0
        for leg in range(6):
            c = (stance[leg] if walking else True) and valid[leg]
            legs_out[leg] = c
            if c:
                n_cand += 1
        if n_cand > 0:
            case = CASE_GENERAL
        else:
            n_prev = 0
            for leg in range(6):
                c = prev_legs[leg] and valid[leg]
                legs_out[leg] = c
                if c:
                    n_prev += 1
            case = CASE_REUSE if n_prev > 0 else CASE_NONE
        general_distribution(w, xy, legs_out, middle, lo, hi, force_priority, lever_ref_m,
                             f_out)
        if case != CASE_NONE:
            for leg in range(6):
                prev_legs[leg] = legs_out[leg]
        return case
    if not walking:
        case = CASE_STANDING
        for leg in range(6):
            legs_out[leg] = True
    else:
        n = 0
        for leg in range(6):
            if stance[leg]:
                n += 1
        if n == 3:
            case = CASE_TRIPOD
            for leg in range(6):
                legs_out[leg] = stance[leg]
        elif n > 3:
            case = CASE_ALL_SIX
            for leg in range(6):
                legs_out[leg] = True
        else:
            case = CASE_REUSE
            for leg in range(6):
                legs_out[leg] = prev_legs[leg]
    n_legs = 0
    for leg in range(6):
        if legs_out[leg]:
            n_legs += 1
    if n_legs == 6:
        standing_distribution(w, xy, middle, f_out)
    else:
        tripod_distribution(w, xy, legs_out, f_out)
    for leg in range(6):
        prev_legs[leg] = legs_out[leg]
    return case
