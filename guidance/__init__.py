"""Guidance layer of dngvf: surfaces, coordination graphs, formations and guiding vector fields.

Pure maths, no I/O, vectorized over robots with numpy.
"""

from .curves import AppendixACurve, C2Profile, Circle, Curve, HermiteCurve, Line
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
from .integrators import rk4_substeps
from .ptframe import PTFrameSurface, appendix_a_surface, appendix_b_surface
from .registry import SURFACES, check_all_surfaces
from .separation import SeparationParams, VerticalSeparation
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
    "SURFACES",
    "AppendixACurve",
    "AssumptionViolation",
    "C2Profile",
    "Circle",
    "CirclePath",
    "Curve",
    "Cylinder",
    "FieldTerms",
    "Formation",
    "FormationError",
    "Graph",
    "GraphError",
    "GuidanceError",
    "GuidanceTypeError",
    "GuidingField",
    "HermiteCurve",
    "Line",
    "NonFiniteError",
    "PTFrameSurface",
    "ParameterError",
    "Plane",
    "SeparationParams",
    "ShapeError",
    "SpanningTreeWarning",
    "Surface",
    "SurfaceCheck",
    "SurfaceCheckError",
    "Torus",
    "UnknownFieldError",
    "VerticalSeparation",
    "appendix_a_surface",
    "appendix_b_surface",
    "check_all_surfaces",
    "check_surface",
    "make_field",
    "rk4_substeps",
]
