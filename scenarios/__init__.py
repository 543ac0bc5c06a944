"""The shipped scenario files (``*.toml``), installed as the data package ``tracksim.scenarios``.

Read them through :func:`tracksim.scenario.shipped_scenarios` (``importlib.resources``), which finds them
in the repository (editable install) and in an installed wheel alike.
"""
