"""A thread-safe least-recently-used cache bounded in bytes, for the workbench's pictures.

Streamlit's ``st.cache_data`` / ``st.cache_resource`` bound a cache by its number of entries
only: 24 entries of a 40 MP photo's analysis are gigabytes, 24 of a 640x480 one a few
megabytes. This cache counts what its entries hold (:func:`sizeof`: every NumPy buffer,
``bytes`` and ``str`` reachable from the value) and drops the least recently used entries
when the total passes its budget. The libraries that bound a cache in bytes (``cachetools``'
``getsizeof=``) count each entry alone; here the entries share buffers (each stage's
analysis hands the arrays of the stage before it on, every entry of a photo holds the photo),
so a buffer is counted once however many entries hold it, and it is freed (as far as the
cache is concerned) when the last entry holding it goes.

:meth:`ByteLRU.get_or_compute` runs the computation outside the lock, once per key however
many threads ask for it at the same time (the others wait for it and take its value); a
computation that raises is not remembered: the next caller computes again, and no other
caller sees its exception. An entry that was evicted is computed again when asked for.
"""

from __future__ import annotations

import dataclasses
import threading
import types
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

__all__ = ["ByteLRU", "buffers", "cached", "sizeof"]

#: Values smaller than this are counted at this size (a dict entry, a small object).
_MIN_ENTRY_BYTES = 256


def _root(arr: np.ndarray) -> Any:
    """The object that owns ``arr``'s memory (the end of its chain of ``base``)."""
    while isinstance(arr, np.ndarray) and arr.base is not None:
        arr = arr.base
    return arr


def buffers(value: Any, *, _seen: set | None = None, _out: dict | None = None) -> dict:
    """The memory ``value`` holds: ``{id(owner): (owner, nbytes)}`` for every NumPy array
    (by the array that owns its memory: a view counts its base once), ``bytes``/``bytearray``
    and ``str`` reachable through tuples, lists, sets, dicts, dataclasses and objects'
    ``__dict__``/``__slots__``."""
    seen = set() if _seen is None else _seen
    out = {} if _out is None else _out
    stack = [value]
    while stack:
        v = stack.pop()
        if v is None or isinstance(v, (bool, int, float, complex)):
            continue
        if id(v) in seen:
            continue
        seen.add(id(v))
        if isinstance(v, np.ndarray):
            root = _root(v)
            if isinstance(root, np.ndarray):
                out.setdefault(id(root), (root, int(root.nbytes)))
            elif isinstance(root, (bytes, bytearray, memoryview)):
                out.setdefault(id(root), (root, int(memoryview(root).nbytes)))
            else:  # memory owned by something else (an mmap, a PIL image): count this view
                out.setdefault(id(v), (v, int(v.nbytes)))
            if v.dtype == object:
                stack.extend(v.ravel().tolist())
            continue
        if isinstance(v, (bytes, bytearray)):
            out.setdefault(id(v), (v, len(v)))
            continue
        if isinstance(v, str):
            out.setdefault(id(v), (v, len(v)))
            continue
        if isinstance(v, dict):
            stack.extend(v.keys())
            stack.extend(v.values())
            continue
        if isinstance(v, (tuple, list, set, frozenset)):
            stack.extend(v)
            continue
        if isinstance(v, (type, types.ModuleType, types.FunctionType, types.MethodType,
                          types.BuiltinFunctionType)):
            continue
        if isinstance(v, BaseException):
            stack.extend(v.args)
            continue
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            stack.extend(getattr(v, f.name, None) for f in dataclasses.fields(v))
        d = getattr(v, "__dict__", None)
        if isinstance(d, dict):
            stack.extend(d.values())
        for cls in type(v).__mro__:
            for slot in getattr(cls, "__slots__", ()):
                stack.append(getattr(v, slot, None))
    return out


def sizeof(value: Any) -> int:
    """Bytes ``value`` holds (:func:`buffers`, each buffer once)."""
    return sum(n for _, n in buffers(value).values())


@dataclasses.dataclass
class _Entry:
    value: Any
    owners: tuple[int, ...]   # ids of the buffers it holds (keys of ByteLRU._buffers)
    extra: int                # bytes counted for the entry itself


