"""Bounded in-process memo tables (least recently used out first).

Every cache rledctl keeps in a process is bounded; docs/architecture.md ("Caches") lists them
all with their bounds, and which of them are valid only while a file is unchanged. On disk
there is the one cache directory (:func:`rledctl.cache.cache_dir`: compiled code, export
builds, xacro expansions, the URDFs yourdfpy accepted; ``rledctl cache clear``).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

__all__ = ["LRUCache"]

V = TypeVar("V")


class LRUCache(Generic[V]):
    """A mapping of at most ``maxsize`` entries; the least recently used goes first.

    ``get_or_compute(key, compute)`` returns the stored value or stores ``compute()``.
    """

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError("LRUCache: maxsize must be ≥ 1")
        self.maxsize = int(maxsize)
        self._data: OrderedDict[Hashable, V] = OrderedDict()

    def __len__(self) -> int:
        return len(self._data)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._data

    def get(self, key: Hashable) -> V | None:
        """The value stored under ``key`` (now the most recently used), or None."""
        if key not in self._data:
            return None
        self._data.move_to_end(key)
        return self._data[key]

    def put(self, key: Hashable, value: V) -> V:
        """Store ``value`` under ``key``, dropping the least recently used beyond maxsize."""
        self._data[key] = value
        self._data.move_to_end(key)
        while len(self._data) > self.maxsize:
            self._data.popitem(last=False)
        return value

    def get_or_compute(self, key: Hashable, compute: Callable[[], V]) -> V:
        """The stored value of ``key``, or ``compute()`` stored under it."""
        if key in self._data:
            self._data.move_to_end(key)
            return self._data[key]
        return self.put(key, compute())

    def clear(self) -> None:
        self._data.clear()
