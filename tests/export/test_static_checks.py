"""Static checks of the Cortex-M4F build: soft-double references and the library's flash.

Truth: small C sources written here, whose double operations (and their lines) are known, and
the link map's own arithmetic (a table of a known size), gcc's call-graph files for the stack.
The robust single library on the M4F: at most 2 kB of stack and no recursion, at most 64 kB of
flash of its own, and double arithmetic only where the API's time ``t`` (a double) is used.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from softwrist.export.build import compile_objects
from softwrist.export.float_check import is_soft_double, soft_double_calls
from softwrist.export.generate import GeneratedLibrary, write_library
from softwrist.export.project_files import CORTEX_M4F_FLAGS
from softwrist.export.registry import exported_design
from softwrist.export.stack_usage import stack_usage
from softwrist.export.targets import footprint, map_flash
from softwrist.model.params import WristParams
from softwrist.simulation.rig import rig_preset

ARM = shutil.which("arm-none-eabi-gcc") is not None
needs_arm = pytest.mark.skipif(not ARM, reason="arm-none-eabi-gcc not installed")
FIRMWARE = Path(__file__).resolve().parents[2] / "firmware" / "arm"


def compile_m4f(src: Path, *flags: str) -> Path:
    obj = src.with_suffix(".o")
    cmd = ["arm-none-eabi-gcc", "-O2", "-g", *CORTEX_M4F_FLAGS, "-ffunction-sections", *flags]
    subprocess.run([*cmd, "-c", str(src), "-o", str(obj)], check=True)
    return obj


@pytest.mark.parametrize(
    ("name", "soft"),
    [("__aeabi_dmul", True), ("__aeabi_f2d", True), ("__aeabi_d2f", True), ("__aeabi_l2d", True),
     ("__aeabi_dcmplt", True), ("__adddf3", True), ("__extendsfdf2", True), ("__truncdfsf2", True),
     ("sqrt", True), ("atan2", True), ("fabs", True), ("sqrtf", False), ("atan2f", False),
     ("__aeabi_fmul", False), ("__aeabi_l2f", False), ("__aeabi_idiv", False), ("memcpy", False)],
)  # fmt: skip
def test_soft_double_names(name: str, soft: bool) -> None:
    assert is_soft_double(name) is soft


SOURCE = """#include <math.h>
float f_only(float x) { return sqrtf(x) * 2.0f; }
float mixed(float x, double t)
{
    float y = x * 3.0f;
    return y + (float)(t * 1e-6);
}
float promoted(float x) { return (float)sqrt(x); }
"""


@needs_arm
def test_soft_double_calls_name_the_function_and_the_line(tmp_path: Path) -> None:
    src = tmp_path / "m.c"
    src.write_text(SOURCE)
    calls = soft_double_calls([compile_m4f(src)])
    assert {c.function for c in calls} == {"mixed", "promoted"}  # not f_only
    mixed = {c.symbol for c in calls if c.function == "mixed"}
    assert {"__aeabi_dmul", "__aeabi_d2f"} <= mixed
    assert {c.line for c in calls if c.function == "mixed"} == {"m.c:6"}
    assert {c.symbol for c in calls if c.function == "promoted"} >= {"__aeabi_f2d", "sqrt"}


@pytest.fixture(scope="module")
def robust_single(compiler: str, tmp_path_factory: pytest.TempPathFactory) -> GeneratedLibrary:
    d = exported_design("robust", WristParams(), 0.0, rig_preset(seed=3))
    return write_library(d, tmp_path_factory.mktemp("rs") / "lib", "single")


@needs_arm
def test_the_firmware_does_double_arithmetic_only_for_the_librarys_time(
    robust_single: GeneratedLibrary, tmp_path: Path
) -> None:
    inc = [f"-I{d}" for d in robust_single.include_dirs] + [f"-I{FIRMWARE}"]
    src = tmp_path / "softwrist_arm.c"
    src.write_text((FIRMWARE / "softwrist_arm.c").read_text())
    calls = soft_double_calls([compile_m4f(src, "-std=c99", "-DSW_SINGLE", *inc)])
    # the library's API takes the time as a double: the adapter's one conversion (ctl_time,
    # inlined into its callers), nothing else
    lines = src.read_text().splitlines()
    at = 1 + next(k for k, x in enumerate(lines) if "static double ctl_time(" in x)
    assert calls and {c.line for c in calls} <= {
        f"softwrist_arm.c:{at}",
        f"softwrist_arm.c:{at + 1}",
    }


#: The public API's entry points (softwrist.h).
API = ("sw_init", "sw_reset", "sw_reference_due", "sw_set_reference", "sw_set_pose", "sw_update",
       "sw_health")  # fmt: skip
#: A source line that works with time: the API's ``t`` (double), the anchored ``tau``, a frame's
#: ``t_exposure``, the observer history's ``->t``, the plan's ``t0``, sw_api.c's time step ``d``, a frame's ``age`` (a time difference).
TIME = re.compile(r"\bt\b|\btau\w*|\bt_\w+|->t\b|plan_t0|\bd\b|\bage\b")


@pytest.fixture(scope="module")
def robust_m4f(robust_single: GeneratedLibrary, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The robust single library's objects for the M4F, with line info and call graphs."""
    out = tmp_path_factory.mktemp("m4f")
    arch = (*CORTEX_M4F_FLAGS, "-g", "-fcallgraph-info=su")
    compile_objects(robust_single, out, "arm-none-eabi-gcc", arch=arch)
    return out


