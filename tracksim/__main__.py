"""``python -m tracksim``: the same command line as ``tracksim`` (see :mod:`tracksim.cli`)."""

from __future__ import annotations

import sys

from tracksim.cli import main

if __name__ == "__main__":
    sys.exit(main())
