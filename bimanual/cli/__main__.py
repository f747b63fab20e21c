"""``python -m bimanual.cli``: the ``bimanual`` command."""

import sys

from . import main

sys.exit(main())
