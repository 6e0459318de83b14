"""The package's version, importable by every floor without loading the package's API."""

__version__ = "0.1.0"
