"""The vehicle models (``themis/params.toml`` and its derivation), installed as the data package ``tracksim.models``.

Read them through ``tracksim.physics.vehicle.MODEL_DIR`` (``importlib.resources``), which finds them in the repository
(editable install) and in an installed wheel alike.
"""
