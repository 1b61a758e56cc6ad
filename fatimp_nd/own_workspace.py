"""Parts whose state lives in a kernel workspace: a run's once attached, else their own,
built at first use.

The controller, the sensor, the plant and the environment keep their state and work
arrays in a kernel workspace (:mod:`fatimp_nd.kernels`). A run (``CompiledRun``)
packs every part into one workspace of its own and :meth:`attach`-es them to it; used
on its own (a direct ``step``, ``measure``, ``advance``, ``evaluate`` or a read of one of
its arrays) a part needs a workspace of its own. :class:`OwnWorkspace` builds that one
only then: the attributes ``attach`` sets (``_ATTACHED``: the workspace ``_ws`` and its
views) do not exist before the first attach, and the first read of one of them builds
the part's own workspace (``_standalone``), attaches it and returns the attribute. After
an attach they are plain instance attributes: no check on any later read, and none in
the kernels.

:class:`IwSlot` is an integer state slot of a part's ``iw`` table as an attribute.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar, overload

if TYPE_CHECKING:  # pragma: no cover
    from .kernels.workspace import Workspace

T = TypeVar("T", int, bool)


class IwSlot(Generic[T]):
    """The integer slot ``name`` of :mod:`fatimp_nd.kernels.slots` in the part's ``iw``
    as an attribute: ``obj.x`` reads ``kind(obj._iw[slot])``, ``obj.x = v`` writes
    ``int(v)``.

    ``obj._iw`` is the attached workspace's table, or (before any) the part's dict of its
    initial values under the same slot numbers. The slot number is looked up at first use
    (the slots module is imported then, not at this module's import).

    Args:
        name: the slot's name in :mod:`fatimp_nd.kernels.slots` (e.g. ``"SENS_CALLS"``).
        kind: ``int`` or ``bool``, the type a read returns.
    """

    __slots__ = ("name", "kind", "_slot")

    def __init__(self, name: str, kind: type[T]) -> None:
        self.name = name
        self.kind: type[T] = kind
        self._slot = -1

    @property
    def slot(self) -> int:
        """The slot number in ``iw``."""
        if self._slot < 0:
            from .kernels import slots

            self._slot = int(getattr(slots, self.name))
        return self._slot

    @overload
    def __get__(self, obj: None, owner: type[Any]) -> IwSlot[T]: ...

    @overload
    def __get__(self, obj: object, owner: type[Any] | None = None) -> T: ...

    def __get__(self, obj: Any, owner: Any = None) -> Any:
        if obj is None:
            return self
        return self.kind(obj._iw[self.slot])

    def __set__(self, obj: Any, value: int) -> None:
        obj._iw[self.slot] = int(value)


class OwnWorkspace:
    """A part attached to a kernel workspace: a run's, or its own, built at first use.

    Subclasses define ``attach(ws)`` (which sets ``_ws`` and the names of
    ``_ATTACHED``), ``_standalone()`` (build the part's own workspace from the state it
    had before any attach, attach it, return it) and list in ``_ATTACHED`` every
    attribute ``attach`` sets. ``_own`` is the part's own workspace once built.
    """

    #: the attributes ``attach`` sets: the workspace ``_ws`` and its views
    _ATTACHED: ClassVar[frozenset[str]] = frozenset({"_ws"})
    #: the part's own workspace, once built (None: not yet)
    _own: Workspace | None = None
    #: the attached workspace (a run's or the part's own); built at its first read
    _ws: Workspace

    def attach(self, ws: Workspace) -> None:  # pragma: no cover - every part has its own
        """Make the part's arrays views of ``ws`` (sets ``_ws`` and ``_ATTACHED``)."""
        raise NotImplementedError

    def _standalone(self) -> Workspace:  # pragma: no cover - every part has its own
        """Build the part's own workspace, attach it and return it."""
        raise NotImplementedError

    def _attached(self) -> bool:
        """Whether a workspace (the part's own or a run's) is attached: its views exist."""
        return "_ws" in self.__dict__

    def _use_own(self) -> Workspace:
        """Attach the part's own workspace, built now (``_standalone``) if it is not yet."""
        own = self._own
        if own is None:
            own = self._own = self._standalone()
        else:
            self.attach(own)
        return own

    def _drop(self) -> None:
        """Forget the attached workspace and the own one: the next read of an attached
        attribute builds the own workspace afresh (from the part's present settings).
        """
        for name in self._ATTACHED:
            self.__dict__.pop(name, None)
        self._own = None

    if not TYPE_CHECKING:
        def __getattr__(self, name):
            # reached only where the normal lookup fails: an attached attribute read
            # before any attach (or after _drop) builds the part's own workspace
            d = self.__dict__
            if (name in type(self)._ATTACHED and "_ws" not in d
                    and not d.get("_building_own", False)):
                d["_building_own"] = True
                try:
                    self._use_own()
                finally:
                    del d["_building_own"]
                if name in d:
                    return d[name]
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
