"""cbkit.model: the one mass-property check (mass_property_problems), applied alike by each
reader of mass properties (the model itself, a robot file, a URDF import); the inertia
tensor of the products; joints and links given lists hashable as tuples; messages in plain
numbers."""

from __future__ import annotations

import math
import warnings
from importlib import resources

import numpy as np
import pytest

import cbkit
from cbkit.converters.urdf import from_urdf
from cbkit.errors import CBKitError, CBKitWarning, ModelError, RobotFileError
from cbkit.model import inertia_tensor, mass_property_problems, inertia_products
from cbkit.robotfile import robot_from_toml

#: (mass, [Ixx, Iyy, Izz, Ixy, Iyz, Ixz], the keys of the fatal problems, of the others)
CASES = [
    (1.0, [0.1, 0.2, 0.25, 0.0, 0.0, 0.0], (), ()),
    (0.0, [0.0] * 6, (), ()),
    (1.0, [0.1, 0.1, 0.3, 0.0, 0.0, 0.0], (), ("inertia",)),          # I3 > I1 + I2: the triangle inequality
    (0.0, [0.1, 0.1, 0.1, 0.0, 0.0, 0.0], (), ("inertia",)),          # inertia without mass
    (1.0, [0.1, 0.1, 0.1, 0.2, 0.0, 0.0], ("inertia",), ()),          # not positive semidefinite
    (-1.0, [0.1, 0.1, 0.1, 0.0, 0.0, 0.0], ("mass",), ()),
    (math.nan, [0.1, 0.1, 0.1, 0.0, 0.0, 0.0], ("mass",), ()),
    (math.inf, [0.1, 0.1, 0.1, 0.0, 0.0, 0.0], ("mass",), ()),
    (1.0, [0.1, math.inf, 0.1, 0.0, 0.0, 0.0], ("inertia",), ()),
    (1.0, [0.1, 0.1, 0.1, 0.0, 0.0, math.nan], ("inertia",), ()),
    (1e13, [0.1, 0.1, 0.1, 0.0, 0.0, 0.0], ("mass",), ()),           # past BOUNDS: the recursions overflow
    (1.0, [1e19, 1e19, 1e19, 0.0, 0.0, 0.0], ("inertia",), ()),
]


@pytest.mark.parametrize("mass, inertia, fatal, other", CASES)
def test_the_check_sorts_each_problem_as_fatal_or_not(mass, inertia, fatal, other):
    problems = mass_property_problems(mass, inertia)
    assert tuple(sorted({k for k, _, f in problems if f})) == fatal
    assert tuple(k for k, _, f in problems if not f) == (other if not fatal else ())
    # the 3x3 tensor says the same as the thesis' list
    if all(math.isfinite(v) for v in inertia):
        assert [(k, f) for k, _, f in mass_property_problems(mass, inertia_tensor(inertia))] == \
               [(k, f) for k, _, f in problems]


def test_an_asymmetric_tensor_is_fatal():
    I = np.diag([0.1, 0.2, 0.25])
    I[0, 1] = 0.01
    assert [(k, f) for k, _, f in mass_property_problems(1.0, I)] == [("inertia", True)]


def _t3_with(mass, inertia) -> str:
    text = (resources.files("cbkit.robots") / "cincinnati_t3.toml").read_text()
    old = "mass = 1.4\ninertia = [2.00, 2.00, 0.634, 0.0, 0.0, 0.0]"
    assert old in text
    return text.replace(old, f"mass = {_toml_number(mass)}\ninertia = [{', '.join(map(_toml_number, inertia))}]", 1)


def _toml_number(v: float) -> str:
    return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(float(v))


def _urdf_with(mass, inertia) -> str:
    xx, yy, zz, xy, yz, xz = inertia  # the thesis' products of inertia are the URDF's negated off-diagonals
    return ('<robot name="r"><link name="base"/><link name="l1"><inertial>'
            f'<mass value="{mass!r}"/><inertia ixx="{xx!r}" iyy="{yy!r}" izz="{zz!r}" ixy="{-xy!r}" iyz="{-yz!r}" '
            f'ixz="{-xz!r}"/></inertial></link><joint name="j1" type="revolute"><parent link="base"/>'
            '<child link="l1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')


