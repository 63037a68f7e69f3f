"""``python -m phyllo.lut ARGS`` (``phyllo lut ARGS``): see
:func:`phyllo.lut._cli.main`."""

import sys

from phyllo.lut._cli import main

sys.exit(main())
