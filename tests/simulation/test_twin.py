"""The MuJoCo twin against independent truth: CC statics, energy, a hand-built linear chain."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq

from softwrist.errors import ConfigError, ModelError
from softwrist.io.twin_export import export_mjcf
from softwrist.model.dynamics import sliding_inertia
from softwrist.model.inertia import inertia_profile
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.mjcf import TwinSettings, mjcf_from_params, rim_limit, twin_ideal
from softwrist.simulation.plant import Drive
from softwrist.simulation.twin import WristTwin, bending_from_rotation, stable_timestep

DISC_IX, DISC_IZ = 6.1e-7, 1.2e-6  # a 6 g, 40 mm x 5 mm disc [kg m^2]
BARE = WristParams(disc_inertia_x=DISC_IX, disc_inertia_z=DISC_IZ)
HAND = replace(BARE, payload=PayloadParams())
K_T = 2000.0  # series-elastic tendon stiffness [N/m]


def settled(p: WristParams, settings: TwinSettings | None = None) -> WristTwin:
    """A critically damped twin (fast settling for statics)."""
    return WristTwin(replace(p, damping_ratio=1.0), settings or twin_ideal())


def travel(x: list[float]) -> Drive:
    """Motor travel [m] on series-elastic tendons of stiffness K_T."""
    return Drive(travel=tuple(x), k_t=K_T)


# --- statics -------------------------------------------------------------------------------


@pytest.mark.parametrize("deg", [5.0, 15.0, 30.0, 45.0])
@pytest.mark.parametrize("gamma_deg", [0.0, 60.0])
def test_pure_moment_bends_by_m_over_kb(deg: float, gamma_deg: float) -> None:
    # CC statics: a tip couple M about the bending plane's normal bends the section by M / kb.
    alpha, g = math.radians(deg), math.radians(gamma_deg)
    tw = settled(BARE)
    m = BARE.stiffness * alpha
    tw.set_tip_wrench(np.zeros(3), m * np.array([-math.sin(g), math.cos(g), 0.0]))
    tw.advance(0.6)
    u = tw.bending()
    assert math.hypot(*u) == pytest.approx(alpha, rel=0.02)
    assert math.atan2(u[1], u[0]) == pytest.approx(g, abs=0.02)


def chain_pull_angle(force: float, p: WristParams) -> float:
    """Planar chain with mid-gap hinges: k_j theta = F (r cos(theta/2) + h/2 sin(theta/2))."""
    h = np.diff(np.concatenate([[0.0], p.disc_positions]))
    r = p.tendons.radius
    total = 0.0
    for hj in h:
        k = p.stiffness * p.length / hj

        def balance(th: float, k: float = k, hj: float = hj) -> float:
            return k * th - force * (r * math.cos(th / 2) + hj / 2 * math.sin(th / 2))

        total += brentq(balance, 0.0, 1.0)
    return total


def pull(p: WristParams, force: float) -> np.ndarray:
    tw = settled(p)
    tw.set_tensions([force, 0.0, 0.0, 0.0])
    tw.advance(0.6)
    return tw.bending()


@pytest.mark.parametrize("deg", [5.0, 20.0, 45.0])
def test_tendon_pull_in_a_hinge_plane_matches_the_chain_closed_form(deg: float) -> None:
    p = replace(BARE, tendons=replace(BARE.tendons, angles=(math.pi, *BARE.tendons.angles[1:])))
    force = p.stiffness * math.radians(deg) / p.tendons.radius
    u = pull(p, force)
    assert u[0] == pytest.approx(-chain_pull_angle(force, p), rel=1e-6)
    assert u[1] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("deg", [5.0, 20.0, 45.0])
def test_tendon_pull_matches_cc_balance(deg: float) -> None:
    # One tendon at phi = 225 deg pulls with F: the CC balance kb u = B F gives alpha = r F / kb.
    # The chain's moment arm r cos(t/2) + h/2 sin(t/2) grows with the bend (+3.4 % at 45 deg);
    # its Cardan hinge pairs turn an oblique bend by up to 1 deg.
    p = BARE
    force = p.stiffness * math.radians(deg) / p.tendons.radius
    u = pull(p, force)
    assert math.hypot(*u) == pytest.approx(math.radians(deg), rel=0.02 if deg <= 20.0 else 0.04)
    assert math.atan2(u[1], u[0]) == pytest.approx(-0.75 * math.pi, abs=0.02)


def test_tendon_shortening_is_the_chains_own() -> None:
    # Straight segments between holes: per gap L = h cos(t/2) - 2 x sin(t/2) for a hole at x.
    tw = settled(BARE)
    tw.set_tip_wrench(np.zeros(3), [0.0, BARE.stiffness * math.radians(30.0), 0.0])
    tw.advance(0.6)
    theta = tw.data.qpos[0::2]  # the y hinges (planar bend about y)
    h = np.diff(np.concatenate([[0.0], BARE.disc_positions]))
    x = BARE.tendons.radius * np.cos(BARE.tendons.angles)
    length = [np.sum(h * np.cos(theta / 2) - 2 * xi * np.sin(theta / 2)) for xi in x]
    np.testing.assert_allclose(tw.tendon_shortening(), BARE.length - np.asarray(length), atol=1e-9)


# --- dynamics ------------------------------------------------------------------------------


def test_undamped_free_vibration_conserves_energy() -> None:
    tw = WristTwin(HAND, replace(twin_ideal(), integrator="RK4", timestep=2e-4))
    tw.data.qpos[:] = np.tile([0.08, -0.05], 5)
    mujoco.mj_forward(tw.model, tw.data)
    e0 = sum(tw.energy())
    energies = []
    for _ in range(20):
        tw.advance(0.05)
        energies.append(sum(tw.energy()))
    assert e0 > 1e-3
    assert max(abs(e - e0) for e in energies) < 1e-5 * e0  # measured 2.2e-6 over 1 s


def hand_chain(p: WristParams, taut_tension: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Planar M, K of the lumped chain, by hand: rigid links on hinges at the mid-gaps."""
    s = np.asarray(p.disc_positions)
    h = np.diff(np.concatenate([[0.0], s]))
    z = s - h / 2
    n = s.size
    rho = p.rod_mass / p.length
    ends = np.append(z[1:], p.length)
    parts = []  # (link, mass, height, own transverse inertia)
    for j in range(n):
        seg = ends[j] - z[j]
        parts += [(j, p.disc_mass, s[j], p.disc_inertia_x)]
        parts += [(j, rho * seg, (z[j] + ends[j]) / 2, rho * seg**3 / 12)]
    if p.payload is not None:
        parts += [(n - 1, p.payload.mass, p.length + p.payload.com_offset, p.payload.inertia_x)]
    mass = np.zeros((n, n))
    for j, m, zc, inertia in parts:
        a = np.where(np.arange(n) <= j, zc - z, 0.0)  # d(x_c)/d(theta_i)
        b = (np.arange(n) <= j).astype(float)  # d(rotation)/d(theta_i)
        mass += m * np.outer(a, a) + inertia * np.outer(b, b)
    x = p.tendons.radius * np.cos(p.tendons.angles)
    mass += p.tendons.mass * np.sum(x**2) * np.ones((n, n))  # tendon sliding, m2 (dL/dt)^2 / 2
    stiff = np.diag(p.stiffness * p.length / h)
    if taut_tension:
        stiff += K_T * np.sum(x**2) * np.ones((n, n))
        d2 = [-hj / 4 for hj in h]  # d2/dt2 [h cos(t/2) - 2 x sin(t/2)] at 0, summed over holes
        stiff += taut_tension * p.tendons.count * np.diag(d2)
    return mass, stiff


