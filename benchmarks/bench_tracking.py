"""Accuracy, calibration and cost of the marker tracker on camera-like frames (prints tables).

Frames: alpha ~ U[0, pi/4], gamma ~ U[-pi, pi) (every bending direction), camera-to-marker
distance ~ U[0.2, 0.5] m (the packaged side view moved along its optical axis), the packaged
640x480, f = 615 px camera and 25 mm marker, a cluttered background (8 other markers on a
random texture), and the camera pipeline of :mod:`softwrist.hardware.camera_effects`: sRGB tone
curve, JPEG quality 70, defocus disc radius ~ U[0.5, 1.5] px, motion blur from a motion of
~ U[-0.03, 0.03] rad in alpha and gamma during the exposure, Poisson (4000 e- full well) plus
5 e- read noise, vignetting 0.3 and a 15 % lighting gradient. Conditions: that; the same with
a webcam's distortion (k1 = -0.05, k2 = 0.02); with strong barrel distortion (k1 = -0.2, the
calibration given to the tracker); "h264": the plain lens with H.264 at CRF 23 (libx264, one
intra frame) instead of JPEG, on the same frames as "plain" (each condition restarts the
generator, so the poses and the noise are the same in every condition). The tracker is reset
before every frame (cold start: the whole image searched, IPPE starts).

"previous": the corner-noise model and gate of the previous round (edge scatter x1 plus
0.05 px, chi2 <= 100, alpha_std <= 1.5e-3, edge corrections up to half a cell). "after": the
defaults. "with depth": the defaults plus a depth image registered to the camera
(:func:`~softwrist.hardware.render.render_depth`: the marker plate, RealSense-like noise
sigma_z = 0.005 z^2 per pixel, independent, 0.1 mm steps). "two views": a second camera 90 deg
around the wrist axis, both frames fused in one fit. A frame counts as "visible" if its printed face is towards the camera and its quiet zone
is inside the image; detection is reported over those. "in 1/2/3 sd": the fraction of valid
frames whose alpha error is within 1, 2, 3 reported ``alpha_std`` (normal: 0.683, 0.954,
0.997).

Times are the CPU time of this thread (``time.thread_time``, OpenCV limited to one thread).

Run: ``.venv/bin/python benchmarks/bench_tracking.py [N per condition] [--write-figures]``.
"""

from __future__ import annotations

import argparse
import os
import time

import cv2
import numpy as np

from figures import fixed_span, sci, span, write_figure
from softwrist.hardware.camera_effects import CameraEffects
from softwrist.hardware.camera_model import (
    CameraCalibration,
    RigidTransform,
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.render import (
    RenderSettings,
    projected_marker_corners,
    render_depth,
    render_frame,
)
from softwrist.hardware.tracking import ArcTracker, TrackerConfig
from softwrist.model.kinematics import tip_pose_from_arc

LENGTH = 0.075
BEFORE = TrackerConfig(
    corner_sigma_px=0.05,
    edge_noise_scale=1.0,
    max_chi2_dof=100 / 6,
    max_alpha_std=1.5e-3,
    max_edge_shift_cells=0.5,
)
AFTER = TrackerConfig()
DIRECTIONS = ((-180, -90), (-90, 0), (0, 90), (90, 180))


def at_distance(base: RigidTransform, distance: float) -> RigidTransform:
    """The default view moved along its optical axis to ``distance`` [m] from the marker."""
    m = base.matrix.copy()
    m[2, 3] += distance - 0.3
    return RigidTransform(m)


def second_view(base: RigidTransform) -> RigidTransform:
    """The same camera turned 90 deg about the wrist's base z axis."""
    rz = np.eye(4)
    rz[:2, :2] = [[0.0, 1.0], [-1.0, 0.0]]
    return RigidTransform(base.matrix @ rz)


def visible(alpha: float, gamma: float, calib: CameraCalibration, base: RigidTransform) -> bool:
    marker = load_marker_config(default_marker_path())
    t = base.matrix @ tip_pose_from_arc(alpha, gamma, LENGTH) @ marker.tip_T_marker.matrix
    if t[:3, 2] @ t[:3, 3] >= 0:
        return False
    q = projected_marker_corners(alpha, gamma, calib, base, marker, LENGTH, 8 / 6)
    w, h = calib.image_size
    return bool(np.all(q >= 1) and np.all(q[:, 0] <= w - 2) and np.all(q[:, 1] <= h - 2))


def run(condition: str, n: int, rng: np.random.Generator) -> dict[str, list[tuple]]:
    k = load_calibration(default_camera_path())
    dist = {"plain": [0.0] * 5, "webcam": [-0.05, 0.02, 0, 0, 0], "barrel": [-0.2, 0, 0, 0, 0]}
    dist["h264"] = dist["plain"]
    codec = {"h264_crf": 23} if condition == "h264" else {"jpeg_quality": 70}
    calib = CameraCalibration(k.camera_matrix, np.array(dist[condition]), k.image_size)
    base0 = load_transform(default_base_path())
    marker = load_marker_config(default_marker_path())
    out: dict[str, list[tuple]] = {"previous": [], "after": [], "with depth": [], "two views": []}
    for i in range(n):
        alpha, gamma = rng.uniform(0, np.pi / 4), rng.uniform(-np.pi, np.pi)
        base = at_distance(base0, rng.uniform(0.2, 0.5))
        base2 = second_view(base)
        fx = CameraEffects(defocus_px=rng.uniform(0.5, 1.5), vignetting=0.3, gradient=0.15, **codec)
        st = RenderSettings(camera=fx, clutter_markers=8, clutter_seed=i)
        motion = (rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03))
        images = [
            render_frame(alpha, gamma, calib, b, marker, LENGTH, st, rng, motion=motion)
            for b in (base, base2)
        ]
        vis = visible(alpha, gamma, calib, base)
        depth = render_depth(alpha, gamma, calib, base, marker, LENGTH, rng)
        for name, cfg, dep in (("previous", BEFORE, None), ("after", AFTER, None),
                               ("with depth", AFTER, depth)):  # fmt: skip
            tracker = ArcTracker(calib, base, marker, cfg)
            t0 = time.thread_time()
            r = tracker.update(images[0], depth=dep)
            dt = time.thread_time() - t0
            out[name].append((alpha, gamma, vis, r, dt))
        multi = ArcTracker.multi_view([(calib, base), (calib, base2)], marker, AFTER)
        t0 = time.thread_time()
        r = multi.update_views(images)
        out["two views"].append((alpha, gamma, vis, r, time.thread_time() - t0))
    return out


