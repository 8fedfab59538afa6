"""u2dmarkov.results: figures of results (the shared style, saving, the commands' plots).

It imports the layers below it (docs/architecture.md); the command line is above it.
"""
