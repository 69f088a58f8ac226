"""Procedural rooms drawn from a seed: recipes, layout, fittings, furnishings, ground truth."""
