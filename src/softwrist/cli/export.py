"""``softwrist export``: write a controller design as a self-contained C99 library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from softwrist.cli.options import AZIMUTH, add_wrist_option, check_output_dir
from softwrist.errors import ConfigError
from softwrist.export.daqp_source import check_daqp_sdist, daqp_csrc, expected_sha256
from softwrist.export.errors import ExportError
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
            "and the wrist model baked in (condensed MPC, allocation, inertia series), DAQP's "
            "C sources beside it, a Makefile, a CMakeLists.txt and a README. Static memory "
            "only; depends on math.h and DAQP."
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
    p.add_argument(
        "--daqp-sdist",
        metavar="daqp-X.tar.gz",
        help="DAQP's source archive, used offline (default: downloaded from pip's index); its "
        "sha256 must be the pinned one",
    )
    p.add_argument(
        "--daqp-sha256",
        metavar="HEX",
        help="accept DAQP's source archive with this sha256 instead of the pinned one (a "
        "patched DAQP; the C sources must still match the installed daqp's version; default: the "
        "pinned sha256 of the installed daqp's version)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Generate the library; 0 on success, 1 when DAQP's sources cannot be had."""
    out = Path(args.out)
    check_output_dir(out, "--out")
    check_output(out)
    if args.daqp_sdist is not None:
        check_daqp_sdist(args.daqp_sdist, args.daqp_sha256)
    else:
        expected_sha256(args.daqp_sha256)
    model = load_wrist(args.wrist)
    settings = load_controller(args.controller).controller if args.controller else None
    if settings is not None and args.design != "paper":
        raise ConfigError("--controller (MPC settings) applies to --design paper only")
    design = exported_design(args.design, model, args.gamma, RIGS[args.preset](), settings)
    try:
        csrc = daqp_csrc(args.daqp_sdist, sha256=args.daqp_sha256)
    except ExportError as exc:
        print(f"softwrist export: error: {exc}", file=sys.stderr)
        return 1
    lib = write_library(design, out, csrc, args.precision)
    what = "the robust design" if isinstance(design, RobustDesign) else "the paper design"
    print(
        f"wrote {lib.root}: {what} ({args.precision}), {design.n_tendons} tendons, "
        f"MPC {design.mpc.nz} variables x {design.mpc.mc} rows; build with `make -C {lib.root}`"
    )
    return 0
