"""The experiments layer: sweeps of seeds × conditions (Ray Tune or sequential), aggregation over seeds (mean ± std,
Welch's t-test), the kinematic-vs-physics comparison, and the paper's tables, all reading run directories.

Modules keep heavy imports (torch, ray, matplotlib) inside the functions that need them where they are optional.
"""
