"""Design exploration: sweeps, optimisation and sensitivity analysis over any config keys."""
