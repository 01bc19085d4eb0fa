"""Figures: kinematic experiments, flights and surface plans (matplotlib, no pyplot state)."""
