"""mahru_gym: MAHRU-R walking (Hong et al. 2009 pattern generator) in MuJoCo + Gymnasium."""

__version__ = "0.1.0"

from mahru_gym.registration import register_envs as _register_envs

_register_envs()  # gymnasium ids only: MuJoCo and Pinocchio load when an env is made
