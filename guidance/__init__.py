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
from .fields import FIELD_NAMES, FieldTerms, GuidingField, make_field
from .graph import Formation, Graph
from .surfaces import (
    CirclePath,
    Cylinder,
    Plane,
    Surface,
    SurfaceCheck,
    SurfaceCheckError,
    Torus,
    check_surface,
)

__all__ = [
    "FIELD_NAMES",
    "AssumptionViolation",
    "CirclePath",
    "Cylinder",
    "FieldTerms",
    "Formation",
    "FormationError",
    "Graph",
    "GraphError",
    "GuidanceError",
    "GuidanceTypeError",
    "GuidingField",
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
    "make_field",
]
