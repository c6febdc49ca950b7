"""Supervised grid-cell model (placeholder until issue 4 lands)."""
__version__ = "0.1.0"
