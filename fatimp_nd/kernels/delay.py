"""``controller.delay_compensation``: a Smith-predictor estimate of the undelayed contact
force from the FAT environment model, for a force sensor that is late by tau_c while the
joint encoders are not (docs/derivation.md, "Sensor-delay compensation").

The FAT bank estimates g(t) with k_e' (x - x_e') = f_e + g (fat-derivation.md), and FAT's
premise is that g(t) = W . Z(t) with a constant W. With the measured force
f_meas(t) = f_e(t - tau_c) the prediction

    f_pred(t) = f_meas(t) + k_e' (x(t) - x(t - tau_c)) - W_g . (Z(t) - Z(t - tau_c))

(W_g = W_kx - W_kd, the present weights of g_hat) is f_e(t) exactly when g = W_g . Z; the
residual is the change over the window of what W_g . Z misses. The weights are frozen
over the window on purpose: the history of the adapting g_hat(t) itself would feed the
estimator's own transient back as a force, a positive loop of gain ~ c tau_c,
c = (q_kx + q_kd) k_d Z.Z (~100 on the finger: it diverges). Z(t - tau_c) is Z(t)
rotated back by k w tau_c per harmonic (constants DCROT). The ``"stiffness"`` model
drops the W_g term: f_pred = f_meas + k_e' (x(t) - x(t - tau_c)). The ``"extrapolate"``
model takes the environment's part from the delayed measurement itself:
u(t) = f_meas(t) - k_e' x(t - tau_c) = -k_e x_e(t - tau_c) + (k_e - k_e') x(t - tau_c)
(the surface, seen through the delayed pair (x, f) at t - tau_c) is extrapolated over
the window with its dirty derivative (cutoff DCWC),

    f_pred(t) = k_e' x(t) + u(t) + tau_c udot(t)
              = f_meas(t) + k_e' (x(t) - x(t - tau_c)) + tau_c udot(t),

exact for k_e = k_e' and a surface moving linearly over the window; with k_e != k_e'
the error is (k_e - k_e') times x's departure from a straight line over the window.
With the curvature term (SC DCWC2 = w_2 > 0) it adds c_q u''_hat, c_q = tau_c (1/w_u -
T/2) + tau_c^2 / 2 [s^2] (the discrete dirty derivative settles to u' - (1/w_u - T/2) u''
on a parabola), u''_hat a dirty derivative of udot at w_2 and a low-pass at w_2: exact for
a surface at constant acceleration, and the cutoff w_u can then be low (the noise's gain
1 + tau_c w_u) without the first-order form's lag (docs/derivation.md).
While the delayed force is zero (a contact loss seen late, or the first tau_c after the
contact start) the delayed pair does not see the surface and no model predicts:
f_pred = f_meas (a held surface would assume it where it was last seen or where the robot
was at the scheduled contact, which on panda_wipe, 54 um short, made the arm retreat and
diverge; the live u would follow the robot's own motion, which on the finger after a
loss gave 250 N spikes); ``"extrapolate"`` restarts udot from zero at the next touch. Every model
clamps f_pred >= 0 (the contact is unilateral: a predicted separation is zero force, as
the sensor would read).

Blocks: DCRING (nf x (DC_K + 1), a row per axis) the ring of k_e' (x - x_e') [N] over
the last DC_K control periods; DCORR (nf) the correction f_pred - f_meas [N]; DCROT (2 h)
cos(k w tau_c), then sin(k w tau_c), k = 1..h; DCUF (3 nf) the low-pass states of u [N],
then of udot [N/s] and of u'' [N/s^2] (the curvature term's two);
int block DCON (nf): 0 before the axis' contact start, 1 its ring is filled, 2 no
contact seen by the late sensor since the last step. Scalars: DCOMP
(on), DC_K (tau_c in control periods, >= 1), DC_HEAD (ring head), DC_MODE (0 ``"fat"``,
1 ``"stiffness"``, 2 ``"extrapolate"``); SC: DCWC the cutoff of udot [rad/s], DCWC2 the
curvature term's cutoff [rad/s] (0: off, the term's arithmetic skipped).
"""

from . import slots as s
from .jit import kernel

MODE_FAT, MODE_STIFFNESS, MODE_EXTRAPOLATE = 0, 1, 2


