"""u2dmarkov.util."""
