"""``python -m phyllo.serve``: what ``phyllo serve`` runs."""

import sys

from phyllo.serve._cli import main

# Guarded: the solver's worker processes import this module again (spawn).
if __name__ == "__main__":
    sys.exit(main())
