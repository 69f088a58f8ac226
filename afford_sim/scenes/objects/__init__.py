"""The object library: query objects by name, their table of materials and extents, their parts."""
