"""PhantomX MK-II geometry, leg numbering and joint conventions.

Everything here is a constant of the robot, with its source. No PyBullet.

Leg numbering (used everywhere in this package)
------------------------------------------------
Index 0..5 = ``RR, RM, RF, LR, LM, LF`` (right rear, right middle, right front, left rear,
left middle, left front), the order of hexapod_ros' ``phantomX.yaml`` arrays
(``reference/platform.md``).

The dissertation (Figure 5.2) numbers legs 1..6 with legs 3 and 4 the middle pair; the only
equations that depend on its numbering are eq 6.35-6.36, which treat the middle legs (3, 4)
differently. :data:`MIDDLE_LEGS` gives our indices of that pair.

Servo order
-----------
The 18 servo values (goal/present ticks, joint angles) are leg-major: ``3*leg + joint`` with
joint 0 = coxa, 1 = femur, 2 = tibia, so ``x.reshape(6, 3)`` gives one row per leg.

Frames
------
Body frame {B} (SPEC §2, §5.2.1 of the dissertation): x forward, y left, z up, origin at the IMU,
``IMU_ABOVE_COXA_PLANE_M`` above the plane of the coxa joints. Positive pitch = nose down.

Joint angles follow the hexapod_ros IK convention (``ik.cpp``):

* coxa: ``q_c = side * (beta - yaw)`` where ``beta`` is the azimuth of the foot seen from the
  coxa joint in {B}, ``yaw`` the mount yaw and ``side`` = +1 for left legs, -1 for right legs
  (hexapod_ros computes ``atan2(fx, fy) + INIT_COXA_ANGLE`` in a mirrored local frame;
  positive q_c swings a foot backwards on both sides).
* femur: ``q_f = pi/2 - (theta + angle_b)``; positive q_f points the femur below horizontal.
* tibia: ``q_t = pi/2 - angle_c``; 0 when tibia is perpendicular to the femur, positive bends
  the knee further.
"""

from __future__ import annotations

import numpy as np

N_LEGS = 6
JOINTS_PER_LEG = 3
N_SERVOS = N_LEGS * JOINTS_PER_LEG

LEG_NAMES: tuple[str, ...] = ("RR", "RM", "RF", "LR", "LM", "LF")
JOINT_NAMES: tuple[str, ...] = ("coxa", "femur", "tibia")
SERVO_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEG_NAMES for j in JOINT_NAMES)

#: +1 for left legs, -1 for right legs: hexapod_ros servo sign (phantomX.yaml ``sign``).
SIDE_SIGN = np.array([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0])
#: Our indices of the dissertation's middle legs 3 and 4 (Figure 5.2, eq 6.35).
MIDDLE_LEGS = (1, 4)
#: Tripods of the hexapod_ros gait (LEG_GAIT_ORDER [0, 1, 0, 1, 0, 1]): RR, RF, LM / RM, LR, LF.
TRIPOD_A = (0, 2, 4)
TRIPOD_B = (1, 3, 5)

# --- Link lengths, dissertation Appendix C (new feet and OptoForce sensors) [m] ---
COXA_LENGTH_M = 0.052
FEMUR_LENGTH_M = 0.0662
TIBIA_LENGTH_M = 0.13901

# --- Leg mounts: hexapod_ros phantomX.yaml COXA_TO_CENTER_X/Y and phantomX_model.xacro yaws ---
#: Coxa joint positions in the xy plane of {B} [m], order RR, RM, RF, LR, LM, LF.
COXA_MOUNT_XY_M = np.array(
    [
        [-0.120, -0.060],
        [0.000, -0.100],
        [0.120, -0.060],
        [-0.120, 0.060],
        [0.000, 0.100],
        [0.120, 0.060],
    ]
)
#: Mount yaw of each leg's neutral (coxa angle 0) direction about z of {B} [rad].
MOUNT_YAW_RAD = np.array(
    [-3 * np.pi / 4, -np.pi / 2, -np.pi / 4, 3 * np.pi / 4, np.pi / 2, np.pi / 4]
)
#: hexapod_ros INIT_COXA_ANGLE [rad] (phantomX.yaml); equals 90 deg - side * yaw, kept for
#: converting hexapod_ros local foot positions.
INIT_COXA_ANGLE_RAD = np.deg2rad([-45.0, 0.0, 45.0, -45.0, 0.0, 45.0])

#: Height of the IMU (origin of {B}) above the coxa-joint plane [m]: SPEC §2, from Table 6.3
#: h_d = 0.042 + 0.055 + 0.026 = 0.123 m.
IMU_ABOVE_COXA_PLANE_M = 0.026

# --- Initial foot positions, dissertation Appendix C (hexapod_ros local frame) [m] ---
INIT_FOOT_POS_X_M = np.array([-0.1004, 0.0, 0.1004, -0.1004, 0.0, 0.1004])
INIT_FOOT_POS_Y_M = np.array([0.1004, 0.142, 0.1004, 0.1004, 0.142, 0.1004])
INIT_FOOT_POS_Z_M = 0.055
#: Gait engine body heights (Appendix C): standing tests 0.042 m, walking tests 0.072 m.
STANDING_BODY_HEIGHT_M = 0.042
WALKING_BODY_HEIGHT_M = 0.072

# --- Servo mapping (SPEC §2; dissertation Appendix C, eq 4.1) ---
#: Servo offsets per joint [rad]: coxa 0, femur 13.09 deg, tibia -57.6 deg (Appendix C values,
#: the negatives of eq 4.1, subtracted from the joint angle).
SERVO_OFFSET_RAD = np.deg2rad([0.0, 13.09, -57.6])
#: AX-12A: 1023 ticks over 300 deg (SPEC §2; 0.29 deg/tick, ROBOTIS e-manual).
TICKS_PER_RAD = 1023.0 / np.deg2rad(300.0)
CENTER_TICK = 512
MIN_TICK = 0
MAX_TICK = 1023


def servo_side_sign() -> np.ndarray:
    """The tick sign of each of the 18 servos (leg-major), shape (18,)."""
    return np.repeat(SIDE_SIGN, JOINTS_PER_LEG)


def servo_offsets_rad() -> np.ndarray:
    """The servo offset of each of the 18 servos (leg-major) [rad], shape (18,)."""
    return np.tile(SERVO_OFFSET_RAD, N_LEGS)


def initial_foot_positions_body(body_height_gait_m: float = STANDING_BODY_HEIGHT_M) -> np.ndarray:
    """The gait engine's nominal foot positions in {B} [m], shape (6, 3).

    hexapod_ros places each foot at (INIT_FOOT_POS_X, INIT_FOOT_POS_Y) from its coxa joint in the
    leg's mirrored local frame and ``INIT_FOOT_POS_Z + body height`` below the coxa plane
    (ik.cpp). In {B}: x forward by INIT_FOOT_POS_X, outwards by INIT_FOOT_POS_Y, and
    z = -(IMU_ABOVE_COXA_PLANE + INIT_FOOT_POS_Z + body height). For the standing settings this
    is -0.123 m = -h_d (Table 6.3).
    """
    p = np.empty((N_LEGS, 3))
    p[:, 0] = COXA_MOUNT_XY_M[:, 0] + INIT_FOOT_POS_X_M
    p[:, 1] = COXA_MOUNT_XY_M[:, 1] + SIDE_SIGN * INIT_FOOT_POS_Y_M
    p[:, 2] = -(IMU_ABOVE_COXA_PLANE_M + INIT_FOOT_POS_Z_M + body_height_gait_m)
    return p
