"""Slot numbers of the int64 table ``iw``: compile-time constants for the kernels.

All state of a run lives in two flat arrays: the float64 workspace ``w`` (named
blocks, one guard slot between blocks) and the int64 table ``iw``, which holds

- integer scalars (sizes, flags, counters): ``iw[NV]``, ``iw[K]``, ...;
- the offsets of the int blocks inside ``iw`` itself: ``iw[IO_FIL]`` is where the
  force-axis indices start;
- raw addresses of external float64 buffers (pin.Data members, the log, the noise
  table): ``iw[C_M]`` is the address of the controller's ``data.M``;
- the offset in ``w`` of every float block: ``w[iw[O_CX] + i]`` is x_i;
- ``w[iw[O_SC] + S_DT]``: float scalars of the SC block.

Kernels know only these slot numbers, so one compiled binary serves every robot,
every task size and every config (nothing is specialised on nv, m or n_terms).
:class:`fatimp_nd.kernels.layout.Layout` fills the table.
"""

#: integer scalars
SCALARS = tuple("""
ENTRY NQ NV M NF NT H CEVERY LEVERY NSTEPS K KLOG KIND FIRST ANYC MODE POST NEEDLAM FFWD
DETECT FREEZE ENABLED FROMSTART NROT SAT_COUNT SAT_STEPS DAMPED NLIM ALL_LIN LOGW NLOG
EUCLID DIAGW MAXN_ON FDMODE SENS_IDEAL SENS_FIRST SENS_NOISE NOISE_K NOISE_N STATUS_ARG
NSURF NPROF PSTACK LOGON CTRLON FRAMECOPY
SENS_EXT SENS_EVERY SENS_CALLS SENS_SAMPLES SENS_KDELAY SENS_HEAD SENS_ORDER2 SENS_FILT
SHAREDM SENS_RANGE SENS_QUANT ACT_ON ACT_DELAY ACT_HEAD ACT_STARTED ACT_LAG HASFRIC ENV_REAL NTAN
LAYER FFMODE EDOT VCHECK VEL_COUNT VEL_STEPS
""".split())

# anyrobot2 (issue 11): KFULL = 1 when the inner law's K (block KZ) is a full (m, m)
# matrix (controller.K = "auto", model-based), 0 for a diagonal (m,)
SCALARS += ("KFULL",)

#: int blocks inside iw
IBLOCKS = tuple("""
FIL LIMROWS XDPROF FDPROF SAXIS XEPROF KEPROF IC PHASE PENTRY TANAX
""".split())

#: addresses of external float64 buffers. C_*: the controller's pin.Data, P_*: the
#: plant's (the same Data when they share the model)
PTRS = tuple("""
C_M C_NLE C_J C_R C_P C_VL C_VA C_AL C_AA P_M P_NLE P_J P_R P_P P_DDQ LOG NOISE
""".split())

#: float blocks of w
WBLOCKS = tuple("""
Q V TAU TAUCMD EFFORT QLO QHI TAUTOT ACCEL
RIF PIF RIFP PIFP SUP_C SUP_P S
CX CXDOT CJ CJDV CPOS PX PXDOT PJ PPOS
J6 VEL6 ACC6 RF J6P RFP A6 DJW RLOG R_REF
X0 XD XDD XDDD E EDOT EF FLAM FGAM FKFM FEF VR AR XDOTR XDDOTR Z F KZ
FF FD FDD FDDD FDOT FFILT TSTART SBL SDBL TAUC CVR CAR
SC LCH LCHP JMINV LINV LAM HV WTMP UL EIGV EIGW EIGT
KP KD QPOST QDIFF TAU0 NVTMP INVG
FTRUE FMEAS XE KE SDAMP PROG PSTK PVAL
ZZD ROTC ROTS W WDOT WZ COEF0 COEF G GD DK GDOT GDDOT DKDOT FB FK FKF FXE FIKE OMEGA
REFP REFS ROB
SY1 SY2 SHELD SRING ARING TAUAPP PFNB PFNC PFDTCE PFARMTOP PFARM0 PFARM PFD PFT
SHC SHCN SMU SFV SVF SHASF VLIM
""".split())

