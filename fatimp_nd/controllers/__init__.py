"""Controller registry: ``[controller] kind`` names one of :data:`CONTROLLERS`.

Every kind shares :class:`~fatimp_nd.control.TaskController` (free-space
targets, phases, inner law) and differs in its contact-phase reference.
"""

from __future__ import annotations

from collections.abc import Callable

from ..config import CONTROLLER_KINDS
from ..control import TaskController


def _fat(exp, robot):
    return TaskController(exp, robot)


#: kind -> factory(exp, robot) -> controller
CONTROLLERS: dict[str, Callable] = {"fat": _fat}

for _k in CONTROLLERS:
    if _k not in CONTROLLER_KINDS:
        CONTROLLER_KINDS.append(_k)


def make_controller(exp, robot):
    """Build the controller the experiment's ``controller.kind`` names."""
    return CONTROLLERS[exp.controller.kind](exp, robot)