def chain_frequencies(mass: np.ndarray, stiff: np.ndarray) -> np.ndarray:
    w2 = np.linalg.eigvals(np.linalg.solve(mass, stiff)).real
    return np.sort(np.sqrt(w2)) / (2 * math.pi)


def cc_frequency(p: WristParams, k_extra: float = 0.0) -> float:
    m0 = inertia_profile(p, 0.0).m + float(sliding_inertia(p)[0, 0])
    return math.sqrt((p.stiffness + k_extra) / m0) / (2 * math.pi)


@pytest.mark.parametrize("p", [BARE, HAND], ids=["bare", "hand"])
def test_modes_match_hand_linearisation_slack(p: WristParams) -> None:
    twin = WristTwin(p, twin_ideal()).mode_frequencies()
    hand = chain_frequencies(*hand_chain(p))
    np.testing.assert_allclose(twin[0::2], hand, rtol=1e-4)
    np.testing.assert_allclose(twin[1::2], hand, rtol=1e-4)  # the x-y pairs
    assert twin[0] == pytest.approx(cc_frequency(p), rel=0.45)  # CC's one mode: reported


@pytest.mark.parametrize("p", [BARE, HAND], ids=["bare", "hand"])
def test_modes_match_hand_linearisation_taut(p: WristParams) -> None:
    tw = WristTwin(p, twin_ideal())
    tw.apply(travel([2.0 / K_T] * 4))  # about 2 N of pretension in each tendon
    t0 = tw.tension_now()
    assert np.all(t0 > 1.5)
    np.testing.assert_allclose(t0, t0[0])
    twin = tw.mode_frequencies()
    hand = chain_frequencies(*hand_chain(p, taut_tension=float(t0[0])))
    np.testing.assert_allclose(twin[0::2], hand, rtol=1e-4)
    assert twin[0] > WristTwin(p, twin_ideal()).mode_frequencies()[0] * 1.1


