"""Guidance layer of dngvf: surfaces, coordination graphs, formations and guiding vector fields.

Pure maths, no I/O, vectorized over robots with numpy.
"""

from .errors import (
    AssumptionViolation,
    FormationError,
    GraphError,
    GuidanceError,
    GuidanceTypeError,
    NonFiniteError,
    ParameterError,
    ShapeError,
    SpanningTreeWarning,
    UnknownFieldError,
)
from .surfaces import Cylinder, Plane, Surface, SurfaceCheck, SurfaceCheckError, Torus, check_surface

__all__ = [
    "AssumptionViolation",
    "Cylinder",
    "FormationError",
    "GraphError",
    "GuidanceError",
    "GuidanceTypeError",
    "NonFiniteError",
    "ParameterError",
    "Plane",
    "ShapeError",
    "SpanningTreeWarning",
    "Surface",
    "SurfaceCheck",
    "SurfaceCheckError",
    "Torus",
    "UnknownFieldError",
    "check_surface",
]
