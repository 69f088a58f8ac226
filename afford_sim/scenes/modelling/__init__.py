"""Solid modelling: watertight primitives and booleans, cross-sections, plane polygons, overlaps."""
