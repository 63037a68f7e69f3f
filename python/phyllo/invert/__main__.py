"""``python -m phyllo.invert ARGS`` (``phyllo invert ARGS``): see
:func:`phyllo.invert._cli.main`."""

import sys

from phyllo.invert._cli import main

sys.exit(main())