@kernel
def delay_correction(w, iw):
    """DCORR (nf) [N] = f_pred - f_meas per force axis: k_e' (x(t) - x(t - DC_K T)), plus
    tau_c udot (``"extrapolate"``) or minus W_g . (Z(t) - Z(t - DC_K T)) (``"fat"``), from
    CX, FMEAS, FXE, FIKE and the bank's W and ZZD; then f_pred >= 0.

    Zero while the axis is out of contact or the measured force is zero (the late sensor
    sees no contact: a loss, the first tau_c); at the first step in contact the ring is
    filled with the present value (the x window then grows from zero to tau_c: nothing
    is extrapolated to before the contact). Called once per control period before the
    measured force is read (kernels.control.ctrl_targets), when ZZD still holds the
    basis of the previous step and W the weights for this one: the window ends one
    control period early, an error ~ g'' tau_c T.
    """
    nf, k = iw[s.NF], iw[s.DC_K]
    n = k + 1
    ring, corr, on = iw[s.O_DCRING], iw[s.O_DCORR], iw[s.IO_DCON]
    cx, fil, ic = iw[s.O_CX], iw[s.IO_FIL], iw[s.IO_IC]
    xe, ike = iw[s.O_FXE], iw[s.O_FIKE]
    mode = iw[s.DC_MODE]
    fm, uf = iw[s.O_FMEAS], iw[s.O_DCUF]  # FMEAS (m,): the delayed measured force
    sc = iw[s.O_SC]
    tau, wc = k * w[sc + s.S_DT], w[sc + s.S_DCWC]
    al = min(wc * w[sc + s.S_DT], 1.0)
    w2 = w[sc + s.S_DCWC2]  # [rad/s] the curvature term's cutoff (0: off)
    a2 = min(w2 * w[sc + s.S_DT], 1.0)
    cq = tau * (1.0 / wc - 0.5 * w[sc + s.S_DT]) + 0.5 * tau * tau if wc > 0.0 else 0.0
    h = (iw[s.DC_HEAD] + 1) % n  # the slot of now; (h + 1) % n holds k periods ago
    iw[s.DC_HEAD] = h
    old = (h + 1) % n
    nh, nt = iw[s.H], iw[s.NT]
    Wo, z, rot = iw[s.O_W], iw[s.O_ZZD], iw[s.O_DCROT]
    for a in range(nf):
        r = ring + a * n
        if not iw[ic + a]:
            w[corr + a] = 0.0
            continue
        fx = (w[cx + iw[fil + a]] - w[xe + a]) / w[ike + a]  # k_e' (x - x_e') [N]
        fresh = not iw[on + a]
        if fresh:
            for j in range(n):
                w[r + j] = fx
            iw[on + a] = 1
        w[r + h] = fx
        c = fx - w[r + old]
        f0 = w[fm + iw[fil + a]]
        if not f0 > 0.0:  # the late sensor sees no contact (a loss, the first tau_c)
            iw[on + a] = 2  # nothing to extrapolate from: f_pred = f_meas
            w[corr + a] = 0.0
            continue
        if mode == MODE_EXTRAPOLATE:  # u = f_meas - k_e' x(t - tau_c), extrapolated
            u = f0 - w[r + old]
            reset = fresh or iw[on + a] == 2
            if reset:  # a first touch: udot (and u'') start from 0
                w[uf + a] = u
                iw[on + a] = 1
            ud = wc * (u - w[uf + a])  # dirty derivative of u [N/s]
            w[uf + a] += (u - w[uf + a]) * al
            c += tau * ud
            if w2 > 0.0:  # the curvature term: u'' at w2 (a dirty derivative of ud, a
                v1, v2 = uf + nf + a, uf + 2 * nf + a  # low-pass), times the lag
                if reset:
                    w[v1], w[v2] = ud, 0.0
                udd = w2 * (ud - w[v1])  # [N/s^2]
                w[v1] += (ud - w[v1]) * a2
                w[v2] += (udd - w[v2]) * a2
                c += cq * w[v2]  # cq = tau_c (1/w_u - T/2) + tau_c^2 / 2 [s^2]
        elif mode == MODE_FAT:
            wkx = Wo + (6 * a + 1) * nt  # row W_kx; W_kd is two rows on
            wkd = Wo + (6 * a + 3) * nt
            dg = 0.0
            for q in range(1, nh + 1):
                co, si = w[rot + q - 1], w[rot + nh + q - 1]
                zc, zs = w[z + 4 * q - 2], w[z + 4 * q]  # cos(q w t), sin(q w t)
                dzc = zc * (1.0 - co) - zs * si  # Z(t) - Z(t - tau_c), cos and sin terms
                dzs = zs * (1.0 - co) + zc * si
                jc = 2 * q - 1
                dg += (w[wkx + jc] - w[wkd + jc]) * dzc
                dg += (w[wkx + jc + 1] - w[wkd + jc + 1]) * dzs
            c -= dg
        if f0 + c < 0.0:  # a surface only pushes: f_pred >= 0 (a predicted separation)
            c = -f0
        w[corr + a] = c
