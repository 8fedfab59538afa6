"""The package version, in the lowest layer so that any layer can name it (the package
root re-exports it; setuptools reads it from here without importing anything)."""

__version__ = "0.2.0.dev0"
