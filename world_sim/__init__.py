"""The world the vessels live in: the plant, the obstacles and the clock."""
