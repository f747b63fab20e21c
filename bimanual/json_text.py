"""JSON the toolkit writes: NaN and infinity as ``null``, NumPy values as plain numbers."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def jsonable(value: Any) -> Any:
    """``value`` with NaN and infinity (invalid JSON) as ``None``, NumPy scalars and arrays as
    Python numbers and lists, tuples as lists: the one JSON sanitiser of the toolkit."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def json_text(data: Any) -> str:
    """``data`` as indented JSON text (`jsonable` first; never ``NaN``), with a final newline."""
    return json.dumps(jsonable(data), indent=2, allow_nan=False, default=str) + "\n"
