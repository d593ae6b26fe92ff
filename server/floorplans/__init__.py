"""A level's floor-plan image and its placement by control points (docs/api.md#floor-plans)."""
