"""`python -m mptjax.cli` runs the command line (as the `mptjax` script does)."""

import sys

from mptjax.cli import main

sys.exit(main())