# --- actuation and imperfections -----------------------------------------------------------


def test_stepper_tendons_pull_never_push() -> None:
    tw = settled(BARE)
    tw.apply(travel([1e-3, 0.0, 0.0, 0.0]))
    tw.advance(0.6)
    f = tw.tension_now()
    assert f[0] > 0.5
    # The two in the neutral plane shorten (chords: h (1 - cos(t/2)) a gap): slack.
    np.testing.assert_array_equal(f[[1, 3]], 0.0)
    assert np.all(tw.tendon_shortening()[[1, 3]] > 0.0)
    # Series-elastic, T = k_t max(x - q, 0): the pulled one, and the opposite one (x = 0)
    # stretched by the bend.
    q = tw.tendon_shortening()
    assert f[0] == pytest.approx(K_T * (1e-3 - q[0]), rel=1e-9)
    assert q[2] < 0.0 and f[2] == pytest.approx(-K_T * q[2], rel=1e-9)
    tw.apply(travel([-2e-3, 0.0, 0.0, 0.0]))  # paying out: the tendon goes slack, never pushes
    tw.advance(0.6)
    np.testing.assert_array_equal(tw.tension_now(), 0.0)
    assert math.hypot(*tw.bending()) < 1e-6


def test_slack_is_taken_up_before_the_tendon_pulls() -> None:
    tw = settled(BARE, replace(twin_ideal(), tendon_slack=5e-4))
    tw.apply(travel([4e-4, 0.0, 0.0, 0.0]))
    tw.advance(0.3)
    assert tw.tension_now()[0] == 0.0 and math.hypot(*tw.bending()) < 1e-9
    tw.apply(travel([1e-3, 0.0, 0.0, 0.0]))
    tw.advance(0.3)
    assert tw.tension_now()[0] > 0.3


def test_friction_gives_hysteresis() -> None:
    # The same tension reached from below and from above leaves two different bends.
    tw = settled(BARE, replace(twin_ideal(), friction=0.3))
    bends = {}
    for name, path in (("down", [0.0, 20.0, 10.0]), ("up", [0.0, 5.0, 10.0])):
        tw.reset()
        for f in path:
            tw.set_tensions([f, 0.0, 0.0, 0.0])
            tw.advance(0.4)
        bends[name] = math.hypot(*tw.bending())
    assert bends["down"] > bends["up"] * 1.05
    free = settled(BARE)
    free.set_tensions([10.0, 0.0, 0.0, 0.0])
    free.advance(0.4)
    assert bends["up"] < math.hypot(*free.bending()) < bends["down"]


