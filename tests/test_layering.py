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
