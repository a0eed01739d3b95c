"""Figures: ``plot`` (the states, the plane, the potential) and ``animate`` (GIFs)."""
