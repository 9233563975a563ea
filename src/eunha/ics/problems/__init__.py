"""Built-in test problems (initial conditions generated from the parameter file)."""