def test_stiffness_spread_is_seeded() -> None:
    a = WristTwin(BARE, TwinSettings(seed=3)).model.jnt_stiffness.copy()
    b = WristTwin(BARE, TwinSettings(seed=3)).model.jnt_stiffness.copy()
    c = WristTwin(BARE, TwinSettings(seed=4)).model.jnt_stiffness.copy()
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    ideal = WristTwin(BARE, twin_ideal()).model.jnt_stiffness
    np.testing.assert_allclose(ideal, BARE.stiffness * 5)
    spread = WristTwin(
        BARE, TwinSettings(stiffness_spread=0.2, stiffness_scale=0.8, torsion_ratio=None)
    )
    k = spread.model.jnt_stiffness / (BARE.stiffness * 5)
    assert np.all(np.abs(k - 0.8) <= 0.2 * 0.8) and np.ptp(k) > 0.1  # 0.8 (1 +- 0.2)


def test_torsional_compliance_twists_under_an_axial_torque() -> None:
    s = replace(twin_ideal(), torsion_ratio=0.77)
    tw = settled(BARE, s)
    tw.set_tip_wrench(np.zeros(3), [0.0, 0.0, 0.01])
    tw.advance(0.6)
    r = tw.tip_pose()[:3, :3]
    twist = math.atan2(r[1, 0], r[0, 0])
    assert twist == pytest.approx(0.01 / (0.77 * BARE.stiffness), rel=1e-3)
    rigid = settled(BARE)
    rigid.set_tip_wrench(np.zeros(3), [0.0, 0.0, 0.01])
    rigid.advance(0.2)
    assert abs(math.atan2(rigid.tip_pose()[1, 0], rigid.tip_pose()[0, 0])) < 1e-12


def test_disc_contact_stops_a_large_bend() -> None:
    # 13 mm discs in 15 mm gaps: the rims close 2 mm at R theta, about 0.1 rad a gap.
    thick = replace(twin_ideal(), disc_contact=True, disc_thickness=0.013)
    moment = [0.0, BARE.stiffness * math.radians(60.0), 0.0]
    tw = settled(BARE, thick)
    tw.set_tip_wrench(np.zeros(3), moment)
    tw.advance(0.6)
    free = settled(BARE)
    free.set_tip_wrench(np.zeros(3), moment)
    free.advance(0.6)
    assert math.hypot(*free.bending()) == pytest.approx(math.radians(60.0), rel=1e-3)
    # All five gaps at the rims' limit 2 asin((h - t) / 2R) = 0.1 rad; the soft limit gives
    # 4.6 % under this moment (measured). A limit constraint holds them.
    stop = 5 * rim_limit(0.015, BARE.disc_radius, 0.013)
    assert stop == pytest.approx(0.5, rel=0.01)
    assert math.hypot(*tw.bending()) == pytest.approx(stop * 1.046, rel=0.01)
    assert mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT in tw.data.efc_type


