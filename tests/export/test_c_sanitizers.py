"""The exported library under AddressSanitizer + UndefinedBehaviorSanitizer and valgrind's
memcheck, on the fault cases and in closed loop.

* ``c/fault_driver.c``, a C program of the fault table (every hostile input, a corrupted
  state, an instance never set up), linked with the library built with
  ``-fsanitize=address,undefined -fno-sanitize-recover=all`` (any finding aborts it), and the
  same program without sanitisers under ``valgrind --error-exitcode``;
* the closed loop of ``test_c_faults.py`` (the Python suite's rig, every row of
  ``FAULT_CASES``) on the sanitised shared library, loaded into a Python with the ASan runtime
  preloaded.

Each test skips, naming why, where the compiler's sanitiser runtime or valgrind is missing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from softwrist.export.build import compile_objects
from softwrist.export.generate import GeneratedLibrary, write_library
from softwrist.export.registry import exported_design
from softwrist.model.params import WristParams
from softwrist.simulation.rig import rig_preset

HERE = Path(__file__).resolve().parent
DRIVER = HERE / "c" / "fault_driver.c"
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
DESIGNS = ("paper", "robust")


def _library(name: str, folder: Path) -> GeneratedLibrary:
    design = exported_design(name, WristParams(), rig=rig_preset())
    return write_library(design, folder / "lib", "double")


def _driver(lib: GeneratedLibrary, folder: Path, flags: list[str]) -> Path:
    """The fault driver linked with ``lib``'s objects compiled with ``flags`` added."""
    objs = compile_objects(lib, folder / "obj", "gcc", arch=("-g", *flags))
    exe = folder / "fault_driver"
    inc = [f"-I{d}" for d in lib.include_dirs]
    cmd = ["gcc", "-std=c99", "-g", *flags, *inc, str(DRIVER), *map(str, objs), "-lm"]
    subprocess.run([*cmd, "-o", str(exe)], check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def sanitisers(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Skip unless gcc links and runs a program with ASan and UBSan."""
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    folder = tmp_path_factory.mktemp("probe")
    src = folder / "probe.c"
    src.write_text("int main(void) { return 0; }\n")
    exe = folder / "probe"
    run = subprocess.run(["gcc", *SANITIZE, str(src), "-o", str(exe)], capture_output=True)
    if run.returncode != 0 or subprocess.run([str(exe)], capture_output=True).returncode != 0:
        pytest.skip("gcc's ASan/UBSan runtime is not installed")


@pytest.mark.parametrize("name", DESIGNS)
def test_fault_driver_is_clean_under_asan_and_ubsan(
    name: str, sanitisers: None, compiler: str, tmp_path: Path
) -> None:
    exe = _driver(_library(name, tmp_path), tmp_path, SANITIZE)
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0"}
    run = subprocess.run([str(exe)], capture_output=True, text=True, env=env, check=False)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "runtime error" not in run.stderr and "AddressSanitizer" not in run.stderr
    assert run.stdout.strip().endswith("0 failed")


@pytest.mark.parametrize("name", DESIGNS)
def test_fault_driver_is_clean_under_valgrind(name: str, compiler: str, tmp_path: Path) -> None:
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed")
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    exe = _driver(_library(name, tmp_path), tmp_path, [])
    cmd = ["valgrind", "-q", "--error-exitcode=99", "--leak-check=full", str(exe)]
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip().endswith("0 failed")


#: The closed-loop fault suite in a Python that has the ASan runtime preloaded
CLOSED_LOOP = """
import sys
from pathlib import Path
sys.path.insert(0, {here!r})
import warnings
from softwrist.export.ctypes_controller import CController
from softwrist.export.generate import write_library
import test_c_faults as t

warnings.simplefilter("ignore")
so, lib_root, name = Path({so!r}), None, {name!r}
design = t.exported_design(name, t.MODEL, rig=t.RIG)
lib = write_library(design, Path({folder!r}) / "hdr", "double")
at = t.offsets(lib, name, Path({folder!r}))
done = 0
for case in [None] + [c for c in t.FAULT_CASES if name in c.designs]:
    end = t.START + max(case.duration, 1e-3) if case else t.START
    duration = max(t.DURATION, end + (case.recovery if case else 1.0) + 0.5)
    probe, time, err = t.run_c((design, so, at), case, duration)
    assert float(err[time >= end + (case.recovery if case else 1.0)].max()) < t.TOLERANCE
    done += 1
print("closed-loop runs", done)
"""


@pytest.mark.parametrize("name", DESIGNS)
def test_closed_loop_fault_suite_is_clean_under_asan_and_ubsan(
    name: str, sanitisers: None, compiler: str, tmp_path: Path
) -> None:
    lib = _library(name, tmp_path)
    objs = compile_objects(lib, tmp_path / "obj", "gcc", arch=("-fPIC", "-g", *SANITIZE))
    so = tmp_path / "libsoftwrist_asan.so"
    link = ["gcc", "-shared", *SANITIZE, "-o", str(so), *map(str, objs), "-lm"]
    subprocess.run(link, check=True, capture_output=True)
    asan = subprocess.run(
        ["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True, check=True
    ).stdout.strip()
    if not Path(asan).exists():
        pytest.skip("gcc's libasan.so is not installed")
    script = CLOSED_LOOP.format(here=str(HERE), so=str(so), name=name, folder=str(tmp_path))
    env = {**os.environ, "LD_PRELOAD": asan, "ASAN_OPTIONS": "detect_leaks=0"}
    run = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=False
    )
    assert run.returncode == 0, run.stdout + run.stderr[-4000:]
    assert "runtime error" not in run.stderr and "AddressSanitizer" not in run.stderr
    assert "closed-loop runs" in run.stdout