@needs_arm
def test_the_single_library_does_double_arithmetic_only_with_time(
    robust_single: GeneratedLibrary, robust_m4f: Path
) -> None:
    calls = soft_double_calls(sorted(robust_m4f.glob("*.o")))
    # no libm double function (sqrt, fabs, ...): the solver and the step are float throughout
    assert {c.symbol for c in calls} <= {"__aeabi_dadd", "__aeabi_dsub", "__aeabi_d2f",
        "__aeabi_dcmpgt", "__aeabi_dcmplt", "__aeabi_dcmpge", "__aeabi_dcmple", "__aeabi_dcmpun",
        "__aeabi_dcmpeq"}, calls  # fmt: skip
    assert not [c for c in calls if c.obj.startswith(("sw_qp", "sw_data"))]
    for c in calls:  # every remaining one is on a line that works with the double time
        name, line = c.line.rsplit(":", 1)
        text = (robust_single.root / "src" / Path(name).name).read_text().splitlines()
        assert TIME.search(text[int(line) - 1]), (c, text[int(line) - 1])
    print("soft-double references (time only):", sorted({(c.function, c.line) for c in calls}))


@needs_arm
def test_the_library_stack_is_bounded_by_2_kb(robust_m4f: Path) -> None:
    use = stack_usage(sorted(robust_m4f.glob("*.ci")), API)  # refuses recursion
    print(f"robust single on the M4F: {use.bytes} B of stack along {' > '.join(use.path)}")
    assert 0 < use.bytes <= 2048
    assert use.bytes == sum(use.frames[f] for f in use.path)
    assert "sw_qp_solve" in use.frames  # the solver is part of the graph


@needs_arm
def test_map_flash_counts_the_kept_sections_of_one_folder(tmp_path: Path) -> None:
    lib, app = tmp_path / "lib", tmp_path / "app"
    lib.mkdir()
    app.mkdir()
    (lib / "t.c").write_text(
        "const unsigned char table[1000] = {1};\n"
        "int get(int i) { return table[i]; }\n"
        "int unused(int i) { return i * 7; }\n"  # dropped by --gc-sections
    )
    (app / "main.c").write_text("int get(int);\nint main(void) { return get(3); }\n")
    objs = [compile_m4f(lib / "t.c", "-fdata-sections"), compile_m4f(app / "main.c")]
    elf = tmp_path / "a.elf"
    subprocess.run(["arm-none-eabi-gcc", *CORTEX_M4F_FLAGS, "-nostdlib", "-nostartfiles",
                    "-Wl,--gc-sections", "-Wl,-emain", f"-Wl,-Map={tmp_path / 'a.map'}",
                    *map(str, objs), "-o", str(elf)], check=True)  # fmt: skip
    sizes = subprocess.run(["arm-none-eabi-size", "-A", str(objs[0])], capture_output=True,
                           text=True, check=True).stdout  # fmt: skip
    own = {p[0]: int(p[1]) for p in (x.split() for x in sizes.splitlines()) if len(p) >= 2
           and p[1].isdigit()}  # fmt: skip
    assert map_flash(tmp_path / "a.map", lib) == own[".text.get"] + own[".rodata.table"]
    assert own[".rodata.table"] == 1000 and own[".text.unused"] > 0


@needs_arm
def test_the_robust_library_footprint(robust_single: GeneratedLibrary, tmp_path: Path) -> None:
    fp = footprint(robust_single, tmp_path)
    print(f"robust single on the M4F: {fp.library} B of its own, {fp.flash} B linked")
    assert 0 < fp.library < fp.flash


@needs_arm
def test_the_robust_library_fits_64_kb(robust_single: GeneratedLibrary, tmp_path: Path) -> None:
    assert footprint(robust_single, tmp_path).library <= 64_000


@needs_arm
def test_a_single_literal_below_the_float_range_compiles_as_zero(tmp_path: Path) -> None:
    from softwrist.export.c_data import c_literal

    assert (c_literal(1e-50, "single"), c_literal(-1e-60, "single")) == ("0.0f", "-0.0f")
    assert c_literal(1e-40, "single") == "1e-40f" and c_literal(1e-50, "double") == "1e-50"
    src = tmp_path / "lit.c"
    src.write_text(f"float tiny(void) {{ return {c_literal(1e-50, 'single')}; }}\n")
    compile_m4f(src, "-Werror", "-Woverflow")  # 1e-50f: "floating constant truncated to zero"
