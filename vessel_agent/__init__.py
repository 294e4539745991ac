"""One vessel's decision making: the finite control set, the cost, the CAS and the formation."""

import fleet  # noqa: F401  (first, so that numpy's CPU dispatch is set before numpy loads)
