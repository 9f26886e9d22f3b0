"""dexhier.objectives."""
