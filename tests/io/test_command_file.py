"""Recorded command files: written and read back exactly, and every malformed file refused
with one line naming the file, the line and the field."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from softwrist.control.live_command import LiveCommand
from softwrist.errors import ConfigError
from softwrist.io.command_file import read_command_file, write_command_file


def test_written_commands_read_back_exactly(tmp_path: Path) -> None:
    cmds = [LiveCommand(0.0, "pose", (0.1, -0.2)), LiveCommand(0.1 + 0.2, "velocity",
            (math.pi / 7, -1e-9)), LiveCommand(0.3 + 1e-12, "pose", (0.0, 0.0))]  # fmt: skip
    path = tmp_path / "cmd.csv"
    write_command_file(path, cmds)
    back = read_command_file(path)
    assert [(c.t, c.kind, c.u) for c in back] == [(c.t, c.kind, c.u) for c in cmds]


def test_comments_blank_lines_and_spaces_are_allowed(tmp_path: Path) -> None:
    path = tmp_path / "cmd.csv"
    path.write_text("# a scripted user\nt, kind, ux, uy\n\n0.5, velocity, 0.2, 0\n# held\n"
                    "1.0,pose,0.3,0.1\n")  # fmt: skip
    back = read_command_file(path)
    assert [(c.t, c.kind, c.u) for c in back] == [(0.5, "velocity", (0.2, 0.0)),
                                                  (1.0, "pose", (0.3, 0.1))]  # fmt: skip


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("", "header"),
        ("time,kind,ux,uy\n0,pose,0,0\n", "header"),
        ("t,kind,ux,uy\n", "no command"),
        ("t,kind,ux,uy\n0,pose,0\n", ":2: 3 fields"),
        ("t,kind,ux,uy\nx,pose,0,0\n", ":2: t = 'x' is not a number"),
        ("t,kind,ux,uy\nnan,pose,0,0\n", ":2: t = 'nan' must be finite"),
        ("t,kind,ux,uy\n-1,pose,0,0\n", ":2: t = -1 s must be >= 0"),
        ("t,kind,ux,uy\n1,pose,0,0\n0.5,pose,0,0\n", ":3: t = 0.5 s"),
        ("t,kind,ux,uy\n0,jump,0,0\n", ":2: kind 'jump' is unknown"),
        ("t,kind,ux,uy\n0,pose,inf,0\n", ":2: ux = 'inf' must be finite"),
        ("t,kind,ux,uy\n0,pose,0,2\n", ":2: pose uy = 2 rad is beyond"),
        ("t,kind,ux,uy\n0,velocity,-51,0\n", ":2: velocity ux = -51 rad/s is beyond"),
    ],
)
def test_a_bad_file_is_one_line_naming_the_line(tmp_path: Path, text: str, named: str) -> None:
    path = tmp_path / "cmd.csv"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        read_command_file(path)
    message = str(err.value)
    assert "\n" not in message and message.startswith(str(path)) and named in message


def test_a_missing_or_binary_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read the command file"):
        read_command_file(tmp_path / "none.csv")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="cannot read the command file"):
        read_command_file(tmp_path / "bin.csv")
