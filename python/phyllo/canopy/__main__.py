"""``python -m phyllo.canopy ARGS`` (``phyllo canopy ARGS``): see
:func:`phyllo.canopy.main`."""

import sys

from phyllo.canopy import main

sys.exit(main())
