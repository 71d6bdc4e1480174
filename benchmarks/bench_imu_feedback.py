"""The default design fed by the proprioceptive estimate instead of the camera
(docs/imu-feedback.md): the issue's two IMU-feedback criteria, measured.

(a) The 35 degree move on the fixed base, 10 s, the rig preset (steppers on series-elastic
tendons; its 30 Hz camera with latency, noise and dropped frames), the default wrist with the
0.4 kg hand (the estimator's load model is the hand's), on the constant-curvature plant and on
the default MuJoCo twin (friction 0.1, 5 % spring spread, torsion, slack, disc contact): the
RMSE of the true angle against the reference with the camera feedback and with the IMU feedback,
their ratio (the issue: <= 1.5), and, of the IMU run, the final error and the RMS error of the
estimate the design received (every estimator frame against the plant's true bending then).

(b) The S-bend hold: the undamped, frictionless twin (``--twin ideal``) with the hand, springs
1.0x and 0.7x the model's, the 35 degree move and a 60 s hold, the gyro damping on (zeta 0.1),
with the camera feedback and with the IMU feedback: the error's standard deviation over the last
10 s (the issue: <= 1e-3 rad), its largest value there, the estimate's RMS error over the last
10 s, and where a run diverged.

The IMUs are the default sensor set's (two ICM-42688-P with their full error model, seed 0), read
from MuJoCo's own gyro and accelerometer sensors on the twin and from the kinematics on the CC
plant, every 1 ms; the motor step counts are the steppers'.

    .venv/bin/python benchmarks/bench_imu_feedback.py [--hold S] [--write-figures]
    .venv/bin/python benchmarks/bench_imu_feedback.py --statics [--write-figures]
    .venv/bin/python benchmarks/bench_imu_feedback.py --trace [--write-figures]

``--statics``: why the estimate is off where it is. With gravity off (every preset) nothing in
the socket or the hand measures the bend absolutely but the tendons: the estimator's only anchor
is the model's statics of the step counts (``quasi_static_bending``, the bend at which the motors'
travel holds the controller's model). Per plant: the camera-fed move and hold (5 s, the gyro
damping on, so the undamped twin comes to rest), then that statics of the motors' final travel
against the plant's true bend at the end: the bias an estimate anchored on the model inherits.

``--trace``: how the 0.7x IMU-fed hold of (b) diverges. The estimator's state along the run (its
public attributes): the estimate's error, the held mass it believes, the load changes its
innovation test has declared, the norm of its hand-gyro bias and of its hand accelerometer's
bias, at a few instants.

The eight runs go two at a time; the 60 s twin runs with the IMU feedback cost about 2-3 CPU
minutes each.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np

from figures import load, print_table, sci, write_figure
from softwrist.control.proprioception import quasi_static_bending
from softwrist.control.rate_damping import RateDampingSettings
from softwrist.control.reference import Reference
from softwrist.io.controller_config import load_controller
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.mjcf import twin_preset
from softwrist.simulation.plant import Drive
from softwrist.simulation.rig import StepperBank, rig_preset
from softwrist.simulation.sensors import imu_feed
from softwrist.simulation.study import Case, run_case

HAND = WristParams(payload=PayloadParams())
ZETA = 0.1
SPRINGS = (1.0, 0.7)
MOVE_COLUMNS = ["plant", "camera RMSE [rad]", "IMU RMSE [rad]", "ratio (<= 1.5)",
                "IMU final error [rad]", "estimate RMS error [rad]"]  # fmt: skip
HOLD_COLUMNS = ["springs", "feedback", "std, last 10 s [rad] (<= 1e-3)",
                "max error, last 10 s [rad]", "estimate RMS error, last 10 s [rad]",
                "diverged at [s]"]  # fmt: skip


def run(plant: str, feedback: str, springs: float = 1.0, hold: float = 0.0) -> dict[str, Any]:
    """One run (module docstring): ``plant`` "cc" or a twin preset, ``hold`` > 0 the S-bend
    hold with the gyro damping (else the 10 s move); its figures."""
    frames: list[tuple[float, float, float]] = []  # t, |u_est - u_true|, alpha_true
    read = imu_feed.ImuFeedback.read

    def spy(self: imu_feed.ImuFeedback, t: float, drive: Drive) -> Any:
        out = read(self, t, drive)
        if out[0] is not None:
            u = self.feed.plant.state()[:2]
            frames.append((t, float(np.linalg.norm(out[0].u - u)), float(np.hypot(*u))))
        return out

    imu_feed.ImuFeedback.read = spy  # type: ignore[method-assign]
    cs = load_controller(None)
    move = cs.reference.move_time
    ref = Reference(kind="quintic", target=cs.reference.target, duration=move)
    wrist = replace(HAND, stiffness=springs * HAND.stiffness)
    case = Case(f"{plant} {feedback}", "ulnar", wrist, HAND, cs.controller, ref,
                move + hold if hold else 10.0, preset="rig",
                twin=None if plant == "cc" else twin_preset(plant), feedback=feedback,
                gyro_damping=RateDampingSettings(zeta=ZETA) if hold else None)  # fmt: skip
    r, m = run_case(case)
    e = r.alpha - r.alpha_ref
    last = r.t >= r.t[-1] - 10.0
    est = np.array(frames).reshape(-1, 3)
    late = est[:, 0] >= r.t[-1] - 10.0
    return {
        "rmse": m.rmse_rad,
        "final": float(abs(e[-1])),
        "std": float(np.std(e[last])),
        "max": float(np.max(np.abs(e[last]))),
        "est": float(np.sqrt(np.mean(est[:, 1] ** 2))) if len(est) else None,
        "est_late": float(np.sqrt(np.mean(est[late, 1] ** 2))) if late.any() else None,
        "diverged": r.diverged_at,
    }


STATICS_COLUMNS = ["plant", "springs", "true bend at the end [rad]",
                   "model statics of the step counts [rad]", "difference [rad]"]  # fmt: skip
STATICS_PLANTS = (("cc", 1.0), ("default", 1.0), ("ideal", 1.0), ("ideal", 0.7))


def statics(plant: str, springs: float) -> list[str]:
    """A ``--statics`` row (module docstring)."""
    banks: list[StepperBank] = []
    reset = StepperBank.reset

    def spy(self: StepperBank, travel: Any) -> None:
        banks.append(self)
        reset(self, travel)

    StepperBank.reset = spy  # type: ignore[method-assign]
    cs = load_controller(None)
    ref = Reference(kind="quintic", target=cs.reference.target, duration=cs.reference.move_time)
    wrist = replace(HAND, stiffness=springs * HAND.stiffness)
    case = Case(plant, "ulnar", wrist, HAND, cs.controller, ref, 5.0, preset="rig",
                twin=None if plant == "cc" else twin_preset(plant),
                gyro_damping=RateDampingSettings(zeta=ZETA))  # fmt: skip
    r, _ = run_case(case)
    rig = rig_preset(0)
    spm, k_t = rig.actuation.stepper.steps_per_metre, rig.actuation.spring.k_t_n_per_m
    u = np.array([r.ux[-1], r.uy[-1]])
    steps = np.asarray(banks[-1].travel) * spm
    model = quasi_static_bending(HAND, steps, spm, k_t, u0=u)
    label = "CC" if plant == "cc" else f"twin ({plant})"
    return [label, f"{springs:.1f}x", f"{np.hypot(*u):.4f}", f"{np.hypot(*model):.4f}",
            sci(float(np.linalg.norm(model - u)))]  # fmt: skip


TRACE_COLUMNS = ["t [s]", "estimate error [rad]", "true bend [rad]", "held mass [kg]",
                 "load changes", "hand gyro bias [rad/s]", "hand accel bias [m/s^2]"]  # fmt: skip
TRACE_TIMES = (0.5, 1.5, 3.0, 5.0, 12.0, 20.0, 26.0)


def trace() -> list[list[str]]:
    """The ``--trace`` rows (module docstring)."""
    rows: list[list[str]] = []
    read = imu_feed.ImuFeedback.read

    def spy(self: imu_feed.ImuFeedback, t: float, drive: Drive) -> Any:
        out = read(self, t, drive)
        due = [x for x in TRACE_TIMES if x <= t + 1e-9 and x > t - 0.01 + 1e-9]
        if out[0] is not None and due:
            u, e = self.feed.plant.state()[:2], self.estimator
            rows.append([f"{t:.2f}", sci(float(np.linalg.norm(out[0].u - u))),
                         f"{np.hypot(*u):.3f}", f"{e.mass:+.2f}", str(e.load_changes),
                         sci(float(np.linalg.norm(e.bias_h))),
                         sci(float(np.linalg.norm(e.accel_bias)))])  # fmt: skip
        return out

    imu_feed.ImuFeedback.read = spy  # type: ignore[method-assign]
    cs = load_controller(None)
    ref = Reference(kind="quintic", target=cs.reference.target, duration=cs.reference.move_time)
    wrist = replace(HAND, stiffness=0.7 * HAND.stiffness)
    case = Case("trace", "ulnar", wrist, HAND, cs.controller, ref, max(TRACE_TIMES) + 0.5,
                preset="rig", twin=twin_preset("ideal"), feedback="imu",
                gyro_damping=RateDampingSettings(zeta=ZETA))  # fmt: skip
    run_case(case)
    return rows


def main() -> None:
    """Run (a) and (b), print the tables (and write the figure)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hold", type=float, default=60.0, help="hold after the move [s]")
    parser.add_argument("--write-figures", action="store_true")
    parser.add_argument("--statics", action="store_true", help="the model statics' bias only")
    parser.add_argument("--trace", action="store_true", help="the 0.7x IMU-fed hold's estimator")
    args = parser.parse_args()
    start = load()
    if args.trace:
        trows = trace()
        print_table(TRACE_COLUMNS, trows)
        if args.write_figures:
            path = write_figure(
                "imu-feedback-trace", "benchmarks/bench_imu_feedback.py --trace --write-figures",
                columns=TRACE_COLUMNS, rows=trows, load_at_start=start,
                note="twin ideal, springs 0.7x, the hand, IMU feedback with gyro damping zeta "
                "0.1; the estimator's state along the run",
            )  # fmt: skip
            print(f"wrote {path}")
        return
    if args.statics:
        with ProcessPoolExecutor(2) as pool:
            srows = list(pool.map(statics, *zip(*STATICS_PLANTS, strict=True)))
        print_table(STATICS_COLUMNS, srows)
        if args.write_figures:
            values = {f"{p}_{round(10 * k):02d}": r[-1]
                      for (p, k), r in zip(STATICS_PLANTS, srows, strict=True)}  # fmt: skip
            path = write_figure(
                "imu-feedback-statics", "benchmarks/bench_imu_feedback.py --statics "
                "--write-figures", values=values, columns=STATICS_COLUMNS, rows=srows,
                note="camera-fed 35 deg move and hold, 5 s, gyro damping zeta 0.1, rig preset, "
                "the hand; the controller's model's statics of the motors' final travel",
                load_at_start=start,
            )  # fmt: skip
            print(f"wrote {path}")
        return
    moves = [(p, f) for p in ("cc", "default") for f in ("camera", "imu")]
    holds = [(k, f) for k in SPRINGS for f in ("camera", "imu")]
    with ProcessPoolExecutor(2) as pool:
        hold_out = list(pool.map(run, ["ideal"] * 4, [f for _, f in holds], [k for k, _ in holds],
                                 [args.hold] * 4))  # fmt: skip
        move_out = list(pool.map(run, *zip(*moves, strict=True)))
    res = dict(zip(moves, move_out, strict=True))
    rows, values = [], {}
    for plant, label in (("cc", "CC"), ("default", "twin (default)")):
        cam, imu = res[(plant, "camera")], res[(plant, "imu")]
        ratio = imu["rmse"] / cam["rmse"]
        rows.append([label, sci(cam["rmse"]), sci(imu["rmse"]), f"{ratio:.2f}",
                     sci(imu["final"]), sci(imu["est"])])  # fmt: skip
        values[f"ratio_{plant}"] = f"{ratio:.2f}"
        values[f"estimate_{plant}"] = sci(imu["est"])
    hold_rows = []
    hres = dict(zip(holds, hold_out, strict=True))
    for (k, f), m in hres.items():
        div = m["diverged"]
        hold_rows.append([f"{k:.1f}x", f"{f} + gyro damping", sci(m["std"]), sci(m["max"]),
                          "-" if m["est_late"] is None else sci(m["est_late"]),
                          "-" if div is None else f"{div:.1f}"])  # fmt: skip
        tag = f"hold_{f}_{round(10 * k):02d}"
        values[f"{tag}_std"] = sci(m["std"])
        values[f"{tag}_diverged"] = "-" if div is None else f"{div:.1f}"
    values["hold_s"] = f"{args.hold:g}"
    print_table(MOVE_COLUMNS, rows)
    print_table(HOLD_COLUMNS, hold_rows)
    for key, v in values.items():
        print(f"{key}: {v}")
    if args.write_figures:
        note = ("(a) rows: the 35 deg move, 10 s, rig preset, the hand; (b) rows: twin ideal, "
                f"{args.hold:g} s hold, gyro damping zeta {ZETA:g}; IMUs ICM-42688-P model, "
                "1 kHz, seed 0; errors in rad")  # fmt: skip
        path = write_figure("imu-feedback", "benchmarks/bench_imu_feedback.py --write-figures",
                            values=values, columns=MOVE_COLUMNS, rows=rows, note=note,
                            load_at_start=start)  # fmt: skip
        path2 = write_figure("imu-feedback-hold",
                             "benchmarks/bench_imu_feedback.py --write-figures", values=values,
                             columns=HOLD_COLUMNS, rows=hold_rows, note=note,
                             load_at_start=start)  # fmt: skip
        print(f"wrote {path}, {path2}")
    assert all(math.isfinite(m["rmse"]) for m in move_out)


if __name__ == "__main__":
    main()
