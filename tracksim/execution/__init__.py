"""Execution: how the runs of a loaded scenario are carried out and where their results go.

:mod:`.runner` runs every selected controller × k runs of one scenario (one task per run, results written as each
finishes, failures isolated, Ctrl-C keeping what finished); :mod:`.pool` spreads tasks over worker processes or a
Ray cluster with the same results for any number of workers; :mod:`.sweep` runs a grid of scenario variants (a
sweep file) and :mod:`.sweep_results` writes and reads its per-cell tables. Imports the scenario system and the
layers below it; the studies and the CLI import it.
"""

__all__ = ["pool", "runner", "sweep", "sweep_results"]
