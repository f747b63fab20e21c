"""The Dask worker plugin that ships compiled NLP libraries to the workers."""

from __future__ import annotations

import os
from pathlib import Path

from distributed.diagnostics.plugin import WorkerPlugin

from ..nlp_cache import cache_dir, verified

SHIPPED: dict[str, str] = {}
"""NLP id -> library file name: the libraries a plugin has put into this process's cache.

A sweep's worker reads it before each case (`bimanual.sweeps.worker.run_group`): a case whose
NLP is listed solves compiled, any other without compiling (no worker ever runs gcc).
"""


def _write_atomically(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    partial.write_bytes(data)
    partial.replace(path)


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
