"""A file object for h5py's ``fileobj`` driver that orders writes so a killed writer leaves a
readable HDF5 file (used by piston_cli.io.h5md).

Crash safety (kill -9)
----------------------
Decision: no SWMR; ``libver=("earliest", "v110")`` (superblock v0: no "file open for writing"
flag) and ``File.flush()`` whenever ``flush_seconds`` of wall time have passed since the last
flush, on every status change, on truncate and on close - with the HDF5 file opened through
:class:`CommitFile`, a small file object (h5py ``fileobj`` driver) that ORDERS the writes.

Why, measured (``tests/test_h5md.py::test_every_prefix_of_the_write_sequence_is_readable``
records every write the library issues and reopens the file truncated after each one, which is
exactly what kill -9 can leave, since nothing that reached the kernel is lost):

* Plain h5py + flush is NOT safe: H5Fflush writes dirty metadata in address order and the
  superblock last, so for a few writes in every flush the object headers already carry the new
  extents while the chunk B-trees are old (the new samples read back as zeros), or they point to
  blocks past the end-of-allocation still stored in the superblock ("addr overflow": the dataset
  or /parameters cannot be read at all): 323 of 1319 write prefixes of a small-chunk test run.
* SWMR orders its writes safely, but needs a v3 superblock whose "open for writing" flag makes a
  plain ``h5py.File(path)`` refuse a killed writer's file ("file is already open for write (may
  use <h5clear file> ...)"), and SWMR is not meant for attribute changes during the run.
* :class:`CommitFile` keeps every write below the committed file size (the last consistent
  image) in memory and lets writes to new space (new chunks, index nodes, header continuations -
  unreachable from the committed image) go straight to disk.  After H5Fflush it writes the
  buffered ones in a safe order: superblock (end-of-allocation grows first), chunk-index nodes
  (parents before children), raw data and object headers (extents last), global heaps.  With
  it every write prefix keeps all samples of the previous flush readable and consistent
  (step = 0..n-1); extents of different observables may differ by one block, which
  :func:`read_run` trims.  ``truncate`` (resume) commits extents before index removal.
* Residual window, documented and tested: when a variable-length string attribute CHANGES
  (status, stop_reason, set_attrs), its new value is unreadable for the few writes between the
  /parameters header and the global heap; :func:`read_run` then returns that attribute as None.
  Datasets are never affected.
* Cost: appending a block of 10^4 samples of 12 observables ~1.7 ms; a flush ~1.6 ms
  (10^4-sample blocks, 2-core machine).  The 30 s default bounds what a killed run loses.
"""

from __future__ import annotations

import os

_STRUCT_SIGNATURES = (
    b"TREE", b"GCOL", b"HEAP", b"SNOD", b"FRHP", b"FHDB", b"FHIB", b"BTHD", b"BTIN", b"BTLF",
)


