"""The 3D world: the THEMIS-like vehicle in MuJoCo, its track drive, soil materials, terrain and the MuJoCo plant.
Imports :mod:`tracksim.core` (the plant protocol) and nothing above it."""
