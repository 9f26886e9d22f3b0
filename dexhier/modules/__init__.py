"""dexhier.modules."""
