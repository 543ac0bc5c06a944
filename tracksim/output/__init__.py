"""How results leave a run: the Rerun recording (the only module that imports rerun), result files and plots.
Imports :mod:`tracksim.core` and :mod:`tracksim.physics`, nothing above."""
