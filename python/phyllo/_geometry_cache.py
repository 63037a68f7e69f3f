"""Prepared exact-solver geometries kept for reuse (:func:`phyllo.prepare`): a leaf
that differs from a kept one only in its absorbers and thicknesses is solved on it."""

from __future__ import annotations

import collections
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

from phyllo import _phyllo
from phyllo.spectrophotometer import Prepared, prepare

#: The leaf keys that change only absorption (contents and thicknesses): leaves
#: differing in nothing else share a prepared geometry.
_ABSORPTION_ONLY = (
    "thickness_m",
    "chlorophyll_ug_cm2",
    "carotenoids_ug_cm2",
    "palisade_pigment_fraction",
    "palisade_water_fraction",
)


def geometry_key(leaf: _phyllo.Leaf) -> tuple:
    """What of ``leaf`` its prepared geometry depends on (its model, indices, lobes
    and flags): every key but the concentrations and thicknesses."""
    return tuple(
        (k, v)
        for k, v in sorted(leaf.to_dict().items())
        if not k.endswith("_g_cm3")
        and k not in _ABSORPTION_ONLY
        and k != "mesophyll_thickness_cm"
    )


class GeometryCache:
    """Prepared geometries by (geometry of the leaf, instrument, wavelengths); the
    last ``size`` used (each holds tens of MB). Safe to share between threads."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: collections.OrderedDict[Any, Prepared] = collections.OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._items)

    def kept(self) -> list[Prepared]:
        """The geometries kept, the most recently used last."""
        with self._lock:
            return list(self._items.values())

    def clear(self) -> None:
        with self._lock:
            self._items.clear()

    def get(self, leaf: _phyllo.Leaf, settings: Mapping[str, Any], w: Any) -> Prepared:
        """The geometry of ``leaf`` prepared with ``settings`` (:func:`prepare`'s
        arguments) at wavelengths ``w`` (an array, or anything :func:`prepare`
        reads), kept or prepared now."""
        wkey = w.tobytes() if isinstance(w, np.ndarray) else repr(w)
        key = (geometry_key(leaf), tuple(sorted(settings.items())), wkey)
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        p = prepare(leaf, wavelengths_nm=w, **settings)
        with self._lock:
            self._items[key] = p
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return p
