"""A memo of results computed from content, for long-lived processes applying one map many times.

A batch worker applies the same extrusion map to thousands of meshes; each apply would decode the
map file, bake its fallback images and encode three PNGs again (most of an apply's time). Those
results are pure functions of their inputs' *content*, so they are kept here under a digest of that
content: the bytes of a file, the pixels of an array (with its dtype and shape), the parameters.
Never under an object's identity, a path or a modification time: an array changed in place, or a
file rewritten at the same path, digests differently and is computed afresh.

The memo is one LRU (least recently used first out) shared by every kind of result, holding at
most :data:`MEMO_BYTES` (or ``EXTRUTOOL_MEMO_MB`` mebibytes from the environment; ``0`` turns
it off). What it holds is the caller's to protect: values are immutable (bytes), or arrays stored
read-only of which callers hand out copies, so nothing a caller does to a result reaches the next.
"""

from __future__ import annotations

import hashlib
import os
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import TypeVar

import numpy as np

#: The most the memo holds, in bytes, when ``EXTRUTOOL_MEMO_MB`` does not say otherwise: a
#: 512² map file's decoded arrays and the map's three PNGs take some 6 MiB, so a worker going
#: through ten maps in turn keeps them all.
MEMO_BYTES = 64 << 20
#: The environment variable giving the memo's budget in mebibytes (``0``: no memo).
MEMO_ENV = "EXTRUTOOL_MEMO_MB"
#: What each entry costs beyond its value's bytes (its key, the LRU's bookkeeping), so that many
#: small entries count too.
ENTRY_OVERHEAD = 256

T = TypeVar("T")


def memo_budget() -> int:
    """The memo's budget in bytes now: ``EXTRUTOOL_MEMO_MB`` when set (read on every use, so a
    test or a memory-sensitive caller can change it at any time), else :data:`MEMO_BYTES`."""
    text = os.environ.get(MEMO_ENV, "").strip()
    if not text:
        return MEMO_BYTES
    try:
        mebibytes = float(text)
    except ValueError:
        return MEMO_BYTES  # a typo must not turn a worker's memory use unbounded or off silently
    return max(0, int(mebibytes * (1 << 20)))


class UnkeyableContent(TypeError):
    """A part :func:`content_key` cannot digest faithfully: its result is computed, not memoised."""


def content_key(kind: str, *parts: object) -> bytes:
    """A digest of ``kind`` and ``parts``: arrays by dtype, shape and bytes; bytes and strings by
    length and content; numbers, booleans and None by type and ``repr`` (exact for them); tuples
    part by part. BLAKE2b, so that no two contents can be made to share a key. Anything else is
    :class:`UnkeyableContent`: a ``repr`` may leave content out (numpy's elides long arrays)."""
    digest = hashlib.blake2b(kind.encode("utf-8"), digest_size=32)
    _digest_parts(digest, parts)
    return digest.digest()


def _digest_parts(digest: hashlib.blake2b, parts: tuple[object, ...]) -> None:
    for part in parts:
        if isinstance(part, np.ndarray):
            if part.dtype.hasobject:
                raise UnkeyableContent("an array of Python objects")
            digest.update(f"\0array {part.dtype.str} {part.shape}\0".encode("ascii"))
            digest.update(np.ascontiguousarray(part).reshape(-1).view(np.uint8))  # in place, any dtype
        elif isinstance(part, (bytes, bytearray, memoryview)):
            data = memoryview(part).cast("B")
            digest.update(f"\0bytes {len(data)}\0".encode("ascii"))
            digest.update(data)
        elif isinstance(part, str):
            text = part.encode("utf-8")
            digest.update(f"\0str {len(text)}\0".encode("ascii"))
            digest.update(text)
        elif isinstance(part, tuple):
            digest.update(f"\0tuple {len(part)}\0".encode("ascii"))
            _digest_parts(digest, part)
        elif part is None or isinstance(part, (bool, int, float, np.bool_, np.number)):
            text = f"{type(part).__qualname__} {part!r}".encode("ascii", "backslashreplace")
            digest.update(f"\0scalar {len(text)}\0".encode("ascii"))
            digest.update(text)
        else:
            raise UnkeyableContent(f"cannot digest a {type(part).__qualname__}")


def frozen_array(array: np.ndarray) -> np.ndarray:
    """``array`` made read-only, for storing: a caller that forgot to copy fails loudly instead
    of changing what the next caller gets."""
    array.flags.writeable = False
    return array


class ContentMemo:
    """An LRU of values by content key, within a byte budget; safe to use from several threads
    (a value is computed outside the lock, so two threads may both compute one: the same value)."""

    def __init__(self) -> None:
        self._entries: OrderedDict[bytes, tuple[object, int]] = OrderedDict()
        self._held = 0
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: bytes) -> object | None:
        with self._lock:
            entry = self._entries.get(key)
            if entry is None:
                self.misses += 1
                return None
            self._entries.move_to_end(key)
            self.hits += 1
            return entry[0]

    def put(self, key: bytes, value: object, size: int) -> None:
        """Hold ``value`` (``size`` bytes) under ``key``, dropping the least recently used entries
        to stay within the budget; a value larger than the whole budget is not held."""
        budget = memo_budget()
        cost = size + ENTRY_OVERHEAD
        with self._lock:
            if key in self._entries:
                self._held -= self._entries.pop(key)[1]
            if cost <= budget:
                self._entries[key] = (value, cost)
                self._held += cost
            self._trim(budget)

    def _trim(self, budget: int) -> None:
        while self._held > budget and self._entries:
            _, (_, cost) = self._entries.popitem(last=False)
            self._held -= cost

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
            self._held = 0
            self.hits = self.misses = 0

    @property
    def held_bytes(self) -> int:
        """What the entries cost now (their values' bytes and :data:`ENTRY_OVERHEAD` each)."""
        return self._held

    def __len__(self) -> int:
        return len(self._entries)


MEMO = ContentMemo()


def enabled() -> bool:
    """Whether results are memoised now (``EXTRUTOOL_MEMO_MB=0`` turns the memo off)."""
    return memo_budget() > 0


def remembered(
    kind: str,
    parts: tuple[object, ...],
    compute: Callable[[], T],
    *,
    size: Callable[[T], int],
) -> T:
    """``compute()``, or what an earlier call with the same content (``kind`` and ``parts``, as
    :func:`content_key` digests them) gave; ``size`` says what a value costs. For immutable
    values (bytes, frozen records of them): a mutable one would be shared by every caller. With
    the memo off, or parts it cannot digest, only ``compute()``."""
    if not enabled():
        return compute()
    try:
        key = content_key(kind, *parts)
    except UnkeyableContent:
        return compute()
    held = MEMO.get(key)
    if held is not None:
        return held  # type: ignore[return-value]
    value = compute()
    MEMO.put(key, value, size(value))
    return value


def clear_caches() -> None:
    """Forget every memoised result (for tests, and for callers that need the memory back); the
    memo fills again as results are computed."""
    MEMO.clear()
