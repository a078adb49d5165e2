"""`python -m mptjax.cli` runs the command line (as the `mptjax` script does)."""

from mptjax.cli import run

run()
