"""Command-line front end of ``spraysolver.analysis.convergence``.

    python postprocess/convergence.py DIR [--deterministic-order Q] [--half-width W]

is the same as ``spraysolver campaign report DIR``: it prints the error table and writes
``DIR/convergence.nc``, ``.csv`` and ``.png``. The analysis reads ``DIR/campaign.nc`` only.
"""

import sys

from spraysolver.analysis.convergence import main

if __name__ == "__main__":
    sys.exit(main())
