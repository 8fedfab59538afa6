"""u2dmarkov.markov."""
