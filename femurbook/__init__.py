"""femurbook: the meso-scale structural optimisation of the femur, rebuilt step by step.

Bars stand for trabecular bone, flat shells for the cortex; the mechanostat rule
resizes them until the structure converges (Phillips, *Structural optimisation:
biomechanics of the femur*).
"""
from .errors import FactorisationError, FemurbookError, GeometryError, MechanismError, ParameterError
from .fe.structure import Result, Structure

__version__ = "0.7.0"
__all__ = ["Structure", "Result", "FemurbookError", "MechanismError", "GeometryError", "ParameterError",
           "FactorisationError"]
