"""The workspace of a run: named float blocks in ``w``, int blocks and scalars in ``iw``.

Python side (not a kernel). Packers declare what they need::

    lay = Layout()
    lay.block("CX", m)                 # m zeros
    lay.block("KZ", K)                 # initial values
    lay.iblock("FIL", force_idx)
    lay.set("NV", nv)                  # an iw scalar
    lay.sc("DT", 1e-4)                 # a float of the SC block
    lay.ptr("C_M", data.M)             # the address of an external float64 buffer
    w, iw = lay.build()

Every block of :data:`slots.WBLOCKS` exists in the built arrays (undeclared ones
empty), each followed by one guard slot, so a kernel never reads another block by
running past an empty one.
"""

from __future__ import annotations

import numpy as np

from . import slots as s
from .jit import address

#: the slot names as sets (membership in the tuples of :mod:`.slots` is a linear search)
_WNAMES = frozenset(s.WBLOCKS)
_INAMES = frozenset(s.IBLOCKS)
_SNAMES = frozenset(s.SCALARS)
_SCNAMES = frozenset(s.SC)


class Layout:
    """Blocks, scalars and addresses of one workspace; :meth:`build` makes (w, iw)."""

    def __init__(self):
        self._w: dict[str, np.ndarray] = {}
        self._i: dict[str, np.ndarray] = {}
        self._scal: dict[str, int] = {}
        self._sc: dict[str, float] = {}
        self._ptr: dict[str, np.ndarray] = {}
        self.off: dict[str, int] = {}
        self.ioff: dict[str, int] = {}
        self._profiles: list = []
        self.w: np.ndarray | None = None
        self.iw: np.ndarray | None = None

    # ------------------------------------------------------------ declaring
    def block(self, name: str, values) -> None:
        """A float block: ``values`` (array-like, flattened in C order) or a size."""
        if name not in _WNAMES:
            raise KeyError(f"unknown workspace block {name!r}")
        if isinstance(values, int | np.integer):
            a = np.zeros(int(values))
        else:
            a = np.asarray(values, dtype=float).ravel()
        self._w[name] = a

    def iblock(self, name: str, values) -> None:
        """An int block inside iw."""
        if name not in _INAMES:
            raise KeyError(f"unknown int block {name!r}")
        self._i[name] = np.asarray(values, dtype=np.int64).ravel()

    def set(self, name: str, value: int) -> None:
        """An integer scalar of iw."""
        if name not in _SNAMES:
            raise KeyError(f"unknown iw scalar {name!r}")
        self._scal[name] = int(value)

    def sc(self, name: str, value: float) -> None:
        """A float scalar of the SC block."""
        if name not in _SCNAMES:
            raise KeyError(f"unknown SC scalar {name!r}")
        self._sc[name] = float(value)

    def ptr(self, name: str, array: np.ndarray) -> None:
        """The address of an external float64 buffer (kept alive by this layout)."""
        s.ptr_slot(name)  # KeyError if unknown
        self._ptr[name] = array

    def profile(self, p) -> int:
        """The id of profile p in this workspace's program block (compiled at build)."""
        for i, q in enumerate(self._profiles):
            if q is p:
                return i
        self._profiles.append(p)
        return len(self._profiles) - 1

    def declared(self, name: str) -> np.ndarray | None:
        """The values a float block was declared with (None if undeclared)."""
        return self._w.get(name)

    def size(self, name: str) -> int:
        """Declared size of a float block (0 if undeclared)."""
        a = self._w.get(name)
        return 0 if a is None else a.size

    # ------------------------------------------------------------ building
    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """The workspace w (float64) and the int table iw (int64).

        Raises NotImplementedError for a profile type without a program.
        """
        if self._profiles:
            from .profiles import compile_profiles

            prog, entries, depth = compile_profiles(self._profiles)
            self.block("PROG", prog)
            self.iblock("PENTRY", entries)
            self.block("PSTK", 3 * depth)
            self.set("NPROF", len(self._profiles))
            self.set("PSTACK", depth)
        sc = np.zeros(s.N_SC)
        for k, v in self._sc.items():
            sc[getattr(s, "S_" + k)] = v
        self._w["SC"] = sc
        off, ioff, n_w, iw0 = _plan(tuple((k, a.size) for k, a in self._w.items()),
                                    tuple((k, a.size) for k, a in self._i.items()))
        self.off, self.ioff = dict(off), dict(ioff)
        w = np.zeros(n_w)
        for name, a in self._w.items():
            o = off[name]
            w[o:o + a.size] = a
        iw = iw0.copy()
        for name, ai in self._i.items():
            o = ioff[name]
            iw[o:o + ai.size] = ai
        for name, v in self._scal.items():
            iw[getattr(s, name)] = v
        for name, a in self._ptr.items():
            iw[s.ptr_slot(name)] = address(a)
        self.w, self.iw = w, iw
        return w, iw

    def view(self, name: str) -> np.ndarray:
        """The numpy view of a float block of the built w."""
        o = self.off[name]
        assert self.w is not None, "Layout.build() first"
        return self.w[o:o + self.size(name)]

    def ints(self, name: str) -> np.ndarray:
        """The numpy view of an int block of the built iw."""
        o = self.ioff[name]
        assert self.iw is not None, "Layout.build() first"
        return self.iw[o:o + self._i[name].size] if name in self._i else self.iw[o:o]

    def buffers(self) -> dict[str, np.ndarray]:
        """The external buffers by pointer name."""
        return dict(self._ptr)


#: plans kept by :func:`_plan` (the distinct block-size sets of a process are few: one
#: per kind of part and run shape; beyond this the oldest is dropped)
PLAN_ENTRIES = 256
_PLANS: dict[tuple, tuple[dict[str, int], dict[str, int], int, np.ndarray]] = {}


def _plan(wsizes: tuple[tuple[str, int], ...], isizes: tuple[tuple[str, int], ...]
          ) -> tuple[dict[str, int], dict[str, int], int, np.ndarray]:
    """Where every block goes, from the declared blocks' sizes alone: the float blocks'
    offsets in w (every block of :data:`slots.WBLOCKS` in order, each followed by one
    guard slot), the int blocks' offsets in iw, the size of w, and iw's header holding
    those offsets (the rest of iw zero). A pure function of its arguments, so memoised
    by them (:data:`PLAN_ENTRIES`); callers get the plan's objects and must not change
    them (:meth:`Layout.build` copies the dicts and iw).
    """
    key = (wsizes, isizes)
    hit = _PLANS.get(key)
    if hit is not None:
        return hit
    wsize, isize = dict(wsizes), dict(isizes)
    off: dict[str, int] = {}
    o = 0
    for name in s.WBLOCKS:
        off[name] = o
        o += wsize.get(name, 0) + 1
    n_i = s.N_HEADER + sum(n + 1 for n in isize.values()) + len(s.IBLOCKS)
    iw = np.zeros(n_i, dtype=np.int64)
    ioff: dict[str, int] = {}
    io = s.N_HEADER
    for name in s.IBLOCKS:
        ioff[name] = io
        iw[getattr(s, "IO_" + name)] = io
        io += isize.get(name, 0) + 1
    for name in s.WBLOCKS:
        iw[getattr(s, "O_" + name)] = off[name]
    plan = (off, ioff, o, iw)
    for old in list(_PLANS)[:max(len(_PLANS) - PLAN_ENTRIES + 1, 0)]:  # the oldest out
        _PLANS.pop(old, None)  # (pop: another thread may have dropped it)
    _PLANS[key] = plan
    return plan

