"""dexhier.render."""
