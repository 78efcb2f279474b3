"""Layering: the pattern generator is usable without MuJoCo and Pinocchio."""

from __future__ import annotations

import subprocess
import sys


def test_walking_package_imports_neither_mujoco_nor_pinocchio():
    code = (
        "import sys, mahru_gym.walking, mahru_gym.walking.cli, mahru_gym.walking.preview;"
        # gymnasium is allowed: `import mahru_gym` registers the env ids (strings only)
        "bad = [m for m in ('mujoco', 'pinocchio', 'torch') if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_controllers_import_no_simulator():
    """The IK, the feed-forward and the walking controller work on the Pinocchio model alone:
    importing them (and the robot's names) does not import MuJoCo."""
    code = (
        "import sys, mahru_gym.control.ik, mahru_gym.control.walker, mahru_gym.control.residual,"
        " mahru_gym.control.feedforward, mahru_gym.robot;"
        "bad = [m for m in ('mujoco', 'torch') if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
