"""Seeded synthetic overhead scenes with ground truth, for tests, benchmarks and demos.

- :mod:`nimblenav.scenes.arena`: controlled scenes (arena / maze floor, clutter, hard shadow).
- :mod:`nimblenav.scenes.roads`: aerial road scenes in the style of Massachusetts Roads tiles.
"""
