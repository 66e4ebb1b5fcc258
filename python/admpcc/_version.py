"""The package's version, in one place (``pyproject.toml`` holds the same for the wheel)."""

__version__ = "0.1.0"
