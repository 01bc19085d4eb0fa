"""Exceptions raised by the guidance layer.

Every error subclasses a built-in (``ValueError`` or ``TypeError``) so callers can catch either the
specific class or the built-in one. Messages name the offending argument and, where relevant, its
shape or the entries at fault.
"""

from __future__ import annotations


class GuidanceError(Exception):
    """Base of every guidance-layer error."""


class ShapeError(GuidanceError, ValueError):
    """An array argument has the wrong shape."""


class NonFiniteError(GuidanceError, ValueError):
    """An array argument holds NaN or infinity."""


class ParameterError(GuidanceError, ValueError):
    """A scalar or vector parameter is out of its allowed range (e.g. a non-positive gain)."""


class FormationError(GuidanceError, ValueError):
    """Desired-difference matrices violate (4a)-(4c) of the paper or do not match the graph."""


class GraphError(GuidanceError, ValueError):
    """An adjacency matrix or edge list is malformed, or lacks a directed spanning tree."""


class AssumptionViolation(GuidanceError, ValueError):
    """A surface violates Assumption 1 (the propagation term vanishes) at the given state."""


class UnknownFieldError(GuidanceError, ValueError):
    """``make_field`` was given a name it does not know."""


class GuidanceTypeError(GuidanceError, TypeError):
    """An argument has the wrong type (e.g. a surface without ``f``/``jacobian``)."""


class SpanningTreeWarning(UserWarning):
    """The coordination graph has no directed spanning tree: consensus cannot be reached."""
