"""Data package: the shipped sweep files (read with importlib.resources)."""
