"""The pinned sets in requirements/ agree with pyproject.toml's ranges.

`make lock` writes requirements/base.txt (the library), test.txt (the test and lint extras) and
ros.txt (the ROS 2 bridge and pytest) from pyproject.toml with uv; the Makefile installs exactly
those sets with hashes. A range changed in pyproject.toml without `make lock`, a lock edited by
hand or an extra dropped from a lock fails here.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
LOCKS = {
    "base.txt": [],
    "test.txt": ["test"],
    "ros.txt": ["ros"],
}
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")


def locked(name: str) -> dict[str, str]:
    """The pins of one lock file: canonical name -> version; every pin carries a hash."""
    text = (ROOT / "requirements" / name).read_text()
    pins: dict[str, str] = {}
    for block in re.split(r"\n(?=[A-Za-z0-9])", text):
        m = _PIN.match(block)
        if m:
            assert "--hash=sha256:" in block, f"{name}: {m.group(1)} is pinned without a hash"
            pins[canonicalize_name(m.group(1))] = m.group(2)
    return pins


def requirements(extras: list[str]) -> list[Requirement]:
    """pyproject.toml's requirements for the library with these extras, softwrist[...] expanded."""
    project = PYPROJECT["project"]
    out = [Requirement(r) for r in project["dependencies"]]
    todo, seen = list(extras), set()
    while todo:
        extra = todo.pop()
        if extra in seen:
            continue
        seen.add(extra)
        for text in project["optional-dependencies"][extra]:
            req = Requirement(text)
            if canonicalize_name(req.name) == "softwrist":
                todo.extend(req.extras)
            else:
                out.append(req)
    return out


@pytest.mark.parametrize("lock", sorted(LOCKS))
def test_every_requirement_is_pinned_inside_its_range(lock: str) -> None:
    pins = locked(lock)
    extra_inputs = []
    if lock == "ros.txt":
        extra_inputs = [
            Requirement(line)
            for line in (ROOT / "requirements/ros-test.in").read_text().splitlines()
            if line.strip() and not line.startswith("#")
        ]
    for req in requirements(LOCKS[lock]) + extra_inputs:
        if req.marker is not None and not req.marker.evaluate(
            {"python_version": "3.11", "sys_platform": "linux", "platform_machine": "x86_64"}
        ):
            continue
        name = canonicalize_name(req.name)
        assert name in pins, f"{lock} does not pin {req.name} (run `make lock`)"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"{lock} pins {req.name}=={pins[name]} outside pyproject.toml's {req} (run `make lock`)"
        )


def test_the_demo_and_the_tests_run_the_same_versions() -> None:
    """What `make demo` installs is what the suite tested: base.txt agrees with test.txt."""
    base, test = locked("base.txt"), locked("test.txt")
    differ = {n: (v, test.get(n)) for n, v in base.items() if test.get(n) != v}
    assert not differ, f"base.txt and test.txt disagree (run `make lock`): {differ}"


def test_the_makefile_installs_the_locks_with_hashes() -> None:
    makefile = (ROOT / "Makefile").read_text()
    for lock in LOCKS:
        assert f"-r requirements/{lock}" in makefile
    assert "--require-hashes" in makefile
    # the project itself goes in without dependencies, so nothing outside the locks is resolved
    assert makefile.count("--no-deps -e .") == 3
