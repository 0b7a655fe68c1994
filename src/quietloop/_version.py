"""The package version (a leaf, so that any layer may read it)."""

#: the package version (the same as pyproject.toml's)
__version__ = "0.2.0"
