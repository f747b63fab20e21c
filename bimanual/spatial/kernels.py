"""The closed-chain kernels of a 3-D system compiled to C, cached on disk.

The derivatives of the full-coordinate problem (`bimanual.spatial.step`) spend their time in two
SX functions of the system: ``closed_chain_terms`` (``G_z``, ``G(0, x)``) and
``closed_chain_jacobian`` (``G_x``). Compiled by gcc they evaluate several times faster than in
CasADi's virtual machine; they are small (a few seconds of ``gcc -O1`` for two 7-joint arms), so
they are compiled when first needed, in the foreground, into
``<cache>/spatial_<key>.so`` (the cache folder of `bimanual.nlp_cache`), where the key hashes the
serialised functions, the CasADi version and the compiler flags. A library is loaded only when
it matches the checksum beside it. Without a C compiler or a writable cache the SX functions are
used as they are, with a warning in the log.

Compiled functions have no derivatives: they serve the hand-made Jacobians only, never a graph
that CasADi differentiates.
"""

from __future__ import annotations

import hashlib
import logging
import time

import casadi as ca

from ..nlp_cache import COMPILER_FLAGS, build_library, cache_dir, verified

logger = logging.getLogger(__name__)

_VERIFIED: set[str] = set()  # libraries checked in this process


def library_key(functions: tuple[ca.Function, ...]) -> str:
    digest = hashlib.sha256(ca.__version__.encode())
    digest.update(" ".join(COMPILER_FLAGS).encode())
    for function in functions:
        digest.update(function.serialize().encode())
    return digest.hexdigest()[:16]


def compiled(functions: tuple[ca.Function, ...]) -> tuple[ca.Function, ...] | None:
    """``functions`` loaded from their compiled library (compiled first if needed), or None
    when no library can be had (the reason is logged)."""
    key = library_key(functions)
    library = cache_dir() / f"spatial_{key}.so"
    if key not in _VERIFIED and not verified(library):
        started = time.perf_counter()
        try:
            library.parent.mkdir(parents=True, exist_ok=True)
            reason = build_library(functions, library, "the closed-chain kernels")
        except OSError as error:
            reason = str(error)
        names = ", ".join(f.name() for f in functions)
        if reason:
            logger.warning("%s not compiled (%s): uncompiled, slower", names, reason)
            return None
        logger.info("compiled %s in %.1f s", names, time.perf_counter() - started)
    _VERIFIED.add(key)
    return tuple(ca.external(f.name(), str(library)) for f in functions)
