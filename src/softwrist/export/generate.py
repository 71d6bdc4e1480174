"""Write the C99 library of a design: header, data, step, DAQP glue, Makefile, CMake, README.

Every number is written with ``repr(float)`` (shortest round-trip decimal), so a double build
holds exactly the doubles the Python controller computes with; a single build rounds each to
the nearest float (``f`` suffix). DAQP's C sources are copied from the cache into
``third_party/daqp`` of the output (the library's only dependency besides ``math.h``).
"""

from __future__ import annotations

import hashlib
import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softwrist.control.planar_adapter import POSE_POLICIES
from softwrist.control.qp import DAQP_INF
from softwrist.export.c_data import Precision, c_array, c_literal, controller_header
from softwrist.export.c_paper import CONTROLLER_C, HEADER_API
from softwrist.export.c_robust import robust_sources
from softwrist.export.c_runtime import ALLOC_H, ARENA_C, QP_C, QP_H
from softwrist.export.design import PaperDesign
from softwrist.export.mpc_scaling import balanced
from softwrist.export.project_files import cmake_lists, makefile, readme
from softwrist.export.robust_design import RobustDesign
from softwrist.export.safe_files import refuse_symlinks, replace_dir, write_text_atomic

__all__ = [
    "OUTPUT_NAMES",
    "SOURCES",
    "Design",
    "GeneratedLibrary",
    "Precision",
    "c_literal",
    "check_output",
    "write_library",
]

#: A design the generator writes.
Design = PaperDesign | RobustDesign

#: The library's own C files (in ``src/``) and DAQP's (in ``third_party/daqp/csrc/src``).
SOURCES = ("softwrist_controller.c", "sw_data.c", "sw_qp.c", "sw_arena.c")
DAQP_SOURCES = (
    "api.c", "auxiliary.c", "avi.c", "bnb.c", "daqp.c", "daqp_prox.c", "eq_elim.c",
    "factorization.c", "hierarchical.c", "presolve.c", "utils.c",
)  # fmt: skip
#: What an export writes at the top of its output folder (the folders wholly its own).
OUTPUT_NAMES = ("include", "src", "third_party", "Makefile", "CMakeLists.txt", "README.md")


@dataclass(frozen=True)
class GeneratedLibrary:
    """Where a generated library is and what identifies it.

    Attributes
    ----------
    root : Path
        The output directory.
    precision : {"double", "single"}
    digest : str
        SHA-256 of every generated source and of DAQP's (keys the build cache).
    starts_on_path : bool
        The design resets on the path's start (the robust design) rather than at rest at 0.
    """

    root: Path
    precision: Precision
    digest: str
    starts_on_path: bool = False

    @property
    def include_dirs(self) -> tuple[Path, ...]:
        """Header directories: the library's and DAQP's."""
        return (self.root / "include", self.root / "third_party/daqp/csrc/include")

    @property
    def own_sources(self) -> tuple[Path, ...]:
        """The library's C files."""
        return tuple(self.root / "src" / s for s in SOURCES)

    @property
    def daqp_sources(self) -> tuple[Path, ...]:
        """DAQP's C files."""
        return tuple(self.root / "third_party/daqp/csrc/src" / s for s in DAQP_SOURCES)


def _arena_bytes(d: PaperDesign) -> int:
    """Arena for the three DAQP workspaces [bytes] (a bound: usage is checked by the tests)."""
    total = 0
    nt = d.n_tendons
    for n, m in ((d.mpc.nz, d.mpc.nz + d.mpc.mc), (nt, nt + 2), (nt, nt)):
        total += 8 * (2 * (n + 2) ** 2 + 2 * n * m + 8 * m + 8 * n + 64)
    return (total + 7) // 8 * 8


def _header(d: PaperDesign, precision: Precision) -> str:
    m = d.mpc
    single = precision == "single"
    defs = {
        "SW_NT": d.n_tendons, "SW_P": m.p, "SW_NZ": m.nz, "SW_MC": m.mc, "SW_NB": m.nz + m.mc,
        "SW_NTH": m.n_theta, "SW_NHOT": m.K_hot.shape[0], "SW_NV": m.v0.size,
        "SW_ARENA_BYTES": _arena_bytes(d),
    }  # fmt: skip
    return controller_header("the paper's ID-MPC", defs, d.Ts_outer, d.Ts_inner, HEADER_API, single)


