"""Nothing above the servo interface imports PyBullet: the controller must drive the real robot."""

import subprocess
import sys

ABOVE_THE_INTERFACE = [
    "hexapod_gym.robot.geometry",
    "hexapod_gym.robot.kinematics",
    "hexapod_gym.robot.servo_map",
    "hexapod_gym.robot.ax12",
    "hexapod_gym.backends.base",
    "hexapod_gym.backends.sensors",
    "hexapod_gym.control",
    "hexapod_gym.control.posture_controller",
    "hexapod_gym.metrics",
]


def test_controller_side_modules_do_not_import_pybullet():
    code = (
        "import importlib, sys\n"
        f"for m in {ABOVE_THE_INTERFACE!r}: importlib.import_module(m)\n"
        "bad = [m for m in sys.modules if m.split('.')[0] == 'pybullet']\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
