"""Environments and simulators: simulated RGB-D scans (MuJoCo) now, gymnasium envs later.

This layer may import MuJoCo (lazily, inside the functions that need it); the core layers
(geometry, scenes, descriptors) never do.
"""
