"""Scene objects of the training interactions (tables, shelves, hooks, taps, seats) and anchors."""
