"""Data package: the THEMIS-like vehicle model (parameters, their derivation, the generated MJCF)."""
