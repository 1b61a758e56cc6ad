"""Controller registry: ``[controller] kind`` names one of :data:`CONTROLLERS`.

Every kind shares :class:`~fatimp_nd.control.TaskController` (free-space
targets, phases, inner law) and differs in its contact-phase reference on the
force axes (``docs/baselines.md``):

- ``fat``: the paper's FAT adaptive impedance (:mod:`fatimp_nd.impedance`);
- ``impedance``: fixed-estimate position-based impedance (:mod:`.impedance`);
- ``seraji_indirect``, ``seraji_direct``: Seraji & Colbaugh's indirect / direct
  adaptive impedance (:mod:`.seraji_indirect`, :mod:`.seraji_direct`);
- ``jung``: Jung, Hsia & Bonitz's zero-stiffness adaptive force tracking (:mod:`.jung`);
- ``lee_buss``: Lee & Buss's variable target stiffness (:mod:`.lee_buss`).

Kind-specific options live in ``[controller.<kind>]``; each module's
``options(exp)`` validates them (errors name ``controller.<kind>.<key>``) and is
run at config load through :func:`validate_options`.
"""

from __future__ import annotations

from collections.abc import Callable

from ..config import CONTROLLER_KINDS
from ..control import TaskController
from ..validate import check_keys
from . import impedance, jung, lee_buss, seraji_direct, seraji_indirect


def _fat(exp, robot):
    return TaskController(exp, robot)


def _fat_options(exp):
    check_keys(exp.controller.options, (), "controller.fat")
    return {}


#: kind -> factory(exp, robot) -> controller
CONTROLLERS: dict[str, Callable] = {
    "fat": _fat,
    "impedance": impedance.build,
    "seraji_indirect": seraji_indirect.build,
    "seraji_direct": seraji_direct.build,
    "jung": jung.build,
    "lee_buss": lee_buss.build,
}

#: kind -> options(exp) -> validated options (raises ConfigError)
OPTION_VALIDATORS: dict[str, Callable] = {
    "fat": _fat_options,
    "impedance": impedance.options,
    "seraji_indirect": seraji_indirect.options,
    "seraji_direct": seraji_direct.options,
    "jung": jung.options,
    "lee_buss": lee_buss.options,
}

#: kind -> its module's option specs (for docs and ``--help``)
OPTION_SPECS = {
    "impedance": impedance.SPECS,
    "seraji_indirect": seraji_indirect.SPECS,
    "seraji_direct": seraji_direct.SPECS,
    "jung": jung.SPECS,
    "lee_buss": lee_buss.SPECS,
}

for _k in CONTROLLERS:
    if _k not in CONTROLLER_KINDS:
        CONTROLLER_KINDS.append(_k)


def validate_options(exp) -> None:
    """Check the ``[controller.<kind>]`` table of ``exp`` (called by ``config.from_dict``).

    Experiments without force axes have nothing for a contact reference to use;
    their options are checked for unknown keys only.
    """
    kind = exp.controller.kind
    if not exp.force_axes:
        spec = OPTION_SPECS.get(kind, ())
        check_keys(exp.controller.options, [s.name for s in spec], f"controller.{kind}")
        return
    OPTION_VALIDATORS[kind](exp)


def make_controller(exp, robot):
    """Build the controller the experiment's ``controller.kind`` names.

    Without force axes there is no contact reference, so every kind is the same
    motion controller.
    """
    if not exp.force_axes:
        return TaskController(exp, robot)
    return CONTROLLERS[exp.controller.kind](exp, robot)
