"""The MuJoCo twin beside the CC model: validation figures and speed.

Run:  .venv/bin/python benchmarks/bench_twin.py [--duration 10] [--repeats 3] [--speed-only]

Prints (docs/twin.md quotes them): the static tip angle under a pure tip moment and under one
tendon's pull against the CC statics; energy drift of undamped free vibration; the mode
frequencies of the twin and the CC model's one mode, bare and with the hand, tendons slack and
taut; tendon length change of the chain against the CC formula r alpha cos(gamma - phi); sag
under gravity with the hand; and the real-time factor of a 35 deg ulnar move (quintic, 1.3 s,
open-loop feedforward of the CC statics at 1 kHz) for the twin and the CC plant of the rig
simulator, on one core.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import replace

import mujoco
import numpy as np
from scipy.optimize import fsolve

from softwrist.control.reference import Reference
from softwrist.model.dynamics import actuation_matrix, gravity_gradient, sliding_inertia
from softwrist.model.inertia import inertia_profile
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.mjcf import TwinSettings, twin_ideal, twin_paper_rig
from softwrist.simulation.plant import CCPlant, Drive, Plant
from softwrist.simulation.rig import ActuationSettings, StepperBank
from softwrist.simulation.rig_loop import MultiStepPlant
from softwrist.simulation.twin import WristTwin

BARE = WristParams(disc_inertia_x=6.1e-7, disc_inertia_z=1.2e-6)
HAND = replace(BARE, payload=PayloadParams())
DEGS = (10.0, 20.0, 30.0, 45.0)
K_T = 2000.0


def damped(p: WristParams, s: TwinSettings | None = None) -> WristTwin:
    return WristTwin(replace(p, damping_ratio=1.0), s or twin_ideal())


def statics() -> None:
    print("\nStatics, twin-ideal vs CC (alpha = M / kb; alpha = r F / kb for one tendon)")
    print(
        f"{'alpha_CC deg':>12} {'moment err %':>13} {'pull deg':>9} {'pull err %':>11} {'gamma err deg':>14}"
    )
    for deg in DEGS:
        a = math.radians(deg)
        tw = damped(BARE)
        tw.set_tip_wrench(np.zeros(3), [0.0, BARE.stiffness * a, 0.0])
        tw.advance(0.6)
        e_m = (math.hypot(*tw.bending()) / a - 1) * 100
        tw = damped(BARE)
        tw.set_tensions([BARE.stiffness * a / BARE.tendons.radius, 0.0, 0.0, 0.0])
        tw.advance(0.6)
        u = tw.bending()
        ap = math.hypot(*u)
        dg = math.degrees(math.atan2(u[1], u[0]) + 0.75 * math.pi)
        print(
            f"{deg:12.0f} {e_m:13.2e} {math.degrees(ap):9.3f} {(ap / a - 1) * 100:11.2f} {dg:14.3f}"
        )


def energy() -> None:
    print("\nUndamped free vibration with the hand (joints at 0.08 / -0.05 rad), 1 s")
    for integ, dt in (("RK4", 2e-4), ("RK4", 5e-4), ("implicitfast", 2.5e-4)):
        tw = WristTwin(HAND, replace(twin_ideal(), integrator=integ, timestep=dt))
        tw.data.qpos[:] = np.tile([0.08, -0.05], 5)
        mujoco.mj_forward(tw.model, tw.data)
        e0 = sum(tw.energy())
        drift = 0.0
        for _ in range(100):
            tw.advance(0.01)
            drift = max(drift, abs(sum(tw.energy()) - e0))
        print(f"  {integ:>12} dt {dt:.1e} s: E0 = {e0:.4e} J, max |dE| / E0 = {drift / e0:.1e}")


def cc_hz(p: WristParams, k_extra: float = 0.0) -> float:
    m0 = inertia_profile(p, 0.0).m + float(sliding_inertia(p)[0, 0])
    return math.sqrt((p.stiffness + k_extra) / m0) / (2 * math.pi)


def modes() -> None:
    print("\nMode frequencies [Hz] (twin: one per x-y pair; CC: its one mode)")
    b = actuation_matrix(BARE)
    k_taut = K_T * float(b[0] @ b[0])  # tendon springs about one bending axis
    for name, p in (("bare", BARE), ("hand", HAND)):
        slack = WristTwin(p, twin_ideal()).mode_frequencies()[0::2]
        taut_twin = WristTwin(p, twin_ideal())
        taut_twin.apply(Drive(travel=(2.0 / K_T,) * 4, k_t=K_T))
        taut = taut_twin.mode_frequencies()[0::2]
        t0 = taut_twin.tension_now()[0]
        print(f"  {name} slack: twin {np.array2string(slack, precision=1)}; CC {cc_hz(p):.1f}")
        print(f"  {name} taut ({t0:.2f} N each, k_t {K_T:g} N/m): twin "
              f"{np.array2string(taut, precision=1)}; CC {cc_hz(p, k_taut):.1f}")  # fmt: skip


def tendon_lengths() -> None:
    print("\nTendon shortening [mm], pure bend at gamma = 0 (tendons at 225, 135, 45, 315 deg)")
    print(f"{'alpha deg':>9} {'twin':>36} {'CC r a cos(g - phi)':>36}")
    for deg in DEGS:
        tw = damped(BARE)
        tw.set_tip_wrench(np.zeros(3), [0.0, BARE.stiffness * math.radians(deg), 0.0])
        tw.advance(0.6)
        cc = BARE.tendons.radius * math.radians(deg) * np.cos(BARE.tendons.angles)
        fmt = {"float_kind": lambda x: f"{x:7.3f}"}
        print(f"{deg:9.0f} {np.array2string(tw.tendon_shortening() * 1e3, formatter=fmt):>36} "
              f"{np.array2string(cc * 1e3, formatter=fmt):>36}")  # fmt: skip


def sag() -> None:
    print("\nSag under gravity (-y, forearm horizontal) with the hand, no tension")
    p = replace(HAND, gravity_on=True)
    tw = damped(p)
    tw.advance(4.0)
    u = tw.bending()

    def balance(x: np.ndarray) -> np.ndarray:
        return p.stiffness * x + gravity_gradient(p, x)

    cc = fsolve(balance, np.array([0.0, -0.1]), xtol=1e-12)
    print(
        f"  twin: alpha {math.degrees(math.hypot(*u)):.2f} deg, tip y {tw.tip_pose()[1, 3] * 1e3:.2f} mm"
    )
    print(f"  CC:   alpha {math.degrees(math.hypot(*cc)):.2f} deg")


def _run_plant(
    plant: Plant, drives: np.ndarray, bank: StepperBank | None, dt: float, window: int
) -> np.ndarray:
    """Drive ``plant`` for one row of ``drives`` a millisecond: motor targets [m] of ``bank``'s
    steppers, or (``bank`` None) ideal tensions [N]; plant steps of ``dt`` [s], as the rig
    simulator takes them (``step_many`` of a :class:`MultiStepPlant`, else ``step`` after the
    bank's ``advance``). Returns the CPU time of the process [s] of every ``window`` rows."""
    n_sub = round(1e-3 / dt)
    plant.reset()
    multi = isinstance(plant, MultiStepPlant)
    stamps = [time.process_time()]
    drive = bank.drive if bank is not None else Drive(tensions=tuple(drives[0]))
    for k, row in enumerate(drives):
        if bank is None:
            drive = Drive(tensions=tuple(row))
        else:
            bank.command(row)  # step_many moves the motors and pulls on their travel
        if multi:
            plant.step_many(k * n_sub, n_sub, dt, drive, bank)  # type: ignore[attr-defined]
        else:
            for i in range(n_sub):
                if bank is not None:
                    bank.advance(dt)
                    drive = bank.drive
                plant.step(k * 1e-3 + i * dt, dt, drive)
        if (k + 1) % window == 0:
            stamps.append(time.process_time())
    return np.diff(stamps)


def move(duration: float, repeats: int) -> None:
    window = 100  # [ms]
    print(
        f"\nReal-time factor, 35 deg ulnar move, {repeats} x {duration:g} s (steppers, k_t "
        f"{K_T:g} N/m, zeta 0.05)\n  the plant alone through the Plant interface, the CC "
        f"statics' feedforward at 1 kHz; CPU time of every {window} ms of simulated time, the "
        "plants interleaved"
    )
    p = replace(BARE, damping_ratio=0.05)
    ref = Reference(kind="quintic", start=0.0, target=math.radians(35.0), duration=1.3)
    b = actuation_matrix(p)
    ts = np.arange(0.0, duration, 1e-3)
    alpha = ref(ts)[0]
    force = np.outer(p.stiffness * alpha / (2 * b[0, 2]), [0.0, 0.0, 1.0, 1.0])
    travel = np.outer(alpha, b[0]) + force / K_T
    stepper = ActuationSettings(mode="stepper")
    plants: list[tuple[str, Plant, bool, float]] = [
        ("CC plant (CCPlant, RK4 5e-4)", CCPlant(p), True, 5e-4),
        ("twin-ideal", WristTwin(p, twin_ideal()), True, 1e-3),
        ("twin-ideal, ideal tension", WristTwin(p, twin_ideal()), False, 1e-3),
        ("twin (default imperfections)", WristTwin(p, TwinSettings()), True, 1e-3),
        ("twin (paper-rig)", WristTwin(p, twin_paper_rig()), True, 1e-3),
    ]
    cpu: dict[str, list[np.ndarray]] = {name: [] for name, *_ in plants}
    final: dict[str, float] = {}
    for _ in range(repeats):
        for name, plant, motors, dt in plants:
            bank = StepperBank(stepper, p.tendons.count) if motors else None
            cpu[name].append(_run_plant(plant, travel if motors else force, bank, dt, window))
            x = plant.state()
            final[name] = math.degrees(math.hypot(x[0], x[1]))
    print(
        f"  {'plant':<30} {'CPU s':>7} {'x real time':>11} {'median':>7} {'p99':>6} "
        f"{'final alpha deg':>16}"
    )
    for name, runs in cpu.items():
        w = np.concatenate(runs)
        rtf = window * 1e-3 / w
        print(
            f"  {name:<30} {w.sum() / repeats:7.3f} {duration * repeats / w.sum():11.1f} "
            f"{np.median(rtf):7.1f} {np.percentile(rtf, 1):6.1f} {final[name]:16.3f}"
        )
    print("  (x real time: the whole runs; median and p99 over the windows: 99 % run faster)")


def closed_loop(duration: float, repeats: int) -> None:
    """CPU time of the default design's closed loop on the rig (steppers, camera) of the 35 deg
    move: the robust controller in Python and, where the export compiles, its C library."""
    from softwrist.control.paths import LinePath
    from softwrist.simulation.controllers import DEFAULT_CONTROLLER, make_controller
    from softwrist.simulation.rig import rig_preset
    from softwrist.simulation.rig_loop import simulate_rig

    p = replace(BARE, damping_ratio=0.05)
    rig = rig_preset(0)
    path = LinePath(Reference(kind="quintic", target=math.radians(35.0), duration=1.3), 0.0)
    makers = {"Python": lambda: make_controller(DEFAULT_CONTROLLER, p, 0.0, rig)}
    try:
        from softwrist.export.registry import c_factory

        factory = c_factory(DEFAULT_CONTROLLER)
        factory(p, 0.0, rig)  # compiled once, outside the timing
        makers["C library"] = lambda: factory(p, 0.0, rig)
    except Exception as exc:  # no C compiler: the row says why
        print(f"  (the C controller is not available: {type(exc).__name__}: {exc})")
    plants: list[tuple[str, Callable[[], Plant]]] = [
        ("CC plant", lambda: CCPlant(p)),
        ("twin (default)", lambda: WristTwin(p, TwinSettings())),
    ]
    print(
        f"\nClosed loop: the default design ({DEFAULT_CONTROLLER}) on the rig (steppers, 30 Hz "
        f"camera), 35 deg ulnar move, {repeats} x {duration:g} s, rig step {rig.dt:g} s"
    )
    print(f"  {'controller':<10} {'plant':<16} {'CPU s':>7} {'x real time':>11} {'RMSE rad':>9}")
    for cname, make in makers.items():
        for pname, plant in plants:
            cpu, rmse = [], 0.0
            for _ in range(repeats):
                ctrl, pl = make(), plant()
                t0 = time.process_time()
                r = simulate_rig(pl, ctrl, path, rig, duration)
                cpu.append(time.process_time() - t0)
                err = r.alpha - r.alpha_ref
                rmse = float(np.sqrt(np.mean(err**2)))
            total = sum(cpu)
            print(f"  {cname:<10} {pname:<16} {total / repeats:7.3f} "
                  f"{duration * repeats / total:11.1f} {rmse:9.2e}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="length of the move run [s]")
    ap.add_argument("--repeats", type=int, default=3, help="runs of the move per plant")
    ap.add_argument("--speed-only", action="store_true", help="only the real-time factors")
    ap.add_argument("--no-loop", action="store_true", help="without the closed-loop rows")
    args = ap.parse_args()
    print(f"bench_twin: {platform.node()} ({platform.machine()}, {os.cpu_count()} CPUs), "
          f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}, "
          f"load {os.getloadavg()[0]:.2f}")  # fmt: skip
    if not args.speed_only:
        statics()
        energy()
        modes()
        tendon_lengths()
        sag()
    move(args.duration, args.repeats)
    if not args.no_loop:
        closed_loop(args.duration, args.repeats)


if __name__ == "__main__":
    main()
