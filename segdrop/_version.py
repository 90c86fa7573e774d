"""The release number, in one place (the package metadata reads it; provenance records it)."""
__version__ = "0.2.0"
