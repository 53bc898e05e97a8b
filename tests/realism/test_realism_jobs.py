"""``realism --jobs``: the batches spread over worker processes give the results of one process, bit for bit."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from realism_synthetic import HEAD_ON, Walker, write_obsmat

from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import ConfigError
from pedsimkit.eval._realism_jobs import resolve_jobs
from pedsimkit.eval._realism_tracks import load_scene
from pedsimkit.eval.realism import RealismConfig, load_scenes, realism

FAST = RealismConfig(bootstrap=50)


def _names() -> list[str]:
    names = ["sfm", "orca", "static"]
    if "distracted" in get_registry().names("behavior"):
        names.append("distracted")  # draws from its environment's generator: the streams must travel too
    return names


def _assert_same(one, many) -> None:
    assert [(s.scene, s.behavior) for s in one.scores] == [(s.scene, s.behavior) for s in many.scores]
    for a, b in zip(one.scores, many.scores, strict=True):
        assert a.metrics == b.metrics, (a.scene, a.behavior)
        if a.simulated is not None:
            assert b.simulated is not None
            np.testing.assert_array_equal(a.simulated.positions, b.simulated.positions)
            np.testing.assert_array_equal(a.simulated.nearest, b.simulated.nearest)
            np.testing.assert_array_equal(a.simulated.steps, b.simulated.steps)
            np.testing.assert_array_equal(a.simulated.arrived_step, b.simulated.arrived_step)
    assert one.recorded == many.recorded


def test_worker_processes_give_the_results_of_one_process(tmp_path):
    walkers = [*HEAD_ON, Walker(5, 2, (1.0, -3.0), (0.3, 0.9), 15), Walker(6, 1, (6.0, 3.0), (-0.8, -0.8), 12)]
    scenes = {
        "mixed": load_scene("mixed", write_obsmat(tmp_path / "mixed" / "obsmat.txt", walkers)),
        "head_on": load_scene("head_on", write_obsmat(tmp_path / "head_on" / "obsmat.txt", HEAD_ON)),
    }
    for mode in ("focal", "all"):
        config = FAST.model_copy(update={"mode": mode, "batch_size": 1})  # one batch per track: 6 batches
        one = realism(scenes, _names(), config, jobs=1)
        two = realism(scenes, _names(), config, jobs=2)
        _assert_same(one, two)
    # The strategies differ: equality above is not trivial.
    assert one.score("sfm").metrics["ade"] != one.score("static").metrics["ade"]


def test_worker_processes_on_a_real_scene(shared_data):
    scenes = load_scenes(["zara01"], shared_data / "opentraj")
    config = RealismConfig(max_tracks=12, batch_size=4, bootstrap=50)  # 3 batches
    _assert_same(realism(scenes, _names(), config, jobs=1), realism(scenes, _names(), config, jobs=2))


def test_jobs_must_not_be_negative():
    assert resolve_jobs(3) == 3 and resolve_jobs(0) >= 1
    with pytest.raises(ConfigError, match=r"^jobs: must be >= 0"):
        resolve_jobs(-1)


def test_an_error_in_a_worker_is_one_line(tmp_path, cli):
    walkers = [*HEAD_ON, Walker(5, 2, (1.0, -3.0), (0.3, 0.9), 15)]
    data = write_obsmat(tmp_path / "mixed" / "obsmat.txt", walkers)
    params = tmp_path / "bad.yaml"
    params.write_text("sfm: {relaxation_time: -1.0}\n")
    result = cli(
        "realism", str(data), "--behavior", "sfm", "--params", str(params), "--batch-size", "1", "--jobs", "2",
        "--bootstrap", "0",
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith("error: ") and "relaxation_time" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    result = cli("realism", str(data), "--jobs", "-1")
    assert result.returncode == 2 and result.stderr.startswith("error: --jobs: must be >= 0"), result.stderr


def _children(pid: int) -> set[int]:
    tasks = Path(f"/proc/{pid}/task")
    out: set[int] = set()
    for task in tasks.iterdir() if tasks.is_dir() else []:
        with contextlib.suppress(OSError):  # the task ended meanwhile
            out |= {int(c) for c in (task / "children").read_text().split()}
    return out


def _started_workers(pid: int) -> set[int]:
    """The pool workers of ``pid`` that ignore SIGINT already (their initializer ran)."""
    out = set()
    for child in _children(pid):
        with contextlib.suppress(OSError):
            if b"spawn_main" not in Path(f"/proc/{child}/cmdline").read_bytes():
                continue  # the resource tracker
            status = Path(f"/proc/{child}/status").read_text()
            ignored = int(next(line for line in status.splitlines() if line.startswith("SigIgn:")).split()[1], 16)
            if ignored & (1 << (signal.SIGINT - 1)):
                out.add(child)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _default_signal_handlers() -> None:
    os.setpgrp()  # a process group of its own, like a terminal's foreground job
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_DFL)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads the process tree from /proc")
def test_ctrl_c_stops_the_workers_and_exits_130(shared_data):
    command = [sys.executable, "-m", "pedsimkit.cli.main", "realism", "students03", "eth", "--jobs", "2"]
    command += ["--data-root", str(shared_data / "opentraj"), "--behavior", "orca,sfm"]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    process = subprocess.Popen(
        command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=_default_signal_handlers
    )
    try:
        deadline = time.monotonic() + 600
        workers: set[int] = set()
        while len(workers) < 2:  # both workers running (not still booting: see pedsimkit/eval/_realism_jobs.py)
            assert time.monotonic() < deadline and process.poll() is None
            time.sleep(0.2)
            workers = _started_workers(process.pid)
        assert process.poll() is None, "the command ended before the signal: nothing was interrupted"
        os.killpg(process.pid, signal.SIGINT)  # Ctrl-C: the whole foreground group
        _, err = process.communicate(timeout=120)
        text = err.decode(errors="replace")
        assert process.returncode == 130, text[-3000:]
        assert text.strip().splitlines()[-1] == "error: interrupted" and "Traceback" not in text, text[-3000:]
        deadline = time.monotonic() + 30
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(_alive(pid) for pid in workers), "worker processes outlived the command"
    finally:  # a failed check leaves nothing running
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
