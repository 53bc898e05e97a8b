"""A property-based fuzzer of the whole CLI, driven by what each command declares.

For every command, hypothesis draws an argument list from the command's own click parameters
(options, flags, positional arguments) with values chosen for their type: extreme and malformed
numbers for ints and floats, odd paths for paths (missing, a directory, a FIFO, /dev/null, a file
that is not what the command reads, a crafted YAML, a directory of someone else's files), and
names, mixtures and junk for strings. Each run happens in a fresh sandbox directory and must

- exit with 0 or 2 (never a traceback, never 1);
- on 2, print at most a few lines on stderr, the last ``error: ...``, and leave the sandbox exactly
  as it was (no new file, no changed file, no temporary);
- on 0, leave every file that was not named as an output unchanged and no temporary behind.

Derandomised: CI runs the same cases every time. ``-m slow`` runs a longer profile.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import stat
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[2]

INTS = ["1", "2", "0", "-1", "2147483648", "9223372036854775808", "-9223372036854775809", "1" + "0" * 30, "x"]
FLOATS = ["0.5", "0", "nan", "inf", "-inf", "1e308", "-1e308", "-0.0", "1e-320", "-1", "1e20", "abc"]
STRINGS = [
    "orca",
    "sfm",
    "straight",
    "random",
    "circular",
    "empty",
    "nope",
    "",
    "orca:0.5,sfm:0.5",
    "orca:-1",
    "a:b",
    "cpu",
    "cuda:7",
    "tpu",
    "1,2,3",
    "nan,0,0,0",
    "0,0,1,1",
    "both",
    "../x",
    "-",
    "é",
    "x" * 300,
]
PATHS = [
    "out.csv",
    "scene.yaml",
    "missing.yaml",
    "nodir/out.csv",
    "adir",
    "precious",
    "fifo",
    "/dev/null",
    "empty.yaml",
    "deep.yaml",
    "dup.yaml",
    "junk.bin",
    "scene.yaml",
    "traj.txt",
    "run",
    "out.png",
    "out.rrd",
    "out.json",
    "out.bag",
    "outdir",
]
CHEAP = {
    # Options that decide how long a valid run takes: always drawn, from values that are quick or refused.
    "simulate": {"--steps": ["1", "2", "3", "0", "-1", "2147483648", "1" + "0" * 30]},
    "evaluate": {"--episodes": ["1", "2", "3", "0", "-1", "2147483648", "9223372036854775808"]},
    "reproduce": {"--episodes": ["0", "-1", "2147483648", "9223372036854775808"]},
    "demo": {"--episodes": ["0", "-1", "2147483648", "9223372036854775808"]},
    "export": {"--samples": ["0", "-1", "2", "2147483648"]},
    "calibrate": {"--trials": ["0", "-1", "2147483648"]},
}
VALID = {
    # Values that make a run succeed, drawn half of the time for these parameters: the fuzzer
    # must also reach the paths where outputs are written and moved into place.
    "simulate": {"scenario_file": ["scene.yaml"], "--scenario": ["random", "circular", "empty"]},
    "evaluate": {"policy": ["orca", "straight"], "--scenario": ["random-orca", "circular-sfm"]},
    "convert-trajectories": {"trajectories": ["traj.txt"], "--ego-id": ["1", "2"], "--follow-id": ["1"]},
    "curves": {"run_dir": ["run"]},
    "plugins": {"--kind": ["behavior", "sensor", "policy"]},
}
ARGUMENTS = {
    # Positional arguments whose valid values would start long runs: only invalid ones.
    "realism": ["nope", "missing.yaml", "fifo", "junk.bin", "adir"],
}
NEVER = {"view": {"--web"}}  # a valid recording never appears, but never serve from a test anyway


def _commands() -> dict[str, Any]:
    """The click commands typer builds from the app (typer vendors click: read them by attribute)."""
    import typer.main

    from pedsimkit.cli.main import app

    return dict(typer.main.get_command(app).commands)  # type: ignore[attr-defined]


COMMANDS = _commands()


def _pool(param: Any) -> list[str]:
    """Values for one parameter, by the type its command declares."""
    declared = str(getattr(param.type_descriptor, "annotation", ""))
    if "Path" in declared or param.name in ("policy", "checkpoint"):
        return PATHS + (["orca", "straight"] if param.name == "policy" else [])
    if "float" in declared:
        return FLOATS
    if "int" in declared:
        return INTS
    return STRINGS


def _values(command: str, key: str, pool: list[str]) -> st.SearchStrategy[str]:
    valid = VALID.get(command, {}).get(key)
    return st.sampled_from(valid) | st.sampled_from(pool) if valid else st.sampled_from(pool)


@st.composite
def command_lines(draw: st.DrawFn, name: str) -> list[str]:
    """Command ``name`` and an argument list drawn from its declared parameters."""
    command = COMMANDS[name]
    args: list[str] = []
    for param in command.params:
        if param.param_type_name == "argument":
            if not param.required and draw(st.booleans()):
                continue
            count = 1 if param.nargs == 1 else draw(st.integers(1, 2))
            args += [draw(_values(name, param.name, ARGUMENTS.get(name, _pool(param)))) for _ in range(count)]
    for param in command.params:
        if param.param_type_name != "option" or param.name == "help":
            continue
        flag = max(param.opts, key=len)
        if flag in NEVER.get(name, set()) or flag in CHEAP.get(name, {}):
            continue
        if not param.required and draw(st.integers(0, 3)) != 3:  # a few options per run: valid runs happen too
            continue
        if param.is_flag:
            args.append(flag)
        else:
            args += [flag, draw(_values(name, flag, _pool(param)))]
    for flag, values in CHEAP.get(name, {}).items():
        args += [flag, draw(st.sampled_from(values))]
    if draw(st.integers(0, 9)) == 0:  # now and then an option the command does not have
        args.append(draw(st.sampled_from(["--nope", "-x", "--seed", "--out"])))
    return [name, *args]


def _sandbox(root: Path) -> None:
    """The files the drawn paths name; the same set for every example."""
    (root / "adir").mkdir()
    (root / "precious").mkdir()
    (root / "precious" / "notes.txt").write_text("not pedsimkit's\n")
    os.mkfifo(root / "fifo")
    (root / "empty.yaml").write_text("")
    (root / "deep.yaml").write_text("a: " + "[" * 200 + "]" * 200 + "\n")
    (root / "dup.yaml").write_text("dt: 0.1\ndt: 0.2\npedestrians: []\n")
    (root / "junk.bin").write_bytes(bytes(range(256)) * 4)
    scene = {
        "dt": 0.1,
        "pedestrians": [{"position": [-2.0, 0.0], "goal": [2.0, 0.0]}],
        "robots": [{"position": [0.0, -2.0], "goal": [0.0, 2.0]}],
    }
    (root / "scene.yaml").write_text(yaml.safe_dump(scene))
    (root / "traj.txt").write_text("".join(f"{f} {i} {0.1 * f + i} {i}.0\n" for f in range(0, 40, 10) for i in (1, 2)))
    (root / "run").mkdir()
    (root / "run" / "metrics.csv").write_text(
        "iteration,mean_reward,success_rate,episodes,collect_s,learn_s\n0,1.0,0.5,3,0.1,0.1\n1,2.0,0.6,3,0.1,0.1\n"
    )


def _snapshot(root: Path) -> dict[str, tuple[str, str]]:
    """{relative path: (kind, content digest)} of everything under ``root``."""
    found: dict[str, tuple[str, str]] = {}
    for path in sorted(root.rglob("*")):
        mode = path.lstat().st_mode
        if stat.S_ISREG(mode):
            found[str(path.relative_to(root))] = ("file", hashlib.sha256(path.read_bytes()).hexdigest())
        else:
            found[str(path.relative_to(root))] = ("dir" if stat.S_ISDIR(mode) else "special", "")
    return found


def _run(argv: list[str], root: Path) -> tuple[int, str]:
    from pedsimkit.cli.main import main

    err, out = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(root)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = main(argv)
    finally:
        os.chdir(cwd)
    return code, err.getvalue()


def _check(argv: list[str], root: Path) -> None:
    before = _snapshot(root)
    code, err = _run(argv, root)
    after = _snapshot(root)
    assert code in (0, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    leftovers = [p for p in after if Path(p).name.endswith(".tmp") or Path(p).name.endswith(".lock")]
    assert not leftovers, (argv, leftovers)
    if code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert lines and lines[-1].startswith("error: ") and len(lines) <= 4, (argv, err)
        assert after == before, (argv, err, set(after.items()) ^ set(before.items()))
        return
    named = set(argv)
    for path, entry in before.items():
        if path in named and entry[0] == "file":
            continue  # an output the user named may be replaced: a regular file only, never a directory's content
        assert after.get(path) == entry, (argv, path, "changed or removed although not an output")


SETTINGS = {"deadline": None, "derandomize": True, "suppress_health_check": list(HealthCheck)}


def _fuzz(tmp_path_factory: pytest.TempPathFactory, name: str, examples: int) -> None:
    @settings(max_examples=examples, **SETTINGS)
    @given(command_lines(name))
    def fuzz(argv: list[str]) -> None:
        root = tmp_path_factory.mktemp("fuzz")
        _sandbox(root)
        _check(argv, root)

    fuzz()


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_cli_fuzz(tmp_path_factory, name):
    _fuzz(tmp_path_factory, name, 12)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_cli_fuzz_long(tmp_path_factory, name):
    _fuzz(tmp_path_factory, name, 100)


def test_every_command_is_fuzzed():
    """The fuzzer reads the commands from the app: a new command is fuzzed without editing this file."""
    assert {"simulate", "evaluate", "train", "export", "curves", "view", "convert-trajectories"} <= set(COMMANDS)
    for name, command in COMMANDS.items():
        assert command.params, name
