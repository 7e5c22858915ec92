"""survey stage."""
