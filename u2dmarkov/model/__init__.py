"""u2dmarkov.model."""
