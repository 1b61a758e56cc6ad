"""The joint-friction law, one source for the plant and the controller.

tau_f,j = nc_j tanh(v_j / v_eps) + nb_j v_j [N m | N], with nb = -b (viscous [N m s/rad])
and nc = -c (Coulomb [N m]) negated: the torque the friction applies to joint j at the
velocity v_j [rad/s | m/s]. The plant adds it to the applied torque
(:func:`fatimp_nd.kernels.plant.joint_friction`); the controller's friction compensation
(``controller.friction_compensation``, :func:`fatimp_nd.kernels.control.inner_law`)
subtracts its own estimate of it, with its own coefficients and v_eps.
"""

import math

from .jit import kernel


@kernel
def friction_joint(v, nb, nc, inv):
    """(tanh(v inv), nc tanh(v inv) + nb v): one joint's friction torque at velocity v
    (inv = 1 / v_eps [s/rad | s/m]) and the tanh it used.
    """
    th = math.tanh(v * inv)
    return th, nc * th + nb * v
