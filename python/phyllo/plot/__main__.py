"""``python -m phyllo.plot KIND IN.json OUT.png``: see :func:`phyllo.plot.main`."""

import sys

from phyllo.plot import main

sys.exit(main())
