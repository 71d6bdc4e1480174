"""The public design tables: frozen, documented field by field, and read by the Python step.

Each design exposes the numbers its step computes with as ``.table`` (the C export is written
from the same tables, ``tests/export/test_no_private_reads.py``). The step tests swap in a
table built from altered numbers and check that the step's output moves the way the closed
form of that step predicts: were there a private copy of the number, the output would not move.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from softwrist.control.allocation import TendonAllocator
from softwrist.control.disturbance_observer import DelayedESO, ObserverSettings
from softwrist.control.inverse_dynamics import IDMPC, IDMPCSettings
from softwrist.control.paths import LinePath
from softwrist.control.robust import RobustController
from softwrist.control.tendon_command import PairAllocation
from softwrist.model.compiled import CompiledWrist
from softwrist.model.params import WristParams
from softwrist.model.table import frozen_array

WRIST = WristParams(damping_ratio=0.1)


def _designs() -> dict[str, Any]:
    robust = RobustController(WRIST)
    paper = IDMPC(WRIST, IDMPCSettings())
    return {
        "CompiledWrist": CompiledWrist(WRIST),
        "TendonAllocator": paper.allocator,
        "LinearMPC": paper.mpc,
        "IDMPC": paper,
        "PairAllocation": PairAllocation(TendonAllocator(WRIST, 2.0), 4.0, 2.0, 30.0),
        "DelayedESO": robust.observer,
        "RobustController": robust,
    }


DESIGNS = _designs()


def _tables(table: Any) -> Iterator[Any]:
    """``table`` and every table nested in it."""
    yield table
    for f in dataclasses.fields(table):
        value = getattr(table, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            yield from _tables(value)


ALL_TABLES = {
    f"{name}:{type(t).__name__}": t for name, d in DESIGNS.items() for t in _tables(d.table)
}


@pytest.mark.parametrize("key", sorted(ALL_TABLES))
def test_table_is_frozen(key: str) -> None:
    table = ALL_TABLES[key]
    fields = dataclasses.fields(table)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(table, fields[0].name, None)
    arrays = [getattr(table, f.name) for f in fields]
    for arr in (a for a in arrays if isinstance(a, np.ndarray)):
        assert not arr.flags.writeable
        if arr.size:
            with pytest.raises(ValueError, match="read-only"):
                arr.flat[0] = 1.0


def _documented(doc: str) -> set[str]:
    """Names of the numpydoc ``Attributes`` section of ``doc``."""
    section = doc.split("Attributes\n")[1].split("\n\n    ")[0] if "Attributes\n" in doc else ""
    names: set[str] = set()
    for line in section.splitlines():
        m = re.match(r"^    ([A-Za-z_][\w, ]*) : ", line)
        if m:
            names |= {n.strip() for n in m.group(1).split(",")}
    return names


@pytest.mark.parametrize("key", sorted(ALL_TABLES))
def test_every_field_is_documented(key: str) -> None:
    cls = type(ALL_TABLES[key])
    missing = {f.name for f in dataclasses.fields(cls)} - _documented(cls.__doc__ or "")
    assert not missing, f"{cls.__name__} documents no {sorted(missing)}"


def test_the_documentation_check_can_fail() -> None:
    assert _documented("X.\n\n    Attributes\n    ----------\n    a, b : float\n        A.\n") == {
        "a",
        "b",
    }
    assert _documented("No section.") == set()


def test_compiled_wrist_computes_with_its_table() -> None:
    """At rest with no acceleration Q = kb u; with only a rate at u = 0, Q = beta u'."""
    cw = CompiledWrist(WRIST)
    u, rate, dk, db = 0.3, 2.0, 0.5, 0.01
    q0 = cw.inverse_dynamics(u, 0.0, 0.0, 0.0, 0.0, 0.0)[0]
    q0_rate = cw.inverse_dynamics(0.0, 0.0, rate, 0.0, 0.0, 0.0)[0]
    t = cw.table
    cw.table = dataclasses.replace(t, kb=t.kb + dk, beta=t.beta + db)
    assert cw.inverse_dynamics(u, 0.0, 0.0, 0.0, 0.0, 0.0)[0] - q0 == pytest.approx(dk * u)
    assert cw.inverse_dynamics(0.0, 0.0, rate, 0.0, 0.0, 0.0)[0] - q0_rate == pytest.approx(
        db * rate
    )
    s = t.sliding
    cw.table = dataclasses.replace(t, sliding=(s[0] + 1e-3, s[1], s[2]))
    # at u = 0, M11 = m(0) + s11: Q_x = (m0 + s11) u''_x
    assert cw.inverse_dynamics(0.0, 0.0, 0.0, 0.0, 4.0, 0.0)[0] == pytest.approx(
        (t.near.m0 + s[0] + 1e-3) * 4.0, rel=1e-12
    )


def test_allocator_computes_with_its_table() -> None:
    """With the lower bound raised by 1 N on a layout whose columns sum to zero (B 1 = 0), the
    same Q needs the same Delta: every tension rises by exactly 1 N."""
    a = TendonAllocator(WRIST, 1.0)
    assert np.allclose(a.B @ np.ones(a.B.shape[1]), 0.0, atol=1e-15)
    q = (0.02, 0.005)
    f0 = a.allocate_xy(*q).tensions
    t = a.table
    lo = t.lo + 1.0
    a.table = dataclasses.replace(t, lo=frozen_array(lo), offset=frozen_array(t.B @ lo))
    f1 = a.allocate_xy(*q).tensions
    assert np.allclose(f1 - f0, 1.0, atol=1e-12)


