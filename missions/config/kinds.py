"""The choices the kinematic and flight schemas share: which guiding field, which coordination graph."""

from __future__ import annotations

from enum import Enum

import guidance as g

__all__ = ["FieldKind", "GraphKind"]


class FieldKind(Enum):
    """A guiding field by its ``guidance.make_field`` name."""

    GVF = "gvf"
    DGVF = "dgvf"
    NGVF = "ngvf"
    DNGVF = "dngvf"


class GraphKind(Enum):
    """A coordination graph of a team (``ring``: each robot talks to its two neighbours)."""

    RING = "ring"
    DIRECTED_RING = "directed-ring"
    COMPLETE = "complete"

    def build(self, n: int) -> g.Graph:
        """This graph over ``n`` robots."""
        if self is GraphKind.RING:
            return g.Graph.ring(n)
        if self is GraphKind.DIRECTED_RING:
            return g.Graph.ring(n, directed=True)
        return g.Graph.complete(n)