def _data(d: PaperDesign, precision: Precision) -> tuple[str, str]:
    """``sw_data.h`` (scalars as macros, array declarations) and ``sw_data.c`` (arrays)."""
    m, a = (balanced(d.mpc) if precision == "single" else d.mpc), d.alloc
    lit = lambda x: c_literal(x, precision)  # noqa: E731
    arrays = {
        "sw_H": m.H, "sw_A": m.A, "sw_K_hot": m.K_hot, "sw_v0": m.v0, "sw_P_rows": m.P_rows,
        "sw_e": np.array([np.cos(d.gamma), np.sin(d.gamma)]), "sw_B": a.B, "sw_lo": a.lo,
        "sw_tmin": a.t_min, "sw_tmax": a.t_max, "sw_pre": a.pre, "sw_offset": a.offset,
        "sw_inverses": a.inverses, "sw_fit_H": a.fit_H, "sw_eye": np.eye(d.n_tendons),
        "sw_near": d.near, "sw_far": d.far, "sw_printed_m": d.printed_m,
        "sw_printed_c": d.printed_c,
    }  # fmt: skip
    ints = {"sw_on": a.on, "sw_by_heading": a.by_heading}
    macros = {
        "SW_NNEAR": d.near.shape[0], "SW_NFAR": d.far.shape[0], "SW_NPM": d.printed_m.size,
        "SW_NPC": d.printed_c.size, "SW_NSETS": a.inverses.shape[0],
        "SW_NHEAD": a.by_heading.shape[0], "SW_INERTIA_SERIES": int(d.inertia == "series"),
        "SW_PREDICTED": int(d.predicted), "SW_MAX_ITER": m.max_iter, "SW_ALLOC_ITER": 1000,
        "SW_PRIMAL_TOL": lit(m.primal_tol), "SW_ALLOC_TOL": lit(1e-9),
        "SW_DAQP_INF": lit(DAQP_INF), "SW_MU": lit(a.mu), "SW_KT": lit(d.tendon_stiffness),
        "sw_near0": lit(d.near0), "sw_far0": lit(d.far0), "sw_m_tendons": lit(d.m_tendons),
        "sw_kb": lit(d.kb), "sw_beta": lit(d.beta), "SW_PI": repr(float(np.pi)),
        "SW_POSE": POSE_POLICIES.index(d.pose), "SW_POSE_CLIP": int(math.isfinite(d.pose_bound)),
        "SW_POSE_BOUND": lit(d.pose_bound if math.isfinite(d.pose_bound) else 0.0),
    }  # fmt: skip
    h = ["/* Design data of the exported controller (generated). */", "#ifndef SW_DATA_H",
         "#define SW_DATA_H", '#include "softwrist_controller.h"']  # fmt: skip
    h += [f"#define {k} ({v})" for k, v in macros.items()]
    h += [f"extern const c_float {k}[{max(np.size(v), 1)}];" for k, v in arrays.items()]
    h += [f"extern const int {k}[{max(np.size(v), 1)}];" for k, v in ints.items()]
    h += ["#endif", ""]
    c = ["/* Design data of the exported controller (generated). */", '#include "sw_data.h"', ""]
    c += [c_array(k, v, precision) for k, v in arrays.items()]
    c += [c_array(k, v, precision, integer=True) for k, v in ints.items()]
    c += ["size_t sw_controller_size(void) { return sizeof(sw_controller); }", ""]
    return "\n".join(h), "\n".join(c)