@pytest.mark.parametrize("mass, inertia, fatal, other", CASES)
def test_every_reader_applies_the_one_check_alike(mass, inertia, fatal, other):
    """A Link refuses the fatal problems; a robot file refuses every problem; a URDF
    import refuses the fatal ones and warns of the others, keeping them."""
    try:
        cbkit.Link(mass=mass, inertia=tuple(inertia), mu=0.5)
    except ModelError as exc:
        assert fatal and {k for k, _ in exc.problems} >= set(fatal)
    else:
        assert not fatal
    if fatal or other:
        with pytest.raises(RobotFileError, match="joint 1, key '(mass|inertia)'"):
            robot_from_toml(_t3_with(mass, inertia), "t3.toml")
    else:
        robot_from_toml(_t3_with(mass, inertia), "t3.toml")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            robot = from_urdf(_urdf_with(mass, inertia))
        except CBKitError as exc:
            assert fatal, exc
        else:
            assert not fatal
            kept = robot.links[-1]
            assert kept.mass == mass
    said = [str(w.message) for w in caught if issubclass(w.category, CBKitWarning)]
    if other and not fatal:
        assert any("link 'l1'" in m and "(kept as given)" in m for m in said), said
    elif not fatal:
        assert not any("link 'l1'" in m for m in said), said


def test_a_joint_given_lists_is_hashable_and_equal_to_tuples():
    a = cbkit.Joint(cbkit.JointType.R, limits=[-1.0, 1.0])
    b = cbkit.Joint(cbkit.JointType.R, limits=(-1.0, 1.0))
    assert a == b and hash(a) == hash(b) and isinstance(a.limits, tuple)
    link = cbkit.Link(mass=1.0, inertia=[1, 1, 1, 0, 0, 0])
    assert hash(link) == hash(cbkit.Link(mass=1.0, inertia=(1, 1, 1, 0, 0, 0)))


def test_inertia_tensor_of_point_masses_is_the_definition():
    """For point masses m_k at r_k, the products are Ixy = sum m x y (eq. 3.14) and the
    tensor is sum m (|r|^2 E - r r^T): inertia_tensor of the first is the second."""
    rng = np.random.default_rng(41)
    m, r = rng.uniform(0.5, 2.0, 5), rng.normal(size=(5, 3))
    x, y, z = r.T
    products = [np.sum(m * (y**2 + z**2)), np.sum(m * (x**2 + z**2)), np.sum(m * (x**2 + y**2)),
                np.sum(m * x * y), np.sum(m * y * z), np.sum(m * x * z)]
    I = sum(mk * (rk @ rk * np.eye(3) - np.outer(rk, rk)) for mk, rk in zip(m, r))
    np.testing.assert_allclose(inertia_tensor(products), I, rtol=1e-14, atol=1e-14)
    assert inertia_products(I) == pytest.approx(products, rel=1e-14, abs=1e-14)
    # by hand: [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] = [1, 2, 3, 0.1, 0.2, 0.3]
    np.testing.assert_array_equal(inertia_tensor([1, 2, 3, 0.1, 0.2, 0.3]),
                                  [[1, -0.1, -0.3], [-0.1, 2, -0.2], [-0.3, -0.2, 3]])
    batch = rng.normal(size=(2, 4, 6))
    T = inertia_tensor(batch)
    assert T.shape == (2, 4, 3, 3)
    np.testing.assert_array_equal(T[1, 2], inertia_tensor(batch[1, 2]))


def test_messages_show_plain_numbers():
    with pytest.raises(cbkit.ModelError) as err:
        cbkit.Joint(cbkit.JointType.R, theta=np.float64("nan"), limits=(np.float64(1.0), np.float64(0.0)))
    assert "np.float64" not in str(err.value) and "lo > hi in [1.0, 0.0]" in str(err.value)
