"""The numbers of a system as NLP parameters: symbols in the CasADi graph, values beside it.

Every number that describes an arm or the handle (joint placements, link masses, centres of mass
and inertias, the closed-form IK's link geometry, the handle's mass, inertia, width and palm
half-width, ``mu``, gravity, the weight share) enters the expression graph as a symbol of one
vector ``theta``; the values of a given system are a NumPy vector of the same layout. A graph
built once for a system then serves every system of the same *structure* with its own
``theta``, without being rebuilt or compiled again.

What stays in the graph as structure: joint types, axes and tree, the unrolled IK's branch and
steps, and the zero pattern of the *sparse* entries (rotations, centres of mass, inertias): an
entry with ``|value| <= ZERO`` is a structural zero, so that the graph keeps the sparsity of
aligned frames and diagonal inertias; in a rotation, an entry ``+-1`` (a quarter turn) is
structural too (the rest of its row and column is then zero). A system whose pattern differs
(a link whose centre of mass leaves its axis, a base turned off the quarter turns) has another
structure. *Dense* entries (translations, lengths, handle numbers) are symbols whatever their
value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

ZERO = 1e-12  # |value| at or below which a sparse entry is a structural zero


@dataclass
class ParameterTable:
    """Collects named numbers as symbols while a graph is built.

    ``add(name, value)`` returns an ``SX`` of ``value``'s shape whose entries are new symbols
    (or structural zeros, see the module docstring) and records their values in the same order.
    ``symbols`` and ``values`` are then the vector ``theta`` and its value for this system.
    """

    prefix: str = "theta"
    _symbols: list = field(default_factory=list)
    _values: list = field(default_factory=list)
    _names: list = field(default_factory=list)

    def add(self, name: str, value, sparse: bool = False, rotation: bool = False) -> ca.SX:
        """Symbols for ``value`` (scalar, vector or matrix), recorded under ``name``.

        ``sparse``: entries ``|v| <= ZERO`` are structural zeros; ``rotation`` (implies sparse):
        entries ``+-1`` are structural too.
        """
        sparse = sparse or rotation
        array = np.asarray(value, dtype=float)
        shape = array.shape if array.ndim == 2 else (array.size, 1)
        array = array.reshape(shape)
        out = ca.SX.zeros(*shape)
        for i in range(shape[0]):
            for j in range(shape[1]):
                if sparse and abs(array[i, j]) <= ZERO:
                    continue
                if rotation and abs(abs(array[i, j]) - 1.0) <= ZERO:
                    out[i, j] = float(np.sign(array[i, j]))
                    continue
                label = f"{self.prefix}_{name}" + (f"_{i}_{j}" if array.size > 1 else "")
                symbol = ca.SX.sym(label)
                out[i, j] = symbol
                self._symbols.append(symbol)
                self._values.append(float(array[i, j]))
                self._names.append(label)
        return out

    def add_symmetric(self, name: str, value) -> ca.SX:
        """Symbols for a symmetric 3x3 matrix: one per entry of its upper triangle (sparse)."""
        array = np.asarray(value, dtype=float)
        out = ca.SX.zeros(3, 3)
        for i in range(3):
            for j in range(i, 3):
                if abs(array[i, j]) <= ZERO:
                    continue
                entry = self.add(f"{name}_{i}{j}", array[i, j])
                out[i, j] = out[j, i] = entry
        return out

    @property
    def symbols(self) -> ca.SX:
        """The parameter vector ``theta`` (symbols), in the order of `add`."""
        return ca.vertcat(*self._symbols) if self._symbols else ca.SX(0, 1)

    @property
    def values(self) -> np.ndarray:
        """This system's value of ``theta``."""
        return np.array(self._values, dtype=float)

    @property
    def names(self) -> list[str]:
        return list(self._names)

    def __len__(self) -> int:
        return len(self._symbols)


def bind(function: ca.Function, values: np.ndarray, name: str | None = None) -> ca.Function:
    """``function`` with its last input, ``theta``, fixed to ``values`` (an ``SX`` function of
    the other inputs, the numbers folded into the graph)."""
    inputs = [
        ca.SX.sym(function.name_in(k), function.sparsity_in(k)) for k in range(function.n_in() - 1)
    ]
    outputs = function.call([*inputs, ca.DM(values)])
    return ca.Function(
        name or function.name(),
        inputs,
        outputs,
        [function.name_in(k) for k in range(function.n_in() - 1)],
        function.name_out(),
    )
