"""The Dask worker plugin that ships compiled NLP libraries to the workers."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from distributed.diagnostics.plugin import WorkerPlugin

from ..nlp_cache import cache_dir, verified

SHIPPED: dict[str, str] = {}
"""NLP id -> library file name: the libraries a plugin has put into this process's cache.

A sweep's worker reads it before each case (`bimanual.sweeps.worker.run_group`): a case whose
NLP is listed solves compiled, any other without compiling (no worker ever runs gcc).
"""


def _write_atomically(path: Path, data: bytes) -> None:
    """``data`` to ``path`` through a temporary sibling of a unique name and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, name = tempfile.mkstemp(prefix=f".{path.name}.partial-", dir=path.parent)
    try:
        with os.fdopen(descriptor, "wb") as stream:
            stream.write(data)
        os.chmod(name, 0o644)  # as a file written directly (mkstemp makes it 0600)
        os.replace(name, path)
    finally:
        if os.path.exists(name):
            os.unlink(name)


class LibraryPlugin(WorkerPlugin):
    """A Dask worker plugin that puts compiled NLP libraries into the worker's cache folder.

    A ``casadi.external`` library pickles only as its path, so the file itself travels: the
    plugin holds ``{file name: bytes}`` (a library and its ``.sha256`` checksum, in that order)
    and writes each file that the worker lacks, on every worker present and on every worker
    that joins later. ``nlps`` maps the sweep's NLP ids to library file names; each library
    that then matches its checksum is entered in `SHIPPED`.
    """

    def __init__(self, libraries: dict[str, bytes], nlps: dict[str, str] | None = None):
        self.libraries = libraries
        self.nlps = dict(nlps or {})

    def setup(self, worker=None) -> None:
        folder = cache_dir()
        for name, data in self.libraries.items():
            path = folder / name
            if not path.is_file() or path.stat().st_size != len(data):
                _write_atomically(path, data)
        for nlp, name in self.nlps.items():
            if verified(folder / name):
                SHIPPED[nlp] = name
