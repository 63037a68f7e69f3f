"""``python -m phyllo.compare ARGS`` (``phyllo compare ARGS``): see
:func:`phyllo.compare._cli.main`."""

import sys

from phyllo.compare._cli import main

sys.exit(main())
