"""Scenarios, the simulation loop with swappable plants, metrics and the ``wingman`` CLI."""
