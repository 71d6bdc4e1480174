"""``softwrist identify``: fit stiffness, damping and moment arm from a logged trajectory."""

from __future__ import annotations

import argparse
from pathlib import Path

from softwrist.cli.options import Number, check_output_file
from softwrist.io.config import PRESETS, load_wrist, save_wrist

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
    parser.add_argument("--log", required=True, metavar="LOG.csv", help="trajectory CSV")
    parser.add_argument(
        "--config", metavar="WRIST", help=f"wrist TOML or preset ({', '.join(PRESETS)})"
    )
    parser.add_argument("--out", required=True, metavar="FITTED.toml", help="output wrist TOML")
    parser.add_argument(
        "--fit-moment-arm",
        action="store_true",
        help="also fit the moment-arm scale (needs a hand or other inertia that matters)",
    )
    parser.add_argument("--fit-payload", action="store_true", help="also fit the payload mass")
    parser.add_argument(
        "--fit-friction",
        action="store_true",
        help="also fit the tendons' capstan friction coefficient mu in the holes",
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
    wrist = load_wrist(args.config)
    # deferred: scipy.signal costs 0.6 s, which every other subcommand would pay at start-up
    from softwrist.io.identify import fitted_wrist, identify, read_log

    log = read_log(args.log, wrist)
    fit = identify(
        log,
        wrist,
        fit_moment_arm=args.fit_moment_arm,
        fit_payload=args.fit_payload,
        fit_friction=args.fit_friction,
        window_s=args.window,
    )
    if log.dropped:
        print(f"{args.log}: left out {log.dropped} incomplete row(s) at the end (cut by a crash?)")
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
    save_wrist(fitted_wrist(wrist, fit), args.out)
    print(f"wrote {args.out}")
    return 0
