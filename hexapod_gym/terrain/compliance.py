"""Compliant blocks: the dissertation's block field was Sondor SPX 45 foam (Appendix E-2).

Appendix E-2: "high density foam was chosen for the blocks ... Sondor SPX 45, a Polyethylene
foam that has a density of 45 kg/m^3 and a Shore 00 hardness of 65 ... Under the typical forces
exerted by the robot foot, the foam experiences extremely small deformations". The simulator's
named block fields are foam by default (``material="rigid"`` / the ``_rigid``
terrain names keep the rigid boxes); this module gives a reasoned PyBullet contact stiffness and
damping for the foam (``BlockField(contact_stiffness_n_m=..., contact_damping_n_s_m=...)``,
built with ``changeDynamics(contactStiffness, contactDamping)``).

Stiffness. The datasheet (Appendix E-3) gives the compression deflection stress at 10 % strain,
81 kPa (range 55-106), so the secant modulus is E = 81 kPa / 0.10 = 0.81 MPa. A foot tip of
radius a = 10 mm (the URDF foot sphere) pressed into a block much thicker than a (10-50 mm
sheets vs a 10 mm radius) acts like a flat punch on an elastic half-space (Boussinesq /
Sneddon): k = 2 E a / (1 - nu^2), with nu ~ 0 for a closed-cell polyethylene foam (which
compresses without bulging), so k = 2 x 0.81 MPa x 0.01 m = 16.2 kN/m. Under a tripod stance
(about 7 N per foot of the 20.9 N weight) that is ~0.4 mm of indentation: the "extremely small
deformations" of Appendix E-2.

Damping. The datasheet gives none. Estimate: a damping ratio of 0.1 (closed-cell polyethylene
foams have loss factors of the order of 0.1-0.3) on the foot's share of the robot's mass in a
tripod (2.13 kg / 3): c = 2 zeta sqrt(k m).
"""

from __future__ import annotations

import math

from hexapod_gym.robot.urdf import FOOT_RADIUS_M, TOTAL_MASS_KG

#: SPX 45 compression deflection stress at 10 % strain [Pa] (Appendix E-3 datasheet, ISO 3386/1).
SPX45_STRESS_AT_10PCT_PA = 81e3
#: Secant compressive modulus [Pa] from it.
SPX45_MODULUS_PA = SPX45_STRESS_AT_10PCT_PA / 0.10
#: Poisson's ratio of the foam: ~0 for closed-cell polyethylene foam (estimate).
SPX45_POISSON = 0.0
#: Damping ratio of the foot on the foam (estimate, see the module docstring).
SPX45_DAMPING_RATIO = 0.1
#: Contact stiffness [N/m]: flat punch of the foot radius on a half-space.
SPX45_CONTACT_STIFFNESS_N_M = 2 * SPX45_MODULUS_PA * FOOT_RADIUS_M / (1 - SPX45_POISSON ** 2)
#: Contact damping [N s/m]: the damping ratio on a foot's tripod share of the mass.
SPX45_CONTACT_DAMPING_N_S_M = 2 * SPX45_DAMPING_RATIO * math.sqrt(
    SPX45_CONTACT_STIFFNESS_N_M * TOTAL_MASS_KG / 3)


def spx45_contact() -> dict[str, float]:
    """The BlockField keyword arguments of SPX 45 foam blocks."""
    return {"contact_stiffness_n_m": SPX45_CONTACT_STIFFNESS_N_M,
            "contact_damping_n_s_m": SPX45_CONTACT_DAMPING_N_S_M}
