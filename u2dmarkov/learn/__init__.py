"""u2dmarkov.learn."""
