"""``python -m bimanual.cli``: the ``bimanual`` command."""

import sys

from . import main

try:
    status = main()
except KeyboardInterrupt:  # a Ctrl-C that came while main reported another one
    status = 130
sys.exit(status)
