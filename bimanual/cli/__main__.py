"""``python -m bimanual.cli``: the ``bimanual`` command."""

from . import entry_point

entry_point()