class ByteLRU:
    """A least-recently-used mapping whose entries hold at most ``max_bytes`` together.

    Every method takes one lock, so any number of threads may use one cache. A value larger
    than the whole budget is returned but not kept (the caller computes it again next time).

    Parameters
    ----------
    max_bytes : int
        The budget: the bytes of the buffers the entries hold, each buffer counted once.
    """

    def __init__(self, max_bytes: int):
        if int(max_bytes) <= 0:
            raise ValueError(f"max_bytes must be positive, got {max_bytes!r}")
        self.max_bytes = int(max_bytes)
        self._lock = threading.RLock()
        self._data: OrderedDict[Hashable, _Entry] = OrderedDict()
        self._buffers: dict[int, list] = {}   # id -> [owner, nbytes, entries holding it]
        self._bytes = 0
        self._inflight: dict[Hashable, threading.Event] = {}
        self.hits = self.misses = self.evictions = 0

    # --- reading -----------------------------------------------------------------------------
    def get(self, key: Hashable, default: Any = None) -> Any:
        with self._lock:
            e = self._data.get(key)
            if e is None:
                self.misses += 1
                return default
            self._data.move_to_end(key)
            self.hits += 1
            return e.value

    def __contains__(self, key: Hashable) -> bool:
        with self._lock:
            return key in self._data

    def __len__(self) -> int:
        with self._lock:
            return len(self._data)

    @property
    def nbytes(self) -> int:
        """Bytes held now (each buffer once, plus a small amount per entry)."""
        with self._lock:
            return self._bytes

    def keys(self) -> list:
        """The keys, least recently used first (a copy)."""
        with self._lock:
            return list(self._data)

    def stats(self) -> dict[str, int]:
        with self._lock:
            return {"entries": len(self._data), "bytes": self._bytes,
                    "max_bytes": self.max_bytes, "hits": self.hits, "misses": self.misses,
                    "evictions": self.evictions}

    # --- writing -----------------------------------------------------------------------------
    def put(self, key: Hashable, value: Any) -> bool:
        """Keep ``value`` under ``key`` (replacing what was there), dropping the least recently
        used entries until the budget holds. Returns False when ``value`` alone is larger than
        the budget (it is then not kept)."""
        found = buffers(value)   # outside the lock: walking a value takes a while
        with self._lock:
            self._remove(key)
            new = sum(n for i, (_, n) in found.items() if i not in self._buffers)
            extra = _MIN_ENTRY_BYTES
            if new + extra > self.max_bytes:
                return False
            for i, (owner, n) in found.items():
                b = self._buffers.get(i)
                if b is None:
                    self._buffers[i] = [owner, n, 1]
                    self._bytes += n
                else:
                    b[2] += 1
            self._bytes += extra
            self._data[key] = _Entry(value, tuple(found), extra)
            while self._bytes > self.max_bytes and len(self._data) > 1:
                old = next(iter(self._data))
                self._remove(old)
                self.evictions += 1
            return True

    def pop(self, key: Hashable, default: Any = None) -> Any:
        with self._lock:
            e = self._data.get(key)
            if e is None:
                return default
            self._remove(key)
            return e.value

    def clear(self) -> None:
        with self._lock:
            self._data.clear()
            self._buffers.clear()
            self._bytes = 0

    def resize(self, max_bytes: int) -> None:
        """A new budget (dropping the least recently used entries if it is smaller)."""
        if int(max_bytes) <= 0:
            raise ValueError(f"max_bytes must be positive, got {max_bytes!r}")
        with self._lock:
            self.max_bytes = int(max_bytes)
            while self._bytes > self.max_bytes and self._data:
                self._remove(next(iter(self._data)))
                self.evictions += 1

    def _remove(self, key: Hashable) -> None:
        e = self._data.pop(key, None)
        if e is None:
            return
        self._bytes -= e.extra
        for i in e.owners:
            b = self._buffers[i]
            b[2] -= 1
            if b[2] == 0:
                del self._buffers[i]
                self._bytes -= b[1]

    # --- computing ---------------------------------------------------------------------------
    def get_or_compute(self, key: Hashable, compute: Callable[[], Any], *,
                       keep: Callable[[Any], bool] | None = None) -> Any:
        """The value under ``key``, computed by ``compute()`` (outside the lock) when absent.

        While one thread computes a key, the others asking for it wait and take its value.
        When ``compute`` raises, nothing is kept and the exception goes to this caller only
        (a waiting thread computes again itself). ``keep(value)`` False: the value is
        returned but not kept (e.g. an outcome of an unexpected error, which must not be
        handed to another session)."""
        while True:
            with self._lock:
                e = self._data.get(key)
                if e is not None:
                    self._data.move_to_end(key)
                    self.hits += 1
                    return e.value
                wait = self._inflight.get(key)
                if wait is None:
                    self.misses += 1
                    done = self._inflight[key] = threading.Event()
                    break
            wait.wait()
        try:
            value = compute()
            if keep is None or keep(value):
                self.put(key, value)
            return value
        finally:
            with self._lock:
                self._inflight.pop(key, None)
            done.set()


def cached(cache: Callable[[], ByteLRU], namespace: str, *,
           keep: Callable[[Any], bool] | None = None):
    """Decorate ``fn(*args)`` (hashable arguments) to keep its results in ``cache()`` under
    ``(namespace, args)``."""
    import functools

    def wrap(fn):
        @functools.wraps(fn)
        def inner(*args):
            return cache().get_or_compute((namespace, *args), lambda: fn(*args), keep=keep)

        inner.uncached = fn
        return inner

    return wrap
