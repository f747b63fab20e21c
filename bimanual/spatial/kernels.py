"""The kernels of a 3-D system compiled to C, cached on disk.

The full-coordinate problem (`bimanual.spatial.step`) spends its time in the RK4 step of the
closed chain and its Jacobian, made of two SX functions of the system, ``closed_chain_terms``
(``G_z``, ``G(0, x)``) and ``closed_chain_jacobian`` (``G_x``), and of CasADi's sparse QR
solves. The 3-D interval model (`bimanual.spatial.interval`) compiles its step, its path
constraints and their Jacobians (MX functions calling those two, QR solves included) as one
library; the tests compile the two SX functions alone. Compiled by gcc they evaluate several
times faster than in CasADi's virtual machine; they are small (seconds of ``gcc -O1`` for two
7-joint arms), so they are compiled when first needed, in the foreground, into
``<cache>/spatial_<key>.so`` (the cache folder of `bimanual.nlp_cache`), where the key hashes the
serialised functions, the CasADi version and the compiler flags. A library is loaded only when
it matches the checksum beside it and its record is that of the key and the functions
(`bimanual.nlp_cache.load_library`); another is compiled again. Without a C compiler or a
writable cache the SX functions are used as they are, with a warning in the log.

Compiled functions have no derivatives: they serve the hand-made Jacobians only, never a graph
that CasADi differentiates.
"""

from __future__ import annotations

import hashlib
import logging
import time

import casadi as ca

from ..nlp_cache import COMPILER_FLAGS, build_library, cache_dir, library_record, load_library

logger = logging.getLogger(__name__)

_LOADED: dict[str, tuple[ca.Function, ...]] = {}  # libraries checked in this process


def library_key(functions: tuple[ca.Function, ...]) -> str:
    digest = hashlib.sha256(ca.__version__.encode())
    digest.update(" ".join(COMPILER_FLAGS).encode())
    for function in functions:
        digest.update(function.serialize().encode())
    return digest.hexdigest()[:16]


def compiled(
    functions: tuple[ca.Function, ...], what: str = "the closed-chain kernels"
) -> tuple[ca.Function, ...] | None:
    """``functions`` loaded from their compiled library (compiled first if needed), or None
    when no library can be had (the reason is logged)."""
    key = library_key(functions)
    library = cache_dir() / f"spatial_{key}.so"
    if str(library) in _LOADED:
        return _LOADED[str(library)]
    expected = library_record(functions, key)
    loaded, why = load_library(library, expected)
    names = ", ".join(f.name() for f in functions)
    if loaded is None:
        if why:
            logger.warning("refusing compiled library %s: %s; compiling it again", library, why)
        started = time.perf_counter()
        try:
            library.parent.mkdir(parents=True, exist_ok=True)
            reason = build_library(functions, library, what, key)
        except OSError as error:
            reason = str(error)
        if not reason:
            loaded, reason = load_library(library, expected)
        if loaded is None:
            logger.warning("%s not compiled (%s): uncompiled, slower", names, reason)
            return None
        logger.info("compiled %s in %.1f s", names, time.perf_counter() - started)
    _LOADED[str(library)] = loaded
    return loaded
