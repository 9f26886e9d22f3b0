"""dexhier.envs."""
