"""``softwrist identify``: fit stiffness, damping, moment arm, tendon friction and the tendon
length map from logs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from softwrist.cli.options import Number, add_wrist_option, check_output_file
from softwrist.errors import ConfigError
from softwrist.io.config import load_wrist, save_wrist
from softwrist.model.params import WristParams

if TYPE_CHECKING:
    from softwrist.io.identify import LengthMap

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``identify`` subcommand."""
    parser = sub.add_parser(
        "identify",
        help="fit kb, damping and the tendon moment arm from a logged trajectory",
        description=(
            "Least-squares fit of the planar equation of motion M a'' + C a'^2 = rho S - kb a - "
            "beta a' to a trajectory.csv (columns t, alpha, gamma and F<label> per tendon, SI "
            "units) of `softwrist simulate`, or the log of `softwrist run`. Prints each value "
            "with its standard deviation and the residual RMS [N m], and writes the wrist with "
            "the fitted values as TOML."
        ),
    )
    parser.add_argument(
        "--log",
        required=True,
        metavar="LOG.csv",
        help="the log to fit: a simulate trajectory.csv or a run LOG.csv",
    )
    add_wrist_option(parser, "the fit's starting point and its fixed values", ("--config",))
    parser.add_argument("--out", required=True, metavar="FITTED.toml", help="output wrist TOML")
    parser.add_argument(
        "--fit-moment-arm",
        action="store_true",
        help="also fit the moment-arm scale (needs a hand or other inertia that matters)",
    )
    parser.add_argument(
        "--fit-payload",
        action="store_true",
        help="also fit the payload mass [kg] (default: the wrist's)",
    )
    parser.add_argument(
        "--fit-friction",
        action="store_true",
        help="also fit the tendons' capstan friction coefficient mu in the holes",
    )
    parser.add_argument(
        "--fit-length-map",
        nargs="*",
        metavar="RUNLOG.csv",
        help=(
            "also fit each tendon's length map (the travel at which it is taut as a function "
            "of the bend) from the motor positions and tensions of `softwrist run` logs (these, "
            "or --log): rows where the motors stand still, so log holds at several bends and "
            "in both planes; written to the fitted wrist as tendons.length_map, where the "
            "robust design's travel reads it (default: not fitted)"
        ),
    )
    parser.add_argument(
        "--window",
        type=Number(float, 0.0, 10.0, low_open=True, unit="s"),
        default=0.05,
        metavar="S",
        help="smoothing window [s], 5 samples to a quarter of the log's duration (default 0.05)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fit, print and write; returns 0 (bad input raises SoftWristError -> exit 2)."""
    check_output_file(Path(args.out), "--out")
    wrist = load_wrist(args.wrist)
    # deferred: scipy.signal costs 0.6 s, which every other subcommand would pay at start-up
    from softwrist.io.identify import fitted_wrist, identify, read_log

    length_map = None
    if args.fit_length_map is not None:
        length_map = _length_map(args.fit_length_map or [args.log], wrist)

    log = read_log(args.log, wrist)
    fit = identify(
        log,
        wrist,
        fit_moment_arm=args.fit_moment_arm,
        fit_payload=args.fit_payload,
        fit_friction=args.fit_friction,
        window_s=args.window,
    )
    print(f"samples {fit.samples}   residual RMS {fit.residual_rms:.3e} N m")
    values = {
        "stiffness": (fit.stiffness, "N m/rad"),
        "damping": (fit.damping, "N m s/rad"),
        "moment_arm_scale": (fit.moment_arm_scale, "-"),
    }
    if fit.payload_mass is not None:
        values["payload_mass"] = (fit.payload_mass, "kg")
    if fit.friction is not None:
        values["friction"] = (fit.friction, "-")
    for name, (value, unit) in values.items():
        sd = fit.std.get(name)
        spread = f" +- {sd:.2e}" if sd is not None else " (fixed)"
        print(f"  {name:17s} {value: .6e}{spread}  {unit}")
    if length_map is not None:
        _print_length_map(length_map, wrist)
    save_wrist(fitted_wrist(wrist, fit, length_map), args.out)
    print(f"wrote {args.out}")
    return 0


def _length_map(paths: list[str], wrist: WristParams) -> LengthMap:
    """The length map fitted from the still rows of the run logs ``paths``."""
    from softwrist.io.identify import fit_length_map, read_length_log

    logs = [read_length_log(p, wrist) for p in paths]
    k_t = {lg.tendon_stiffness for lg in logs}
    if len(k_t) > 1:
        raise ConfigError(f"the logs ran with different tendon stiffnesses {sorted(k_t)} N/m")
    return fit_length_map(
        np.concatenate([lg.u for lg in logs]),
        np.concatenate([lg.travel for lg in logs]),
        np.concatenate([lg.tensions for lg in logs]),
        k_t.pop(),
        wrist,
    )


def _print_length_map(m: LengthMap, wrist: WristParams) -> None:
    print(f"length map (fitted: {', '.join(m.fitted)}), s_i = rho_i B_i^T u + kxx ux^2 + "
          "kyy uy^2 + kxy ux uy + c")  # fmt: skip
    print(f"  {'tendon':>6s} {'rho':>8s} {'kxx m':>10s} {'kyy m':>10s} {'kxy m':>10s} "
          f"{'c m':>10s} {'rms m':>9s} {'samples':>7s}")  # fmt: skip
    for i, label in enumerate(wrist.tendons.labels):
        kx, ky, kxy = m.kappa[i]
        print(f"  {label:>6d} {m.rho[i]:8.4f} {kx:10.3e} {ky:10.3e} {kxy:10.3e} "
              f"{m.offset[i]:10.3e} {m.residual_rms[i]:9.2e} {int(m.samples[i]):7d}")  # fmt: skip
