"""u2dmarkov.results."""
