"""The world the vessels live in: the plant, the obstacles and the clock."""

import fleet  # noqa: F401  (first, so that numpy's CPU dispatch is set before numpy loads)
