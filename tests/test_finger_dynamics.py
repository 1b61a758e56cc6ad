"""Check urdf/finger2dof.urdf against the closed-form planar two-link dynamics.

The formulas are the ones written out in docs/finger.md (gravity along -y):

    M11 = m1 lc1^2 + I1 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I2
    M12 = m2 (lc2^2 + l1 lc2 cos q2) + I2
    M22 = m2 lc2^2 + I2
    h   = -m2 l1 lc2 sin q2
    C   = [[h q2dot, h (q1dot + q2dot)], [-h q1dot, 0]]
    G1  = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2)
    G2  = m2 lc2 g cos(q1 + q2)
    tip = (l1 cos q1 + l2 cos(q1 + q2), l1 sin q1 + l2 sin(q1 + q2))

Every physical parameter used by the closed form is read from the URDF text itself, so the
dynamics checks test Pinocchio's interpretation of the file, and a separate test checks the
file's inertias against the solid-cylinder formulas.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

REPO = Path(__file__).parents[1]
URDF = REPO / "urdf" / "finger2dof.urdf"

G = 9.81
RTOL = 1e-10  # relative tolerance for the dynamics comparisons
DENSITY = 1100.0  # kg/m^3, documented in docs/finger.md

# Working task of the paper (docs/finger.md): tip starts clear of the surface at START,
# then presses in +x on a surface at X_SURFACE (moving by +-X_SURFACE_AMPLITUDE) while y
# tracks from Y_TOP down to Y_BOTTOM.
START = (0.030, 0.015)
X_SURFACE = 0.0375
X_SURFACE_AMPLITUDE = 0.004
Y_TOP = 0.015
Y_BOTTOM = -0.045
# Chosen IK branch: "elbow-down", q2 > 0 (see docs/finger.md).
BRANCH = +1.0

N_SAMPLES = 400


# --------------------------------------------------------------------------------------
# URDF parameters (parsed from the XML text, independent of Pinocchio)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinkParams:
    mass: float
    com_x: float
    ixx: float
    iyy: float
    izz: float
    radius: float
    length: float


@dataclass(frozen=True)
class FingerParams:
    l1: float
    l2: float
    proximal: LinkParams
    distal: LinkParams

    @property
    def m1(self) -> float:
        return self.proximal.mass

    @property
    def m2(self) -> float:
        return self.distal.mass

    @property
    def lc1(self) -> float:
        return self.proximal.com_x

    @property
    def lc2(self) -> float:
        return self.distal.com_x

    @property
    def i1(self) -> float:
        return self.proximal.izz

    @property
    def i2(self) -> float:
        return self.distal.izz


def _floats(text: str) -> list[float]:
    return [float(t) for t in text.split()]


def _parse_link(root: ET.Element, name: str) -> LinkParams:
    link = root.find(f"link[@name='{name}']")
    assert link is not None, name
    inertial = link.find("inertial")
    assert inertial is not None
    com = _floats(inertial.find("origin").get("xyz"))
    assert com[1] == 0.0 and com[2] == 0.0
    assert _floats(inertial.find("origin").get("rpy", "0 0 0")) == [0.0, 0.0, 0.0]
    inertia = inertial.find("inertia").attrib
    for off in ("ixy", "ixz", "iyz"):
        assert float(inertia[off]) == 0.0
    cyl = link.find("collision/geometry/cylinder")
    assert cyl is not None
    return LinkParams(
        mass=float(inertial.find("mass").get("value")),
        com_x=com[0],
        ixx=float(inertia["ixx"]),
        iyy=float(inertia["iyy"]),
        izz=float(inertia["izz"]),
        radius=float(cyl.get("radius")),
        length=float(cyl.get("length")),
    )


def _joint_x(root: ET.Element, name: str) -> float:
    joint = root.find(f"joint[@name='{name}']")
    assert joint is not None, name
    xyz = _floats(joint.find("origin").get("xyz"))
    assert xyz[1] == 0.0 and xyz[2] == 0.0
    return xyz[0]


@pytest.fixture(scope="module")
def urdf_root() -> ET.Element:
    return ET.parse(URDF).getroot()


@pytest.fixture(scope="module")
def params(urdf_root: ET.Element) -> FingerParams:
    return FingerParams(
        l1=_joint_x(urdf_root, "pip"),
        l2=_joint_x(urdf_root, "tip_fixed"),
        proximal=_parse_link(urdf_root, "proximal"),
        distal=_parse_link(urdf_root, "distal"),
    )


@pytest.fixture(scope="module")
def model() -> pin.Model:
    m = pin.buildModelFromUrdf(str(URDF))
    m.gravity.linear = np.array([0.0, -G, 0.0])
    return m


@pytest.fixture()
def data(model: pin.Model) -> pin.Data:
    return model.createData()


@pytest.fixture(scope="module")
def samples() -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded random (q, v): half over the full circle, half inside the joint limits."""
    rng = np.random.default_rng(20240607)
    out = []
    m = pin.buildModelFromUrdf(str(URDF))
    for i in range(N_SAMPLES):
        if i % 2 == 0:
            q = rng.uniform(-np.pi, np.pi, size=2)
        else:
            q = rng.uniform(m.lowerPositionLimit, m.upperPositionLimit)
        v = rng.uniform(-20.0, 20.0, size=2)
        out.append((q, v))
    # A few special configurations: straight, folded, q2 = +-pi/2, and zero velocity.
    for q in ([0.0, 0.0], [0.0, np.pi], [0.7, np.pi / 2], [-1.2, -np.pi / 2]):
        out.append((np.array(q), np.array([3.0, -5.0])))
    out.append((np.array([0.4, 1.9]), np.zeros(2)))
    return out