def test_an_unstable_twin_raises_and_leaves_no_mujoco_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A 5 ms step is ten times the explicit springs' limit 2 / omega for the 600 Hz mode.
    # MuJoCo would reset the state silently and append MUJOCO_LOG.TXT to the working directory.
    monkeypatch.chdir(tmp_path)
    tw = WristTwin(BARE, replace(twin_ideal(), timestep=5e-3))
    tw.set_tensions([5.0, 0.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="unstable .*QACC.*twin.timestep = 0.005 s"):
        tw.advance(0.2)
    assert not np.all(np.isfinite(tw.data.qpos))  # not reset to rest behind the caller's back
    tw.reset()
    tw.advance(0.01)
    np.testing.assert_array_equal(tw.state(), 0.0)
    stable = WristTwin(BARE, twin_ideal())
    stable.set_tensions([float("nan"), 0.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="CTRL"):
        stable.advance(0.01)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_the_automatic_step_is_the_longest_stable_one(zeta: float) -> None:
    # The closed form of the Euler step with implicit damping on a mode (w, zeta): stable for
    # (w h)^2 < 4 + 4 zeta w h; the chain's damping is stiffness-proportional, so its
    # zeta_i = zeta_1 w_i / w_1, and the twin keeps a margin of 1.5 on every spring.
    p = replace(BARE, damping_ratio=zeta)
    tw = WristTwin(p, TwinSettings())
    w = 2 * math.pi * WristTwin(p, replace(TwinSettings(), timestep=1e-4)).mode_frequencies()
    w = w * math.sqrt(1.5)
    z = zeta * w / w[0]

    def stable(h: float) -> bool:
        return bool(np.all((w * h) ** 2 < 4 + 4 * z * w * h))

    assert stable(tw.dt) and (tw.dt == 5e-4 or not stable(2 * tw.dt))
    assert tw.dt == (2.5e-4 if zeta == 0.0 else 5e-4)  # 600 Hz undamped: 2 / w = 5.3e-4 s


def test_a_stiff_undamped_chain_gets_a_shorter_step_and_stays_stable() -> None:
    stiff = replace(twin_ideal(), stiffness_scale=10.0)  # fastest mode near 1.9 kHz
    tw = WristTwin(BARE, stiff)
    assert tw.dt == 1.25e-4
    w = 2 * math.pi * tw.mode_frequencies()[-1]
    assert 2 / w < 2.5e-4  # the fixed step of before is past the explicit springs' limit
    assert stable_timestep(tw.linearization(), stiffness_margin=1.0) == 1.25e-4
    tw.set_tensions([20.0, 0.0, 0.0, 0.0])
    tw.advance(0.3)
    assert np.all(np.isfinite(tw.state()))
    fixed = WristTwin(BARE, replace(stiff, timestep=2.5e-4))
    fixed.set_tensions([20.0, 0.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="unstable"):
        fixed.advance(0.3)


def test_gravity_sags_the_hand_towards_gravity() -> None:
    p = replace(HAND, gravity_on=True)
    tw = settled(p)
    tw.advance(3.0)
    u = tw.bending()
    assert u[1] < -0.05 and abs(u[0]) < 1e-9  # gravity is -y: the hand droops towards -y
    assert tw.tip_pose()[1, 3] < 0.0


# --- model building ------------------------------------------------------------------------


def test_bending_from_rotation_inverts_the_cc_tip_tangent() -> None:
    from softwrist.model.kinematics import rotation_from_curvature

    rng = np.random.default_rng(0)
    for u in rng.uniform(-1.2, 1.2, (20, 2)):
        np.testing.assert_allclose(
            bending_from_rotation(rotation_from_curvature(*u)), u, atol=1e-12
        )


def test_mjcf_masses_add_up_and_reload() -> None:
    xml = mjcf_from_params(HAND, TwinSettings(), K_T)
    m = mujoco.MjModel.from_xml_string(xml)
    first_half = HAND.rod_mass * 0.0075 / HAND.length  # on the base, does not move
    assert float(np.sum(m.body_mass)) == pytest.approx(HAND.total_mass_moving - first_half)
    assert m.ntendon == 4 and m.nu == 4
    np.testing.assert_allclose(m.tendon_stiffness, K_T)


def test_twin_needs_the_last_disc_at_the_tip() -> None:
    p = replace(BARE, disc_positions=(0.015, 0.03, 0.045, 0.06))
    with pytest.raises(ConfigError, match="disc_positions"):
        WristTwin(p)


def test_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match="twin.friction"):
        TwinSettings(friction=-0.1)
    with pytest.raises(ConfigError, match="twin.integrator"):
        TwinSettings(integrator="euler")


def test_export_writes_mjcf_that_mujoco_loads(tmp_path: Path) -> None:
    out = export_mjcf(HAND, tmp_path / "wrist.xml")
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nbody == 8 and m.ntendon == 4  # world, base, 5 links, hand
    with pytest.raises(ConfigError, match="does not exist"):
        export_mjcf(HAND, tmp_path / "missing" / "wrist.xml")
