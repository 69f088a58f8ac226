"""General geometry file formats: PLY, PCD, OBJ, STL, NPZ clouds, PNG, and the front door."""