# --------------------------------------------------------------------------------------
# Closed forms
# --------------------------------------------------------------------------------------


def mass_matrix(p: FingerParams, q: np.ndarray) -> np.ndarray:
    c2 = math.cos(q[1])
    m22 = p.m2 * p.lc2**2 + p.i2
    m12 = p.m2 * (p.lc2**2 + p.l1 * p.lc2 * c2) + p.i2
    m11 = p.m1 * p.lc1**2 + p.i1 + p.m2 * (p.l1**2 + p.lc2**2 + 2.0 * p.l1 * p.lc2 * c2) + p.i2
    return np.array([[m11, m12], [m12, m22]])


def mass_matrix_dot(p: FingerParams, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    h = -p.m2 * p.l1 * p.lc2 * math.sin(q[1])
    return np.array([[2.0 * h * v[1], h * v[1]], [h * v[1], 0.0]])


def coriolis_matrix(p: FingerParams, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    h = -p.m2 * p.l1 * p.lc2 * math.sin(q[1])
    return np.array([[h * v[1], h * (v[0] + v[1])], [-h * v[0], 0.0]])


def gravity(p: FingerParams, q: np.ndarray) -> np.ndarray:
    c1 = math.cos(q[0])
    c12 = math.cos(q[0] + q[1])
    g2 = p.m2 * p.lc2 * G * c12
    g1 = (p.m1 * p.lc1 + p.m2 * p.l1) * G * c1 + g2
    return np.array([g1, g2])


def tip_position(p: FingerParams, q: np.ndarray) -> np.ndarray:
    return np.array(
        [
            p.l1 * math.cos(q[0]) + p.l2 * math.cos(q[0] + q[1]),
            p.l1 * math.sin(q[0]) + p.l2 * math.sin(q[0] + q[1]),
        ]
    )


def ik(p: FingerParams, x: float, y: float, branch: float = BRANCH) -> np.ndarray:
    """Closed-form planar two-link IK; branch = sign(q2)."""
    c2 = (x * x + y * y - p.l1**2 - p.l2**2) / (2.0 * p.l1 * p.l2)
    assert -1.0 <= c2 <= 1.0, f"({x}, {y}) out of reach"
    q2 = branch * math.acos(c2)
    q1 = math.atan2(y, x) - math.atan2(p.l2 * math.sin(q2), p.l1 + p.l2 * math.cos(q2))
    return np.array([q1, q2])


def assert_close(actual: np.ndarray, expected: np.ndarray, scale: float, rtol: float = RTOL):
    """Norm-wise relative check; `scale` guards against near-zero references."""
    err = float(np.linalg.norm(np.asarray(actual) - np.asarray(expected)))
    ref = max(float(np.linalg.norm(expected)), scale)
    assert err <= rtol * ref, f"err={err:.3e} ref={ref:.3e}\n{actual}\nvs\n{expected}"


def _m_scale(p: FingerParams) -> float:
    return float(np.linalg.norm(mass_matrix(p, np.zeros(2))))


# --------------------------------------------------------------------------------------
# Model structure
# --------------------------------------------------------------------------------------


def test_structure(model: pin.Model, urdf_root: ET.Element):
    assert model.nq == 2 and model.nv == 2
    assert list(model.names) == ["universe", "mcp", "pip"]
    assert model.existFrame("tip") and model.existFrame("palm")
    for jid in (1, 2):
        assert model.joints[jid].shortname() == "JointModelRZ"
    np.testing.assert_array_equal(model.jointPlacements[1].translation, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(model.jointPlacements[2].translation, [0.050, 0.0, 0.0])
    np.testing.assert_array_equal(model.jointPlacements[2].rotation, np.eye(3))
    tip = model.frames[model.getFrameId("tip")]
    assert model.names[tip.parentJoint] == "pip"
    np.testing.assert_array_equal(tip.placement.translation, [0.040, 0.0, 0.0])
    np.testing.assert_array_equal(model.damping, [0.0, 0.0])
    np.testing.assert_array_equal(model.friction, [0.0, 0.0])
    np.testing.assert_array_equal(model.effortLimit, [5.0, 5.0])
    np.testing.assert_array_equal(model.velocityLimit, [20.0, 20.0])
    assert np.all(model.lowerPositionLimit < 0.0) and np.all(model.upperPositionLimit > 0.0)
    # The palm is fixed and massless; the tip frame is massless.
    assert urdf_root.find("link[@name='palm']/inertial") is None
    assert urdf_root.find("link[@name='tip']/inertial") is None
    assert urdf_root.find("joint[@name='tip_fixed']").get("type") == "fixed"
    # No meshes, primitives only.
    assert not urdf_root.findall(".//mesh")


def test_pinocchio_inertias_match_urdf(model: pin.Model, params: FingerParams):
    for jid, link in ((1, params.proximal), (2, params.distal)):
        inertia = model.inertias[jid]
        assert inertia.mass == link.mass
        np.testing.assert_allclose(inertia.lever, [link.com_x, 0.0, 0.0], rtol=1e-15, atol=0)
        np.testing.assert_allclose(
            inertia.inertia, np.diag([link.ixx, link.iyy, link.izz]), rtol=1e-14, atol=0
        )


# --------------------------------------------------------------------------------------
# URDF parameters against geometry
# --------------------------------------------------------------------------------------


def test_geometry_and_inertias_from_cylinder_formulas(params: FingerParams, urdf_root):
    assert params.l1 == 0.050 and params.l2 == 0.040
    for link, length, radius in ((params.proximal, 0.050, 0.009), (params.distal, 0.040, 0.008)):
        assert link.length == length and link.radius == radius
        # CoM at the link centre.
        assert link.com_x == pytest.approx(link.length / 2.0, rel=1e-15)
        # Mass from density and volume (written with 12 significant digits).
        volume = math.pi * link.radius**2 * link.length
        assert link.mass == pytest.approx(DENSITY * volume, rel=1e-11)
        # Solid cylinder about its centre, axis along link x.
        m, r, L = link.mass, link.radius, link.length
        assert link.ixx == pytest.approx(m * r**2 / 2.0, rel=1e-11)
        assert link.iyy == pytest.approx(m * (3.0 * r**2 + L**2) / 12.0, rel=1e-11)
        assert link.izz == pytest.approx(m * (3.0 * r**2 + L**2) / 12.0, rel=1e-11)
    # Total mass: tens of grams.
    assert 0.015 < params.m1 + params.m2 < 0.050
    # Visual geometry equals collision geometry, cylinders rotated onto the link x axis.
    for name in ("palm", "proximal", "distal"):
        link = urdf_root.find(f"link[@name='{name}']")
        vis, col = link.find("visual"), link.find("collision")
        vis_shapes = [(e.tag, e.attrib) for e in vis.find("geometry")]
        col_shapes = [(e.tag, e.attrib) for e in col.find("geometry")]
        assert vis_shapes == col_shapes and len(vis_shapes) == 1
        assert vis.find("origin").attrib == col.find("origin").attrib
        assert vis.find("material") is not None
    for name, length in (("proximal", 0.050), ("distal", 0.040)):
        origin = urdf_root.find(f"link[@name='{name}']/visual/origin")
        assert _floats(origin.get("xyz")) == [length / 2.0, 0.0, 0.0]
        assert _floats(origin.get("rpy")) == pytest.approx([0.0, math.pi / 2.0, 0.0], abs=1e-15)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_yourdfpy_loads():
    yourdfpy = pytest.importorskip("yourdfpy")
    robot = yourdfpy.URDF.load(str(URDF), build_collision_scene_graph=True)
    assert robot.validate()
    assert set(robot.link_map) == {"palm", "proximal", "distal", "tip"}
    assert robot.actuated_joint_names == ["mcp", "pip"]


# --------------------------------------------------------------------------------------
# Dynamics against the closed form
# --------------------------------------------------------------------------------------


def test_mass_matrix(model, data, params, samples):
    scale = _m_scale(params)
    for q, _ in samples:
        upper = pin.crba(model, data, q)
        mq = np.triu(upper) + np.triu(upper, 1).T
        assert_close(mq, mass_matrix(params, q), scale)
        assert np.all(np.linalg.eigvalsh(mq) > 0.0)


def test_gravity(model, data, params, samples):
    scale = float(np.linalg.norm(gravity(params, np.zeros(2))))
    for q, _ in samples:
        assert_close(pin.computeGeneralizedGravity(model, data, q), gravity(params, q), scale)


def test_coriolis_vector(model, data, params, samples):
    for q, v in samples:
        cv_pin = pin.nonLinearEffects(model, data, q, v) - pin.computeGeneralizedGravity(
            model, data, q
        )
        cv = coriolis_matrix(params, q, v) @ v
        # Scale: |h| |v|^2 at sin q2 = 1.
        scale = params.m2 * params.l1 * params.lc2 * float(v @ v) + 1e-300
        assert_close(cv_pin, cv, scale)


def test_rnea_matches_closed_form(model, data, params, samples):
    rng = np.random.default_rng(7)
    for q, v in samples:
        a = rng.uniform(-50.0, 50.0, size=2)
        tau = mass_matrix(params, q) @ a + coriolis_matrix(params, q, v) @ v + gravity(params, q)
        scale = float(np.linalg.norm(gravity(params, np.zeros(2))))
        assert_close(pin.rnea(model, data, q, v, a), tau, scale)


def test_coriolis_matrix(model, data, params, samples):
    for q, v in samples:
        c_pin = pin.computeCoriolisMatrix(model, data, q, v)
        scale = params.m2 * params.l1 * params.lc2 * float(np.linalg.norm(v)) + 1e-300
        assert_close(c_pin, coriolis_matrix(params, q, v), scale)


def test_mdot_minus_2c_is_skew(model, data, params, samples):
    eps = 1e-6
    scale_m = _m_scale(params)

    def m_of(q):
        upper = pin.crba(model, data, q)
        return np.triu(upper) + np.triu(upper, 1).T

    for q, v in samples:
        # Central finite difference of M along v: dM/dt = sum_i dM/dq_i v_i.
        mdot_fd = (m_of(q + eps * v) - m_of(q - eps * v)) / (2.0 * eps)
        scale = scale_m * float(np.linalg.norm(v))
        # Finite differences: O(eps^2) truncation + O(1e-16 / eps) rounding.
        assert_close(mdot_fd, mass_matrix_dot(params, q, v), scale, rtol=1e-8)
        # Exact closed-form skew-symmetry, and with Pinocchio's own C and the FD Mdot.
        n_exact = mass_matrix_dot(params, q, v) - 2.0 * coriolis_matrix(params, q, v)
        assert_close(n_exact + n_exact.T, np.zeros((2, 2)), scale)
        n_pin = mdot_fd - 2.0 * pin.computeCoriolisMatrix(model, data, q, v)
        assert_close(n_pin + n_pin.T, np.zeros((2, 2)), scale, rtol=1e-8)
        # Pinocchio's own Mdot (dccrba-equivalent identity): Mdot = C + C^T.
        c_pin = pin.computeCoriolisMatrix(model, data, q, v)
        assert_close(c_pin + c_pin.T, mass_matrix_dot(params, q, v), scale)


def test_tip_forward_kinematics(model, data, params, samples):
    fid = model.getFrameId("tip")
    for q, _ in samples:
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[fid].translation
        assert abs(p[2]) < 1e-15
        assert_close(p[:2], tip_position(params, q), params.l1 + params.l2)


def test_tip_jacobian(model, data, params, samples):
    fid = model.getFrameId("tip")
    for q, _ in samples:
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:2, :]
        s1, s12 = math.sin(q[0]), math.sin(q[0] + q[1])
        c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
        expected = np.array(
            [
                [-params.l1 * s1 - params.l2 * s12, -params.l2 * s12],
                [params.l1 * c1 + params.l2 * c12, params.l2 * c12],
            ]
        )
        assert_close(jac, expected, params.l1 + params.l2)
        assert np.linalg.det(expected) == pytest.approx(
            params.l1 * params.l2 * math.sin(q[1]), rel=1e-9, abs=1e-18
        )


# --------------------------------------------------------------------------------------
# Working path of the paper's task
# --------------------------------------------------------------------------------------


def _working_points() -> list[tuple[float, float]]:
    """The rectangle enclosing any path from START to the moving surface and down in y."""
    xs = np.linspace(START[0], X_SURFACE + X_SURFACE_AMPLITUDE, 31)
    ys = np.linspace(Y_BOTTOM, Y_TOP, 61)
    pts = [(float(x), float(y)) for x in xs for y in ys]
    pts += [START, (X_SURFACE, Y_BOTTOM)]
    pts += [(X_SURFACE + s * X_SURFACE_AMPLITUDE, y) for s in (-1, 1) for y in (Y_TOP, Y_BOTTOM)]
    return pts


def test_working_path_reachable_inside_limits(model, data, params):
    fid = model.getFrameId("tip")
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    q2s = []
    for x, y in _working_points():
        q = ik(params, x, y)
        assert np.all(q >= lo) and np.all(q <= hi), (x, y, q)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[fid].translation[:2], [x, y], rtol=0, atol=1e-13)
        q2s.append(q[1])
    q2s = np.array(q2s)
    # Chosen branch stays well away from both singularities q2 = 0 and q2 = pi.
    assert np.all(np.sign(q2s) == BRANCH)
    assert q2s.min() > 1.6 and q2s.max() < 2.55
    # Joint-limit margins of at least 0.25 rad over the whole working region.
    qs = np.array([ik(params, x, y) for x, y in _working_points()])
    assert np.all(qs - lo > 0.25) and np.all(hi - qs > 0.25)


def test_working_path_is_continuous(params):
    """Straight path START -> top of surface -> bottom: IK continuous along the way."""
    path = [START, (X_SURFACE, Y_TOP), (X_SURFACE, Y_BOTTOM)]
    prev = None
    for (xa, ya), (xb, yb) in zip(path[:-1], path[1:], strict=True):
        for s in np.linspace(0.0, 1.0, 401):
            q = ik(params, xa + s * (xb - xa), ya + s * (yb - ya))
            if prev is not None:
                assert np.max(np.abs(q - prev)) < 0.01
            prev = q


def test_documented_configurations(params):
    """Joint angles quoted in docs/finger.md."""
    np.testing.assert_allclose(ik(params, *START), [-0.458966, 2.409459], atol=5e-7)
    np.testing.assert_allclose(ik(params, X_SURFACE, Y_BOTTOM), [-1.614656, 1.738773], atol=5e-7)
    np.testing.assert_allclose(ik(params, X_SURFACE, Y_TOP), [-0.512951, 2.235959], atol=5e-7)
