"""Errors raised on bad input: each names the problem in words a user can act on."""


class FemurbookError(ValueError):
    """Base class of every input error the package raises."""


class MechanismError(FemurbookError):
    """The structure can move without straining (an unconstrained or mechanism DOF)."""


class GeometryError(FemurbookError):
    """A surface or mesh that fails a check (not watertight, inverted, implausible size)."""


class ParameterError(FemurbookError):
    """Parameters that contradict each other (reversed zones, min >= max, ...)."""


class FactorisationError(FemurbookError):
    """The sparse factorisation of a stiffness matrix failed: the matrix is singular (a mechanism
    the checks before the solve did not catch) or every solver backend failed on it."""


class CheckpointError(FemurbookError):
    """A checkpoint that cannot be used: unreadable, corrupted, or from another model."""


class MissingLibraryError(FemurbookError):
    """A library the task at hand needs cannot be loaded (e.g. gmsh without the OpenGL client
    libraries its wheel links); the message names what to install."""


class StemSpecError(ParameterError):
    """A stem description (TOML) that cannot be used: unreadable, an unknown or missing key, a
    value of the wrong kind; the message names the file, the key and the fix."""
