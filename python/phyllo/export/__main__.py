"""``python -m phyllo.export ARGS`` (``phyllo export ARGS``): see
:func:`phyllo.export.main`."""

import sys

from phyllo.export import main

sys.exit(main())
