"""Latest-only channel of a fixed-shape float64 array across processes.

One writer process publishes into a ``multiprocessing.shared_memory`` block; any
number of readers read the newest value. A sequence lock keeps reads consistent
without blocking the writer: the writer makes the counter odd, writes, then makes it
even; a reader retries while the counter is odd or changed during its copy.

Layout: ``int64[3]`` header ``(lock counter, source stamp ns, message seq)`` followed
by the array.
"""

from __future__ import annotations

import time
from multiprocessing import shared_memory

import numpy as np

from teleopit_teleop.channels import Stamped

_HEADER = 3


class ShmLatestArray:
    """Shared-memory latest-only array channel.

    Args:
        shape: Array shape.
        name: Shared memory name to attach to; ``None`` creates a new block.

    Example:
        >>> ch = ShmLatestArray((3,))
        >>> _ = ch.publish(np.ones(3), stamp_ns=5)
        >>> ShmLatestArray((3,), name=ch.name).read().seq
        1
        >>> ch.close(); ch.unlink()
    """

    def __init__(self, shape: tuple[int, ...], name: str | None = None) -> None:
        self.shape = tuple(int(s) for s in shape)
        size = (_HEADER + int(np.prod(self.shape))) * 8
        self._owner = name is None
        self._shm = shared_memory.SharedMemory(name=name, create=name is None, size=size if name is None else 0)
        buf = np.ndarray((_HEADER + int(np.prod(self.shape)),), dtype=np.int64, buffer=self._shm.buf)
        self._header = buf[:_HEADER]
        self._data = np.ndarray(self.shape, dtype=np.float64, buffer=self._shm.buf, offset=_HEADER * 8)
        if self._owner:
            self._header[:] = 0
        self.retries = 0

    @property
    def name(self) -> str:
        """Name to attach to from another process."""
        return self._shm.name

    def publish(self, value: np.ndarray, stamp_ns: int | None = None) -> int:
        """Write a new value (single writer only); returns its sequence number."""
        value = np.asarray(value, dtype=np.float64)
        if value.shape != self.shape:
            raise ValueError(f"ShmLatestArray.publish: shape {value.shape} != channel shape {self.shape}")
        lock = int(self._header[0])
        lock += lock % 2  # odd: a writer killed (or stopped and replaced) mid-write; start from even again
        seq = int(self._header[2]) + 1
        self._header[0] = lock + 1
        self._data[...] = value
        self._header[1] = time.monotonic_ns() if stamp_ns is None else int(stamp_ns)
        self._header[2] = seq
        self._header[0] = lock + 2
        return seq

    def read(self, max_retries: int = 1000) -> Stamped[np.ndarray] | None:
        """The newest value, or ``None`` before the first publish.

        Raises:
            TimeoutError: No consistent snapshot after ``max_retries`` attempts.
        """
        for attempt in range(max_retries):
            if attempt >= 4:
                time.sleep(0)  # let the writer finish (it may share our core)
            before = int(self._header[0])
            if before % 2:
                self.retries += 1
                continue
            data = self._data.copy()
            stamp, seq = int(self._header[1]), int(self._header[2])
            if int(self._header[0]) == before:
                return None if seq == 0 else Stamped(data, stamp, seq)
            self.retries += 1
        raise TimeoutError("ShmLatestArray.read: writer kept the channel busy")

    def close(self) -> None:
        """Detach from the block."""
        del self._header, self._data
        self._shm.close()

    def unlink(self) -> None:
        """Destroy the block (creator only)."""
        if self._owner:
            self._shm.unlink()


def stop_child(process, stop_flag: ShmLatestArray, timeout_s: float = 3.0) -> None:
    """Ask a child process to stop through its shared-memory flag, then make sure it is gone
    (terminate after ``timeout_s``, kill a second later)."""
    stop_flag.publish(np.ones(1))
    if process is None:
        return
    process.join(timeout_s)
    for end in (process.terminate, process.kill):
        if not process.is_alive():
            return
        end()
        process.join(1.0)