# armerror (issue 9, item 6): the integral of Z in the inner law (controller.integral).
# INTEG = 1 when it is on; INTEGHOLD = 1: a force axis' S is held in contact (0: reset);
# ZINT (m,) the integral S = int Z dt [m | rad]; KI (m,) or (m*m,) row-major (as KZ,
# KFULL) its gain K_I = omega_I K [N/m | N m/rad]; ZILIM (m,) the clamp |S_i| <= ZILIM_i
# (anti-windup); ZIW (m,) the per-axis weight of S in F (kernels.control.z_integral)
SCALARS += ("INTEG", "INTEGHOLD")
WBLOCKS += ("ZINT", "KI", "ZILIM", "ZIW")

# predictor (issue 9, item 6): the sensor-delay compensation (controller.delay_compensation,
# kernels.delay). DCOMP = 1 when on; DC_K tau_c in control periods; DC_HEAD the ring head;
# DC_MODE 0 "fat", 1 "stiffness", 2 "extrapolate"; DCRING (nf * (DC_K + 1)) the ring of
# k_e' (x - x_e') [N]; DCORR (nf) f_pred - f_meas [N]; DCROT (2 h) cos, sin (k w tau_c);
# DCUF (3 nf) the "extrapolate" low-pass states of u, udot, u'' (the last two: the
# curvature term, SC DCWC2 > 0); int block DCON (nf): 0, 1 ring
# filled, 2 no contact seen by the late sensor
SCALARS += ("DCOMP", "DC_K", "DC_HEAD", "DC_MODE")
IBLOCKS += ("DCON",)
WBLOCKS += ("DCRING", "DCORR", "DCROT", "DCUF")

# finger6 (issue 9, item 6): the encoder stiffness feed-forward (controller.encoder_feedforward):
# XHPON = 1 when on; XHP (2 nf) the two low-pass states of x per force axis [m] (HP2(x) =
# x - 2 x1 + x2); SC XHPK its stiffness k_c [N/m], XHPA the per-period low-pass step
# 1 - exp(-w_c T)
SCALARS += ("XHPON",)
WBLOCKS += ("XHP",)

#: float scalars in the SC block of w
SC = tuple("""
DT PDT WC THRESH TSCHED BLEND DETR TINY CONDMAX SDAMPING MAXCOND WB ZZ LEAK MAXNORM
TPREV DTROT FTHRESH SBIAS SALPHA DZ SSTD SDRIFT SRANGE SRES SDTS ABETA PINVEPS TNOW DTARG
VELMAX
""".split())
SC += ("DCWC",)  # predictor: [rad/s] the cutoff of the "extrapolate" model's udot
SC += ("DCWC2",)  # fingernoise: [rad/s] the cutoff of the "extrapolate" curvature term (0: off)
SC += ("XHPK", "XHPA")  # finger6: the encoder feed-forward's k_c [N/m] and low-pass step

# friccomp (issue 9): the controller's joint-friction compensation
# (controller.friction_compensation, model-based inner law). CFRIC = 1 when on; CFNB, CFNC
# (nv) its -b [N m s/rad] and -c [N m] (the plant's sign convention, kernels.friction);
# CFT (nv) its friction estimate at the measured v [N m], subtracted from nle's role in
# the law; SC CINVEPS = 1 / v_eps [s/rad] of its tanh
SCALARS += ("CFRIC",)
WBLOCKS += ("CFNB", "CFNC", "CFT")
SC += ("CINVEPS",)

_i = 0
for _n in SCALARS:
    globals()[_n] = _i
    _i += 1
for _n in IBLOCKS:
    globals()["IO_" + _n] = _i
    _i += 1
for _n in PTRS:
    globals()[_n if _n.startswith(("C_", "P_")) else "P_" + _n] = _i
    _i += 1
for _n in WBLOCKS:
    globals()["O_" + _n] = _i
    _i += 1
#: size of iw's header (scalars, int-block offsets, addresses, float-block offsets)
N_HEADER = _i
for _j, _n in enumerate(SC):
    globals()["S_" + _n] = _j
N_SC = len(SC)
del _i, _j, _n


def __getattr__(name: str) -> int:
    """Only for a name that is not a slot: the slots above are module globals made in
    loops, which a type checker cannot see; this signature tells it that every slot
    name is an int (PEP 562), and at run time a misspelt name is still an error.
    """
    raise AttributeError(f"module {__name__!r} has no slot {name!r}")


def ptr_slot(name: str) -> int:
    """The slot of an address by its PTRS name (``LOG`` -> ``P_LOG``)."""
    return globals()[name if name.startswith(("C_", "P_")) else "P_" + name]
