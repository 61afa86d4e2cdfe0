"""The Cartesian impedance law (eq. 2) and the cell's safety limits around it."""
