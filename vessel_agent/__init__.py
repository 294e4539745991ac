"""One vessel's decision making: the finite control set, the cost, the CAS and the formation."""
