"""``simulate --rrd/--png`` and ``pedsimkit view`` through the real command line."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import cv2
import pytest
from testsupport.cli import run_cli
from viz_helpers import read_rrd, registered_strategies


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """One ``simulate`` run with --out, --rrd and --png (module-wide: it is the slow part)."""
    name = registered_strategies("sfm", "orca", "constant-velocity")[0]
    tmp = tmp_path_factory.mktemp("sim")
    args = ["simulate", "--scenario", "random", "--behavior", name, "--steps", "40", "--seed", "1"]
    done = run_cli(*args, "--out", str(tmp / "a.csv"), "--rrd", str(tmp / "run.rrd"), "--png", str(tmp / "run.png"))
    assert done.returncode == 0, done.stderr
    plain = run_cli(*args, "--out", str(tmp / "b.csv"))
    assert plain.returncode == 0, plain.stderr
    assert (tmp / "a.csv").read_bytes() == (tmp / "b.csv").read_bytes()  # the CSV contract is untouched
    summary = plain.stdout.replace(str(tmp / "b.csv"), "OUT")
    assert done.stdout.replace(str(tmp / "a.csv"), "OUT").startswith(summary)  # the summary is untouched
    assert f"wrote {tmp / 'run.rrd'}" in done.stdout and f"wrote {tmp / 'run.png'}" in done.stdout
    return tmp, name


def test_simulate_writes_a_recording_with_every_frame(simulated):
    tmp, _ = simulated
    entities = read_rrd(tmp / "run.rrd")
    for path in ("/env0/world/pedestrians", "/env0/world/robots", "/env0/robot0/action"):
        assert entities[path].steps == list(range(41)), path
    assert entities["/env0/world/trails/pedestrians"].steps == list(range(0, 41, 5))
    assert not list(tmp.glob(".*.tmp"))
    assert (tmp / "run.rrd").stat().st_mode & 0o044  # readable like any other output, not 0600


def test_simulate_writes_a_png(simulated):
    tmp, _ = simulated
    image = cv2.imread(str(tmp / "run.png"))
    assert image is not None and image.shape == (800, 800, 3)


def test_simulate_rrd_into_a_missing_directory_fails_cleanly(cli, tmp_path):
    name = registered_strategies("sfm", "orca", "constant-velocity")[0]
    done = cli(
        "simulate",
        "--scenario",
        "empty",
        "--behavior",
        name,
        "--steps",
        "2",
        "--rrd",
        str(tmp_path / "no" / "x.rrd"),
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"error: --rrd: the directory {tmp_path / 'no'} of {tmp_path / 'no' / 'x.rrd'} does not exist"
    ]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such recording file"),
        (b"", "not a readable rerun recording"),
        (b"RRF2 but not really a recording", "not a readable rerun recording"),
    ],
)
def test_view_bad_files_are_one_line_errors(cli, tmp_path, content, message):
    path = tmp_path / "bad.rrd"
    if content is not None:
        path.write_bytes(content)
    done = cli("view", str(path), "--web")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {path}: {message}"), done.stderr


def test_view_truncated_recording_is_an_error(cli, simulated, tmp_path):
    tmp, _ = simulated
    data = (tmp / "run.rrd").read_bytes()
    (tmp_path / "cut.rrd").write_bytes(data[: len(data) // 2])
    done = cli("view", str(tmp_path / "cut.rrd"), "--web")
    assert done.returncode == 2 and "not a readable rerun recording" in done.stderr


def test_view_native_without_display_says_use_web(cli, simulated, monkeypatch):
    tmp, _ = simulated
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        pytest.skip("a display is present; the native viewer would open")
    done = cli("view", str(tmp / "run.rrd"))
    assert done.returncode == 2 and "use --web" in done.stderr


def test_view_web_serves_on_loopback(simulated):
    tmp, _ = simulated
    from pedsimkit.viz.viewer import rerun_binary

    rerun_binary()  # rerun-sdk is a dependency: its viewer binary must be there
    port, web_port = _free_port(), _free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pedsimkit.cli.main",
            "view",
            str(tmp / "run.rrd"),
            "--web",
            "--port",
            str(port),
            "--web-port",
            str(web_port),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        status = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=2) as response:
                    status = response.status
                    break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                time.sleep(0.3)
        if status is None:
            proc.kill()
            output = proc.communicate(timeout=10)[0]
            last_lines = output.strip().splitlines()[-5:] or proc.returncode
            pytest.fail(f"the web viewer did not answer within 60 s: {last_lines}")
        assert status == 200
        # Bound to the loopback interface only (no wildcard listener).
        if shutil.which("ss"):
            listening = subprocess.run(["ss", "-ltn"], capture_output=True, text=True).stdout
            for p in (port, web_port):
                lines = [line for line in listening.splitlines() if f":{p} " in line]
                assert lines and all("127.0.0.1:" in line for line in lines), lines
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
    assert proc.poll() is not None
    # The viewer was the process itself (exec), so nothing is left listening.
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", web_port))


def _same_recording(first: Path, second: Path, work: Path) -> bool:
    """rerun's own comparison of two recordings, each first re-chunked by ``rrd optimize``: the SDK
    flushes its chunks every 200 ms, so how rows fall into chunks depends on timing, not on data."""
    from pedsimkit.viz.viewer import rerun_binary

    compacted = []
    for index, path in enumerate((first, second)):
        out = work / f"optimized_{index}.rrd"
        done = subprocess.run(
            [rerun_binary(), "rrd", "optimize", str(path), "-o", str(out)], capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr
        compacted.append(str(out))
    # --unordered ignores row order; wall-clock timelines are off and ids are fixed.
    same = subprocess.run(
        [rerun_binary(), "rrd", "compare", "--unordered", *compacted], capture_output=True, text=True, timeout=120
    )
    return same.returncode == 0


def test_same_seed_gives_the_same_recording(simulated, tmp_path):
    tmp, name = simulated
    args = ["simulate", "--scenario", "random", "--behavior", name, "--steps", "40", "--seed", "1"]
    assert run_cli(*args, "--rrd", str(tmp_path / "again.rrd")).returncode == 0
    assert _same_recording(tmp / "run.rrd", tmp_path / "again.rrd", tmp_path)
    other = ["simulate", "--scenario", "random", "--behavior", name, "--steps", "40", "--seed", "2"]
    assert run_cli(*other, "--rrd", str(tmp_path / "other.rrd")).returncode == 0
    assert not _same_recording(tmp / "run.rrd", tmp_path / "other.rrd", tmp_path)
