"""u2dmarkov.game."""
