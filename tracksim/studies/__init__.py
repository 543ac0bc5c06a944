"""Studies: the experiments tracksim ships, each one module that builds its scenarios, runs them and reports.

:mod:`.reproduce` — the paper's kinematic study (Table 3) and its reconstructions; :mod:`.characterize` — the 3D
vehicle's ICRs, slip and resistance on one material; :mod:`.validate` — the plant against closed forms and published
terramechanics (``tracksim validate``); :mod:`.field_check` — the paper's field trials (Tables 4–5) as draws from the
simulated spread. Imports execution, the scenario system and the layers below; only the CLI and tools import it.
"""

__all__ = ["characterize", "field_check", "reproduce", "validate"]
