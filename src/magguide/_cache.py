"""A small least-recently-used memo for results that are immutable and costly to rebuild.

Used for designs, plant models, mass segments and scenarios: a warm process that simulates
the same car again skips their construction (measured in ``benchmarks/bench_simulate.py``).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

T = TypeVar("T")


class Memo(Generic[T]):
    """``get(key, make)``: the value made for ``key`` before, or ``make()`` kept for next time.

    Examples
    --------
    >>> m = Memo(2)
    >>> m.get("a", lambda: [1]) is m.get("a", lambda: [2])
    True
    """

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: OrderedDict[Hashable, T] = OrderedDict()

    def get(self, key: Hashable, make: Callable[[], T]) -> T:
        """The value for ``key``, made (and kept, dropping the least recently used) if new."""
        try:
            value = self._items[key]
        except KeyError:
            value = self._items[key] = make()
            if len(self._items) > self.size:
                self._items.popitem(last=False)
            return value
        self._items.move_to_end(key)
        return value

    def put(self, key: Hashable, value: T) -> None:
        """Replace the value kept for ``key``."""
        self._items[key] = value

    def clear(self) -> None:
        """Forget everything."""
        self._items.clear()
