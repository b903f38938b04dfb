"""fmg-twin: a simulation-first digital twin for force-myography arm-pose estimation."""

__version__ = "0.1.0"