def _digest(root: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _paper_sources(design: PaperDesign, precision: Precision) -> dict[str, str]:
    """The design-specific files of the paper's library, by path in the output."""
    data_h, data_c = _data(design, precision)
    return {
        "include/softwrist_controller.h": _header(design, precision),
        "src/sw_data.h": data_h,
        "src/sw_data.c": data_c,
        "src/softwrist_controller.c": CONTROLLER_C,
    }


def _readme(design: Design, precision: Precision) -> str:
    if isinstance(design, RobustDesign):
        s = design.settings
        baked = (
            f"The wrist model and the robust design's settings (MPC Ts = {s.mpc.Ts} s, "
            f"p = {s.mpc.p}, m = {s.mpc.m}, inner loop {s.Ts} s, observer, pair allocation, "
            "stopping lead, friction compensation, travel quantiser) are baked into "
            "`src/sw_data.c`."
        )
        return readme("the robust ID-MPC", baked, "robust", precision)
    s2 = design.settings
    baked = (
        f"The wrist model, the controller settings (Ts = {s2.Ts} s, p = {s2.p}, m = {s2.m}, "
        f"inner loop {design.Ts_inner} s) and the bending plane (gamma = {design.gamma} rad) "
        "are baked into `src/sw_data.c`."
    )
    return readme("the paper's ID-MPC", baked, "paper", precision)


def check_output(root: Path) -> None:
    """Raise ConfigError if a file or folder an export writes in ``root`` is a symbolic link
    (or holds one): the export writes nothing through a link."""
    refuse_symlinks(root, OUTPUT_NAMES)


def _copy_daqp(csrc: Path, dest: Path) -> None:
    """DAQP's ``csrc`` and its LICENSE into ``dest``, through a temporary folder beside it."""
    tmp = Path(tempfile.mkdtemp(prefix=".daqp.", suffix=".part", dir=dest.parent))
    try:
        shutil.copytree(csrc, tmp / "csrc", symlinks=True)
        lic = csrc.parent / "LICENSE"
        if lic.is_file():
            shutil.copyfile(lic, tmp / "LICENSE")
        tmp.chmod(0o755)
        replace_dir(tmp, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_library(
    design: Design, out: str | Path, daqp_csrc: Path, precision: Precision = "double"
) -> GeneratedLibrary:
    """Write the C library of ``design`` into ``out`` (created; existing files replaced).

    Every file is written under a temporary name and moved in place (``os.replace``), and
    ``third_party/daqp`` is replaced as a whole; nothing is written through a symbolic link
    inside ``out``.

    Parameters
    ----------
    design : PaperDesign or RobustDesign
        The design's arrays (:func:`~softwrist.export.design.paper_design`,
        :func:`~softwrist.export.robust_design.robust_design`).
    out : path
        Output directory.
    daqp_csrc : Path
        DAQP's ``csrc`` directory (:func:`~softwrist.export.daqp_source.daqp_csrc`).
    precision : {"double", "single"}
        Floating type of the controller and of DAQP (``c_float``).

    Returns
    -------
    GeneratedLibrary

    Raises
    ------
    ConfigError
        When a folder or file the library writes is a symbolic link in ``out``.
    """
    if precision not in ("double", "single"):
        raise ValueError(f"precision = {precision!r}; allowed 'double', 'single'")
    root = Path(out)
    if isinstance(design, RobustDesign):
        files = robust_sources(design, precision)
    else:
        files = _paper_sources(design, precision)
    files |= {
        "include/sw_qp.h": QP_H,
        "src/sw_daqp_alloc.h": ALLOC_H,
        "src/sw_qp.c": QP_C,
        "src/sw_arena.c": ARENA_C,
        "Makefile": makefile(precision, SOURCES, DAQP_SOURCES),
        "CMakeLists.txt": cmake_lists(precision, SOURCES, DAQP_SOURCES),
        "README.md": _readme(design, precision),
    }
    check_output(root)
    for folder in ("include", "src", "third_party"):
        (root / folder).mkdir(parents=True, exist_ok=True)
    _copy_daqp(daqp_csrc, root / "third_party/daqp")
    for name, text in files.items():
        write_text_atomic(root / name, text)
    robust = isinstance(design, RobustDesign)
    return GeneratedLibrary(root, precision, _digest(root), starts_on_path=robust)
