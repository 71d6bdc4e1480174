"""``softwrist export``: write a controller design as a self-contained C99 library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from softwrist.cli.options import AZIMUTH, add_wrist_option, check_output_dir
from softwrist.errors import ConfigError
from softwrist.export.generate import check_output, write_library
from softwrist.export.registry import EXPORTED, exported_design
from softwrist.export.robust_design import RobustDesign
from softwrist.io.config import load_wrist
from softwrist.io.controller_config import load_controller
from softwrist.simulation.controllers import DEFAULT_CONTROLLER
from softwrist.simulation.rig import ideal_preset, rig_preset

__all__ = ["register", "run"]

#: The rigs a design can be matched to (camera, tendons, motors).
RIGS = {"rig": rig_preset, "ideal": ideal_preset}


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``export`` subcommand."""
    p = sub.add_parser(
        "export",
        help="write a controller as a C99 library for the prosthesis' embedded board",
        description=(
            "Generate a self-contained C99 library of a controller design with its settings "
            "and the wrist model baked in (condensed MPC, allocation, inertia series, its own "
            "bounded QP solver), a Makefile, a CMakeLists.txt and a README. Static memory "
            "only; depends on math.h only."
        ),
    )
    p.add_argument("--design", choices=EXPORTED, default=DEFAULT_CONTROLLER,
                   help=f"controller design (default {DEFAULT_CONTROLLER}, as in every "
                   "command)")  # fmt: skip
    p.add_argument("--controller", metavar="CTRL.toml", help="the paper design's MPC settings "
                   "as TOML (--design paper; default: the paper's)")  # fmt: skip
    p.add_argument(
        "--preset",
        choices=tuple(RIGS),
        default="rig",
        help="the camera, tendons and motors the design is matched to (rig: the prosthesis' "
        "30 Hz camera and steppers; ideal: exact measurement, tension source)",
    )
    add_wrist_option(p, "the controller's model")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--precision",
        choices=("double", "single"),
        default="double",
        help="the C real type: double (64-bit) or single (32-bit float, for a board whose FPU "
        "has no double) (default double)",
    )
    p.add_argument(
        "--gamma",
        type=AZIMUTH,
        default=0.0,
        metavar="ANGLE",
        help="bending-plane azimuth of the paper's design, e.g. 90deg (bare: rad; default 0)",
    )
    # Deprecated: the library no longer ships DAQP's C sources (accepted, ignored, warned).
    p.add_argument("--daqp-sdist", metavar="daqp-X.tar.gz", help=argparse.SUPPRESS)
    p.add_argument("--daqp-sha256", metavar="HEX", help=argparse.SUPPRESS)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Generate the library; 0 on success."""
    out = Path(args.out)
    old = [o for o, v in (("--daqp-sdist", args.daqp_sdist), ("--daqp-sha256", args.daqp_sha256))
           if v is not None]  # fmt: skip
    if old:
        print(f"softwrist export: warning: {' and '.join(old)} deprecated and ignored (the "
              "library has its own QP solver, no DAQP sources)", file=sys.stderr)  # fmt: skip
    check_output_dir(out, "--out")
    check_output(out)
    model = load_wrist(args.wrist)
    settings = load_controller(args.controller).controller if args.controller else None
    if settings is not None and args.design != "paper":
        raise ConfigError("--controller (MPC settings) applies to --design paper only")
    design = exported_design(args.design, model, args.gamma, RIGS[args.preset](), settings)
    lib = write_library(design, out, args.precision)
    what = "the robust design" if isinstance(design, RobustDesign) else "the paper design"
    print(
        f"wrote {lib.root}: {what} ({args.precision}), {design.n_tendons} tendons, "
        f"MPC {design.mpc.nz} variables x {design.mpc.mc} rows; build with `make -C {lib.root}`"
    )
    return 0
