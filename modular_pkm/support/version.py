"""The package version, in the lowest layer so every layer can stamp its outputs with it."""

__version__ = "0.1.0"
