"""mahru_gym: MAHRU-R walking (Hong et al. 2009 pattern generator) in MuJoCo + Gymnasium."""

__version__ = "0.1.0"
