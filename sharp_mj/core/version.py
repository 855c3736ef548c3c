"""The package's version (the one in ``pyproject.toml``), where every stage can read it."""

__version__ = "0.1.0"
