"""The one base of every error in what a user gave: a file, an argument, the environment.

The command line prints such an error as one line naming what is wrong and exits 2; any other
exception is a bug (a traceback and a request to report it). Each error keeps its older base
as well (``ValueError``, ``RuntimeError``), so code that caught those still does.
"""


class UserError(Exception):
    """An error in what the user gave; its message names the file, line or setting at fault."""
