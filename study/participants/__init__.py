"""participants stage."""
