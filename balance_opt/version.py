"""The toolkit's version (part of every task's store key)."""

__version__ = "0.1.0"
