"""u2dmarkov.cli."""