def wrap(x: float) -> float:
    return abs(float(np.angle(np.exp(1j * x))))


def stats(rows: list[tuple]) -> dict[str, float]:
    """Detection, validity, alpha error [rad] and calibration of one condition's frames."""
    vis = [x for x in rows if x[2]]
    ok = [x for x in rows if x[3].valid]
    ea = np.array([abs(x[3].alpha - x[0]) for x in ok]) if ok else np.array([np.nan])
    eg = [wrap(x[3].gamma - x[1]) for x in ok if x[0] > 0.2]
    sig = np.array([x[3].alpha_std for x in ok]) if ok else np.array([np.nan])
    out = {
        "n": len(rows),
        "detected": float(np.mean([x[3].detected for x in vis])) if vis else np.nan,
        "valid": len(ok) / len(rows),
        "median": float(np.median(ea)),
        "p95": float(np.percentile(ea, 95)),
        "max": float(np.max(ea)),
        "over3": int(np.sum(ea > 3e-3)),
        "over5": int(np.sum(ea > 5e-3)),
        "gamma_deg": float(np.degrees(np.median(eg))) if eg else np.nan,
        "ms": 1e3 * float(np.median([x[4] for x in rows])),
    }
    for m in (1, 2, 3):
        out[f"within{m}"] = float(np.mean(ea <= m * sig))
    return out


def row(label: str, rows: list[tuple]) -> str:
    s = stats(rows)
    within = "/".join(f"{s[f'within{m}']:.2f}" for m in (1, 2, 3))
    return (
        f"{label:26s} {s['n']:4d} {100 * s['detected']:6.1f}% {100 * s['valid']:6.1f}% "
        f"{s['median']:9.1e} {s['p95']:9.1e} {s['max']:9.1e} {s['over3']:4d} {s['over5']:4d} "
        f"{s['gamma_deg']:8.3f} {within:>14s} {s['ms']:6.2f}"
    )


def worst_direction_p95(rows: list[tuple]) -> float:
    """The largest alpha p95 [rad] over the bending directions' quadrants."""
    quads = [[x for x in rows if lo <= np.degrees(x[1]) < hi] for lo, hi in DIRECTIONS]
    return max(stats(q)["p95"] for q in quads if q)


LENSES = {"plain": "plain, JPEG 70", "webcam": "webcam, JPEG 70",
          "barrel": "barrel k1 = -0.2, JPEG 70", "h264": "plain, H.264 CRF 23"}  # fmt: skip