def test_pair_allocation_computes_with_its_table() -> None:
    """F_i = F_pre + (D + sqrt(D^2 + w^2)) / 2: raising F_pre by 1 N raises every tension by 1."""
    pa = PairAllocation(TendonAllocator(WRIST, 2.0), 4.0, 2.0, 30.0)
    q = np.array([0.01, -0.004])
    f0 = pa(q)
    pa.table = dataclasses.replace(pa.table, pretension=3.0)
    assert np.allclose(pa(q) - f0, 1.0, atol=1e-12)
    pa.table = dataclasses.replace(pa.table, smooth_width=0.0, pretension=0.0)
    net = pa.table.pairs[:, 2:] @ q  # w = 0, F_pre = 0: F_i = max(D, 0), F_j = max(-D, 0)
    i, j = pa.table.pairs[:, 0].astype(int), pa.table.pairs[:, 1].astype(int)
    f = pa(q)
    assert np.allclose(f[i], np.maximum(net, 0.0)) and np.allclose(f[j], np.maximum(-net, 0.0))


def test_idmpc_inner_loop_computes_with_its_table() -> None:
    """Q_alpha = (m(a) + m_t) v + m'(a) a'^2 / 2 + kb a + beta a': linear in kb, m_t, beta."""
    c = IDMPC(WRIST, IDMPCSettings(), 0.0)
    c.v = 3.0
    alpha, rate = 0.2, 0.5
    q0 = c.generalized_force(alpha, rate, 0.0)
    t = c.table
    c.table = dataclasses.replace(t, kb=t.kb + 0.1, m_tendons=t.m_tendons + 1e-4, beta=t.beta + 1)
    assert c.generalized_force(alpha, rate, 0.0) - q0 == pytest.approx(
        0.1 * alpha + 1e-4 * c.v + 1.0 * rate, rel=1e-9
    )
    c.table = t
    ulnar = c.tensions(alpha, rate, 0.0).demand
    g = math.pi / 2
    c.table = dataclasses.replace(t, direction=frozen_array((math.cos(g), math.sin(g))))
    flexion = c.tensions(alpha, rate, 0.0).demand  # Q = Q_alpha e(gamma): the plane turns
    assert flexion == pytest.approx([0.0, ulnar[0]], abs=1e-15)


def test_observer_computes_with_its_table() -> None:
    """injected = -D_inj e_hat'; predict z+ = phi z + gam w (identity phi, zero gam: z held)."""
    obs = DelayedESO(ObserverSettings(smoothing_s=0.0), 1e-2, 0.1, 1e-3, 1e-3)
    assert obs.dynamic
    obs.z[1] = (0.5, -0.25)
    t = obs.table
    obs.table = dataclasses.replace(t, d_inj=t.d_inj + 2.0)
    assert obs.injected() == pytest.approx(-(t.d_inj + 2.0) * np.array([0.5, -0.25]))
    z = obs.z.copy()
    obs.table = dataclasses.replace(t, phi=frozen_array(np.eye(3)), gam=frozen_array(np.zeros(3)))
    obs.predict(0.0, np.zeros(2))
    assert np.array_equal(obs.z, z)


def test_robust_controller_computes_with_its_table() -> None:
    """The outer MPC runs every ``table.every`` inner steps; the taut travel is the table's
    length map rho B^T u + kxx ux^2 + kyy uy^2 + kxy ux uy + c."""
    ctrl = RobustController(WRIST)
    ctrl.reset(LinePath())
    ctrl.table = dataclasses.replace(ctrl.table, every=3)
    runs = [ctrl.update(1e-3 * k, None).mpc is not None for k in range(10)]
    assert runs == [k % 3 == 0 for k in range(10)]
    n = ctrl.B.shape[1]
    rows = np.tile([2.0, 0.1, 0.2, 0.3, 1e-3], (n, 1))
    ctrl.table = dataclasses.replace(ctrl.table, length_map=frozen_array(rows))
    u = np.array([0.2, -0.1])
    want = 2.0 * (ctrl.B.T @ u) + 0.1 * 0.04 + 0.2 * 0.01 + 0.3 * -0.02 + 1e-3
    assert ctrl.taut_travel(u) == pytest.approx(want, abs=1e-15)


def test_robust_table_holds_the_parts_own_tables() -> None:
    """The sub-tables are the very objects the parts compute with (no copy to drift)."""
    ctrl = DESIGNS["RobustController"]
    assert ctrl.table.observer is ctrl.observer.table
    assert ctrl.table.mpc is ctrl.mpcs[0].table
    assert np.array_equal(ctrl.mpcs[1].table.K, ctrl.table.mpc.K)  # both axes: one design
    assert ctrl.table.B is ctrl.allocator.table.B


def test_mpc_step_computes_with_its_table() -> None:
    """f = F theta is the QP's linear term: with the F rows of ``table.K`` zeroed the QP is
    min 1/2 z^T H z (H positive definite, z = 0 feasible at rest), so z = 0 and the MV stays
    at u_prev = 0; with the real table the same reference moves it."""
    mpc = IDMPC(WRIST, IDMPCSettings()).mpc
    ref = np.column_stack([np.zeros(10), np.full(10, 0.5)])  # [alpha', alpha] rows
    mpc.reset(x0=np.zeros(2), u_prev=np.zeros(1))
    assert abs(mpc.step(None, ref, x=np.zeros(2)).u[0]) > 1e-3
    t = mpc.table
    k = np.array(t.K)
    k[: t.layout.nz] = 0.0
    mpc.table = dataclasses.replace(t, K=frozen_array(k))
    assert mpc.table.lower_const == t.lower_const  # the step's buffers keep their shape
    mpc.reset(x0=np.zeros(2), u_prev=np.zeros(1))
    assert mpc.step(None, ref, x=np.zeros(2)).u[0] == pytest.approx(0.0, abs=1e-12)
