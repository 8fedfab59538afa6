"""u2dmarkov.runs."""