class CommitFile:
    """Binary file object for h5py's ``fileobj`` driver that orders writes for crash safety.

    Bytes below ``committed`` (the size of the file at the last :meth:`commit`) belong to the last
    consistent HDF5 image; writes there are kept in memory until :meth:`commit`, which is called
    right after ``H5Fflush`` and applies them in an order whose every prefix is again a readable
    image.  Writes at or past ``committed`` (new chunks, new B-tree nodes, header continuations)
    are not referenced by the committed image and go straight to the disk.  Commit order:

    1. the superblock (offset 0), if its end-of-allocation does not shrink: everything it may
       now cover is already on disk;
    2. signed index structures rewritten in place (chunk B-tree nodes, heaps), higher B-tree
       levels first so that a split child stays reachable until its parent points to the new
       sibling;
    3. everything else in the library's order: raw-data rewrites of partial chunks, then object
       headers (dataset extents) - an extent grows only after its chunks and index are on disk;
    4. the superblock if it shrinks, and the final truncation.
    """

    def __init__(self, path, create: bool, log: list | None = None) -> None:
        self.name = str(path)
        self._fh = open(path, "w+b" if create else "r+b", buffering=0)
        self._fd = self._fh.fileno()
        self._pos = 0
        self.committed = os.fstat(self._fd).st_size
        self._pending: list[tuple[int, bytes]] = []
        self._truncate_to: int | None = None
        self._log = log  # tests: every physical write/truncate, in order

    # -- the file-object protocol used by h5py
    def seekable(self) -> bool:
        return True

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = 0) -> int:
        if whence == 0:
            self._pos = offset
        elif whence == 1:
            self._pos += offset
        else:
            self._pos = self._size() + offset
        return self._pos

    def tell(self) -> int:
        return self._pos

    def _size(self) -> int:
        size = os.fstat(self._fd).st_size
        return self._truncate_to if self._truncate_to is not None else size

    def readinto(self, buf) -> int:
        mv = memoryview(buf).cast("B")
        off, n = self._pos, len(mv)
        data = bytearray(os.pread(self._fd, n, off))
        for p_off, p_data in self._pending:
            lo, hi = max(off, p_off), min(off + n, p_off + len(p_data))
            if lo < hi:
                if len(data) < hi - off:
                    data.extend(b"\0" * (hi - off - len(data)))
                data[lo - off : hi - off] = p_data[lo - p_off : hi - p_off]
        mv[: len(data)] = data
        self._pos += len(data)
        return len(data)

    def read(self, n: int = -1) -> bytes:
        if n is None or n < 0:
            n = max(0, self._size() - self._pos)
        buf = bytearray(n)
        k = self.readinto(buf)
        return bytes(buf[:k])

    def write(self, data) -> int:
        data = bytes(data)
        off, n = self._pos, len(data)
        cut = min(max(self.committed - off, 0), n)
        if cut:
            self._pending.append((off, data[:cut]))
        if cut < n:
            self._pwrite(data[cut:], off + cut)
        self._pos += n
        return n

    def truncate(self, size: int | None = None) -> int:
        size = self._pos if size is None else int(size)
        if size >= os.fstat(self._fd).st_size:
            self._ftruncate(size)
            self._truncate_to = None
        else:
            self._truncate_to = size
        return size

    def flush(self) -> None:
        pass

    # -- physical I/O
    def _pwrite(self, data: bytes, off: int) -> None:
        if self._log is not None:
            self._log.append(("w", off, data))
        os.pwrite(self._fd, data, off)

    def _ftruncate(self, size: int) -> None:
        if self._log is not None:
            self._log.append(("t", size, None))
        os.ftruncate(self._fd, size)

    @staticmethod
    def _eoa(superblock: bytes) -> int | None:
        # superblock version 0/1 with 8-byte addresses: end-of-file address at byte 40
        if len(superblock) >= 48 and superblock[:8] == b"\x89HDF\r\n\x1a\n" and superblock[8] in (0, 1):
            return int.from_bytes(superblock[40:48], "little")
        return None

    def commit(self, shrink: bool = False) -> None:
        """Apply the buffered in-place writes in crash-safe order (call right after H5Fflush).

        ``shrink=True`` (after datasets were made shorter) applies object headers and raw data
        before the index structures instead, so extents shrink before chunks leave the index.
        """
        pending, self._pending = self._pending, []
        sb_first, structs, others, sb_last = [], [], [], []
        old_sb = os.pread(self._fd, 48, 0)
        for off, data in pending:
            if off == 0:
                new_eoa, old_eoa = self._eoa(data), self._eoa(old_sb)
                shrinks = new_eoa is not None and old_eoa is not None and new_eoa < old_eoa
                (sb_last if shrinks else sb_first).append((off, data))
            elif data[:4] in _STRUCT_SIGNATURES:
                structs.append((off, data))
            else:
                others.append((off, data))
        # B-tree v1 node: "TREE", type, level; higher levels first (stable for equal levels)
        structs.sort(key=lambda w: -w[1][5] if w[1][:4] == b"TREE" and len(w[1]) > 5 else 0)
        # global heaps (variable-length strings) last: see "Crash safety" on attribute changes
        heaps = [w for w in structs if w[1][:4] == b"GCOL"]
        structs = [w for w in structs if w[1][:4] != b"GCOL"]
        middle = (others + structs if shrink else structs + others) + heaps
        for off, data in sb_first + middle + sb_last:
            self._pwrite(data, off)
        if self._truncate_to is not None:
            self._ftruncate(self._truncate_to)
            self._truncate_to = None
        self.committed = os.fstat(self._fd).st_size

    def close(self) -> None:
        if not self._fh.closed:
            self.commit()
            self._fh.close()

    @property
    def closed(self) -> bool:
        return self._fh.closed
