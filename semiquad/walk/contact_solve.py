"""The 7-DOF model's contact solve in the walk's inner loops: the one-state compiled solve without the argument checks.

:meth:`FloatingModel.solve <semiquad.model.floating.FloatingModel.solve>` checks and converts its
arguments and wraps the result on every call (~5 us, as much as the compiled code itself). The
walk's integrators call it some 10^4 times a step with arrays they made themselves, so
:class:`ContactSolve` calls the model's compiled library (:attr:`FloatingModel.compiled`) directly,
with the same parameter vector, and falls back to the model's methods where no compiled code is
available. Same numbers as the model's methods
(``tests/test_walk.py``).

Units: as eq. (23): X [m, rad], dX [m/s, rad/s], u [N m], accelerations [m/s^2, rad/s^2], forces [N].
"""

from __future__ import annotations

import weakref
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from semiquad.errors import ModelError
from semiquad.model.compiled import CompiledModel
from semiquad.model.floating import FloatingModel

Held = Literal["double", "hind", "front"]
MASK = {"double": 3, "hind": 1, "front": 2}  # the compiled solve's feet mask (1 hind, 2 front)


class ContactSolve:
    """The one-state contact solve of a :class:`FloatingModel` for the walk's loops."""

    def __init__(self, model: FloatingModel):
        self._model = weakref.ref(model)  # the fallback's; a weak reference keeps the cache from pinning it
        self._lib = model.compiled
        self._p = np.ascontiguousarray(model.params.vector(), dtype=np.float64)
        self._ptr = CompiledModel.pointer(self._p) if self._lib is not None else None

    def solve(
        self, X: NDArray[np.float64], dX: NDArray[np.float64], u: NDArray[np.float64], contact: Held
    ) -> NDArray[np.float64]:
        """[ddX (7), F_hind (2), F_front (2)] (11,) with the feet of ``contact`` held (eq. 23);
        X, dX (7,), u (4,) float64 arrays."""
        if self._lib is not None and self._ptr is not None:
            r = self._lib.solve(X, dX, u, self._ptr, MASK[contact])
            if r is not None:
                return r
        model = self._model()
        if model is None:
            raise ModelError("the contact solve's model: expected a live FloatingModel, found it garbage-collected")
        s = model.solve(X, dX, u, contact=contact)
        return np.concatenate([s.ddX, s.F_hind, s.F_front])


_solves: weakref.WeakKeyDictionary[FloatingModel, ContactSolve] = weakref.WeakKeyDictionary()


def contact_solve(model: FloatingModel) -> ContactSolve:
    """The :class:`ContactSolve` of a model, made once per model object."""
    p = _solves.get(model)
    if p is None:
        p = _solves[model] = ContactSolve(model)
    return p