TRACKERS = {"previous": "previous", "after": "after", "with depth": "depth", "two views": "two"}


def figure(results: dict[str, dict[str, list[tuple]]], n: int, load_at_start: str) -> None:
    """Write docs/figures/tracking.json: the table per lens and tracker, and the values the
    README and docs/tracking.md quote (``LENS-TRACKER-STAT``: median, p95, max, worst direction
    p95 [rad], valid [%], within 1/2/3 sd [%]; JPEG ranges over the plain, webcam and barrel
    lenses)."""
    table, s, values = [], {}, {"frames": str(n)}
    for cond, res in results.items():
        for name, rows in res.items():
            st = s[cond, name] = stats(rows) | {"worst": worst_direction_p95(rows)}
            within = "/".join(f"{st[f'within{m}']:.2f}" for m in (1, 2, 3))
            table.append([LENSES[cond], name, f"{100 * st['detected']:.1f}%",
                          f"{100 * st['valid']:.1f}%",
                          f"{st['median']:.1e} / {st['p95']:.1e} / {st['max']:.1e}",
                          f"{st['over5']}", f"{st['gamma_deg']:.3f}", within,
                          f"{st['worst']:.1e}"])  # fmt: skip
            key = f"{cond}-{TRACKERS[name]}"
            values |= {f"{key}-{x}": sci(st[x]) for x in ("median", "p95", "max", "worst")}
            values[f"{key}-valid"] = f"{100 * st['valid']:.1f}"
            values[f"{key}-within"] = "/".join(f"{100 * st[f'within{m}']:.0f}" for m in (1, 2, 3))
    jpeg = ("plain", "webcam", "barrel")
    for tk, name in TRACKERS.items():
        sel = [s[c, tk] for c in jpeg]
        pooled = stats([x for c in jpeg for x in results[c][tk]])
        values |= {
            f"jpeg-{name}-median": span([x["median"] for x in sel]),
            f"jpeg-{name}-p95": span([x["p95"] for x in sel]),
            f"jpeg-{name}-max": sci(max(x["max"] for x in sel)),
            f"jpeg-{name}-worst": sci(max(x["worst"] for x in sel)),
            f"jpeg-{name}-valid": fixed_span([100 * x["valid"] for x in sel], ".0f"),
            f"jpeg-{name}-valid-pooled": f"{100 * pooled['valid']:.1f}",
            f"jpeg-{name}-p95-pooled": sci(pooled["p95"]),
            f"jpeg-{name}-within": "/".join(f"{100 * pooled[f'within{m}']:.0f}" for m in (1, 2, 3)),
        }
    columns = ["lens / codec", "tracker", "detected", "valid", "alpha median / p95 / max [rad]",
               "> 5 mrad", "gamma median [deg]", "within 1/2/3 sd", "worst direction p95 [rad]"]  # fmt: skip
    path = write_figure("tracking", f"benchmarks/bench_tracking.py {n} --write-figures",
                        values=values, columns=columns, rows=table, load_at_start=load_at_start,
                        note="alpha errors of the valid frames; worst direction: the largest p95 "
                        "over the four quadrants of gamma; pooled: the three JPEG lenses' frames "
                        "together")  # fmt: skip
    print(f"\nwrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int, nargs="?", default=150, help="frames per condition")
    ap.add_argument("--write-figures", action="store_true",
                    help="write docs/figures/tracking.json (the numbers the docs quote)")  # fmt: skip
    args = ap.parse_args()
    n, start = args.n, " ".join(f"{x:.2f}" for x in os.getloadavg())
    cv2.setNumThreads(1)
    head = (
        f"{'':26s} {'N':>4s} {'detect':>7s} {'valid':>7s} {'a med':>9s} {'a p95':>9s} "
        f"{'a max':>9s} {'>3mr':>4s} {'>5mr':>4s} {'g med deg':>8s} {'in 1/2/3 sd':>14s} {'ms':>6s}"
    )
    results = {}
    for condition in ("plain", "webcam", "barrel", "h264"):
        res = results[condition] = run(condition, n, np.random.default_rng(20240611))
        print(f"\n== camera-like frames, {condition} lens, {n} frames ==")
        print(head)
        for name, rows in res.items():
            print(row(name, rows))
            for lo, hi in DIRECTIONS:
                sel = [x for x in rows if lo <= np.degrees(x[1]) < hi]
                if sel:
                    print(row(f"  gamma {lo:4d}..{hi:4d} deg", sel))
    if args.write_figures:
        figure(results, n, start)


if __name__ == "__main__":
    main()
