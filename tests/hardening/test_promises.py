"""Hand-written cases, one per class of the robustness promise (docs/robustness.md), messages pinned.

Each runs the real CLI (in-process through ``pedsimkit.cli.main.main``, or in a subprocess where a
signal or an exec is involved) on real files.
"""

from __future__ import annotations

import io
import os
import signal
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from pedsimkit._atomic import command_outputs, staged_path
from pedsimkit._inputs import check_npz, load_yaml_text
from pedsimkit._runlock import LOCK_NAME, run_directory_lock
from pedsimkit.cli.main import main
from pedsimkit.errors import ConfigError, DataError

REPO = Path(__file__).resolve().parents[2]
SCENE = {
    "dt": 0.1,
    "pedestrians": [{"position": [-2.0, 0.0], "goal": [2.0, 0.0]}],
    "robots": [{"position": [0.0, -2.0], "goal": [0.0, 2.0]}],
}


def run(capsys, *args: str) -> tuple[int, str]:
    """``pedsimkit ARGS`` in-process: (exit status, last stderr line)."""
    code = main(list(args))
    err = capsys.readouterr().err.strip().splitlines()
    return code, err[-1] if err else ""


def listing(root: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


# -- 1. never delete or overwrite what pedsimkit did not write ---------------------------------------------


def test_convert_trajectories_never_replaces_a_foreign_directory(tmp_path, capsys):
    traj = tmp_path / "t.txt"
    traj.write_text("".join(f"{f} {i} {0.1 * f + i} {i}.0\n" for f in range(0, 40, 10) for i in (1, 2)))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work\n")
    code, line = run(capsys, "convert-trajectories", str(traj), "--out", str(mine), "--ego-id", "1", "--overwrite")
    assert code == 2 and "is a directory that is not a bag pedsimkit wrote; refusing to replace it" in line
    assert (mine / "thesis.tex").read_text() == "years of work\n"
    # A bag directory pedsimkit wrote (its metadata carries the mark) is replaced with --overwrite.
    bag = tmp_path / "bag"
    assert run(capsys, "convert-trajectories", str(traj), "--out", str(bag), "--ego-id", "1")[0] == 0
    assert (
        "pedsimkit" in yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    )
    assert run(capsys, "convert-trajectories", str(traj), "--out", str(bag), "--ego-id", "1", "--overwrite")[0] == 0


@pytest.mark.parametrize("name", ["../../somewhere", "a/b", ".", "..", ".hidden", ""])
def test_run_name_is_one_path_component(tmp_path, capsys, name):
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump({"name": name}))
    code, line = run(capsys, "train", str(config))
    assert code == 2 and line.startswith(f"error: {config}: name: ") and "one directory name" in line


# -- 2. one validation layer ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", "--scenario", "random", "--seed", "-1"], "--seed: a seed is an integer in [0, 4294967295]"),
        (["evaluate", "orca", "--seed", "-5"], "--seed: a seed is an integer in [0, 4294967295], got -5"),
        (["train", "configs/smoke.yaml", "--seed", "-1"], "--seed: a seed is an integer"),
        (["simulate", "--scenario", "random", "--dt", "inf"], "--dt: must be a finite number, got inf"),
        (["simulate", "--scenario", "random", "--dt", "nan"], "--dt: must be a finite number, got nan"),
        (["simulate", "--scenario", "random", "--steps", "100000000000000"], "--steps: needs about 17.1 PiB"),
        (["evaluate", "orca", "--episodes", "100000000000"], "--episodes: needs about 372.5 TiB"),
        (["train", "configs/smoke.yaml", "--device", "tpu"], "--device: expected cpu, cuda or cuda:<index>"),
        (["view", "x.rrd", "--port", "70000"], "--port: must be <= 65535, got 70000"),
    ],
)
def test_values_refused_before_work(capsys, args, message):
    code, line = run(capsys, *args)
    assert code == 2 and line.startswith("error: ") and message in line, line
    if "needs about" in message:
        assert "over the memory budget of" in line and "PEDSIMKIT_MEMORY_BUDGET" in line


def test_device_checked_against_torch(capsys):
    if torch.cuda.is_available():
        index = torch.cuda.device_count()
        code, line = run(capsys, "train", "configs/smoke.yaml", "--device", f"cuda:{index}")
        assert code == 2 and f"torch reports {index} CUDA device(s)" in line
    else:
        code, line = run(capsys, "train", "configs/smoke.yaml", "--device", "cuda")
        assert code == 2 and "torch reports no CUDA device" in line


def test_start_stamp_is_a_ros_time(tmp_path, capsys):
    code, line = run(capsys, "convert-trajectories", "t.txt", "--out", str(tmp_path / "b"), "--start-stamp", "1e300")
    assert code == 2 and "--start-stamp: must be <= 4.29497e+09" in line


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("dt: .inf\npedestrians: []\n", "dt: Input should be a finite number"),
        ("dt: .nan\npedestrians: []\n", "dt: Input should be a finite number"),
        ("dt: 1.0e+300\npedestrians: []\n", "dt: Input should be less than or equal to 10"),
        ("pedestrians: [{position: [1.0e+308, 0], goal: [0, 0]}]\n", "position[0]: Input should be less than"),
        ("pedestrians: []\ngoal_region: [0, 0, .nan, 1]\n", "goal_region[2]: Input should be a finite number"),
        ("pedestrians: []\nbehaviors: {orcaa: {}}\n", "behaviors.orcaa: unknown behavior 'orcaa' (did you mean"),
        ("pedestrians: []\ndt: 0.1\ndt: 0.2\n", "duplicate key 'dt'"),
        ("a: " + "[" * 100 + "]" * 100 + "\n", "nested deeper than 64 levels at line 1"),
    ],
)
def test_scenario_fields(tmp_path, capsys, text, message):
    scene = tmp_path / "s.yaml"
    scene.write_text(text)
    code, line = run(capsys, "simulate", str(scene), "--steps", "2")
    assert code == 2 and line.startswith(f"error: {scene}: ") and message in line, line


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "the training config is empty"),
        ("seed: -1\n", "seed: Input should be greater than or equal to 0"),
        ("seed: 1\nseed: 2\n", "duplicate key 'seed'"),
        ("a:\n" + "".join("  " * i + "b:\n" for i in range(1, 80)), "nested deeper than 64 levels"),
    ],
)
def test_config_fields(tmp_path, capsys, text, message):
    config = tmp_path / "c.yaml"
    config.write_text(text)
    code, line = run(capsys, "train", str(config))
    assert code == 2 and line.startswith(f"error: {config}: ") and message in line, line


def test_huge_rollout_refused_with_estimate(tmp_path, capsys):
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump({"runner": {"transitions_per_update": 10**9}}))
    code, line = run(capsys, "train", str(config))
    assert code == 2 and "runner.transitions_per_update: needs about" in line and "over the memory budget" in line


# -- 3./4. outputs: checked first, staged, moved only on success --------------------------------------------


def test_output_paths_checked_before_any_work(tmp_path, capsys):
    (tmp_path / "adir").mkdir()
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = [
        (["simulate", "--scenario", "random", "--out", str(tmp_path / "adir")], "is a directory, not a file to write"),
        (["simulate", "--scenario", "random", "--out", "/dev/null"], "not a regular file (a device, FIFO or socket)"),
        (
            ["simulate", "--scenario", "random", "--png", str(tmp_path / "no" / "x.png")],
            f"--png: the directory {tmp_path / 'no'} of {tmp_path / 'no' / 'x.png'} does not exist",
        ),
        (
            ["simulate", "--scenario", "random", "--out", str(afile), "--rrd", str(afile)],
            "is also the output of --out",
        ),
        (["export", "policy.pt", "--out-dir", str(afile)], "exists and is not a directory"),
        (["evaluate", "orca", "--json", str(tmp_path / "adir")], "is a directory, not a file to write"),
    ]
    for args, message in cases:
        code, line = run(capsys, *args)
        assert code == 2 and message in line, (args, line)
    assert afile.read_text() == "x"


def test_outputs_appear_together_or_not_at_all(tmp_path):
    out, rrd = tmp_path / "a.csv", tmp_path / "a.rrd"
    with pytest.raises(RuntimeError), command_outputs() as outputs:
        outputs.file(out, "--out")
        outputs.file(rrd, "--rrd")
        from pedsimkit._atomic import atomic_write_text

        atomic_write_text(out, "rows\n")
        staged_path(rrd).write_text("recording")
        assert not out.exists() and not rrd.exists()  # nothing at the final names while the command runs
        raise RuntimeError("the command fails at the end")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    with command_outputs() as outputs:
        outputs.file(out, "--out")
        from pedsimkit._atomic import atomic_write_text

        atomic_write_text(out, "rows\n")
    assert out.read_text() == "rows\n" and sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]


def _default_signal_handlers() -> None:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_DFL)


@pytest.mark.parametrize(
    ("signum", "status", "message"),
    [(signal.SIGINT, 130, "error: interrupted"), (signal.SIGTERM, 143, "error: interrupted (SIGTERM)")],
)
def test_signals_leave_nothing_at_the_final_names(tmp_path, signum, status, message):
    # 20,000 episodes: minutes of work, so the signal always lands in a running command (2,000 could
    # finish within the second below on an idle machine, and the test then checked nothing).
    command = [sys.executable, "-m", "pedsimkit.cli.main", "evaluate", "orca", "--episodes", "20000"]
    command += ["--rrd", "e.rrd", "--json", "e.json", "--png", "e.png"]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    process = subprocess.Popen(
        command,
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        # As from a terminal: when the suite itself runs as a background job (`make test &`), SIGINT
        # is ignored and inherited, and the CLI rightly leaves an inherited SIG_IGN alone.
        preexec_fn=_default_signal_handlers,
    )
    deadline = time.monotonic() + 240
    while not any(p.name.startswith(".e.rrd") for p in tmp_path.iterdir()):  # the recording has started
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.1)
    time.sleep(1.0)
    assert process.poll() is None, "the command ended before the signal: nothing was interrupted"
    process.send_signal(signum)
    _, err = process.communicate(timeout=120)
    assert process.returncode == status, err.decode(errors="replace")[-3000:]  # the cause, when it fails
    assert err.decode().strip().splitlines()[-1] == message
    assert list(tmp_path.iterdir()) == []


# -- 3. run directories, resume state, safe loading, special files -----------------------------------------


def test_second_writer_refused_naming_the_holder(tmp_path):
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from pedsimkit._runlock import run_directory_lock\n"
            "with run_directory_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)",
            str(tmp_path / "run"),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        refused = rf"in use by pid {holder.pid} on .*; wait for it to finish"
        with pytest.raises(ConfigError, match=refused), run_directory_lock(tmp_path / "run"):
            pass
    finally:
        holder.kill()  # like SIGKILL during training: the kernel drops the lock with the process
        holder.wait()
    with run_directory_lock(tmp_path / "run"):
        assert (tmp_path / "run" / LOCK_NAME).is_file()


def test_lock_leaves_no_empty_directory(tmp_path):
    with pytest.raises(ConfigError), run_directory_lock(tmp_path / "new"):
        raise ConfigError("the run failed its checks")
    assert not (tmp_path / "new").exists()


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory) -> Path:
    """A one-iteration smoke run with TensorBoard on (where rsl-rl would put its git diff)."""
    from pedsimkit.policies.config import load_train_config
    from pedsimkit.policies.trainer import train

    run_dir = tmp_path_factory.mktemp("run") / "r"
    config = load_train_config(
        REPO / "configs" / "smoke.yaml",
        {
            "runner.iterations": 1,
            "algorithm.num_learning_epochs": 1,
            "runner.transitions_per_update": 64,
            "logging.progress_bar": False,
            "env.groups": [{"scenario": "empty", "behavior": "static", "count": 2}],
        },
    )
    train(config, run_dir)
    return run_dir


def test_no_working_tree_diff_by_default(trained_run):
    assert (trained_run / "tensorboard").is_dir()
    assert not (trained_run / "tensorboard" / "git").exists()
    assert (trained_run / LOCK_NAME).is_file()  # the note of the last holder


def test_damaged_resume_state(trained_run, tmp_path, capsys):
    import shutil

    run_dir = tmp_path / "r"
    shutil.copytree(trained_run, run_dir)
    (run_dir / "config.yaml").write_text("- not a config\n")
    code, line = run(capsys, "train", "configs/smoke.yaml", "--run-dir", str(run_dir), "--resume", "--iterations", "2")
    saved = run_dir / "config.yaml"
    assert code == 2 and line == f"error: {saved}: damaged (not a run config); restore it or use another --run-dir"


def test_crafted_checkpoints(trained_run, tmp_path):
    from pedsimkit.policies.rsl import load_checkpoint_dict

    data = torch.load(next((trained_run / "checkpoints").glob("model_*.pt")), weights_only=True)
    data["iter"] = "abc"
    torch.save(data, tmp_path / "iter.pt")
    with pytest.raises(DataError, match=r"damaged checkpoint: 'iter' is 'abc', not an iteration number"):
        load_checkpoint_dict(tmp_path / "iter.pt")

    class Payload:
        def __reduce__(self):  # would run a command if unpickled without weights_only
            return (os.system, ("echo pwned",))

    torch.save({"actor_state_dict": Payload()}, tmp_path / "evil.pt")
    with pytest.raises(DataError) as caught:
        load_checkpoint_dict(tmp_path / "evil.pt")
    assert "refused: holds Python objects" in str(caught.value) and "weights_only=False" not in str(caught.value)


@pytest.mark.parametrize("special", ["fifo", "/dev/urandom", "/dev/zero"])
def test_special_files_refused_before_reading(tmp_path, capsys, special):
    path = tmp_path / "fifo" if special == "fifo" else Path(special)
    if special == "fifo":
        os.mkfifo(path)
    for args in (["simulate", str(path)], ["train", str(path)]):
        code, line = run(capsys, *args)
        assert code == 2 and line == f"error: {path}: not a regular file (a FIFO, device or socket); " + (
            "a scenario file must be one" if args[0] == "simulate" else "a training config must be one"
        )


def test_oversized_scenario_refused_before_parsing(tmp_path, capsys):
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (9 << 20))
    code, line = run(capsys, "simulate", str(big))
    assert code == 2 and line == f"error: {big}: 9.0 MiB is larger than a scenario file may be (4.0 MiB)"


# -- 5. crafted files -----------------------------------------------------------------------------------


def _npz(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


def test_npz_header_checked_against_the_file(tmp_path):
    path = _npz(tmp_path / "d.npz", {"time": np.zeros(4)})
    assert check_npz(path, "dataset", 1 << 30) == {"time": (4,)}
    # The same archive with a header that claims 10**12 values (7.3 TiB): refused from the header alone.
    crafted = tmp_path / "crafted.npz"
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(crafted, "w") as target:
        blob = source.read("time.npy").replace(b"(4,)", b"(1000000000000,)".ljust(4))
        target.writestr("time.npy", blob)
    with pytest.raises(DataError, match=r"time: the header claims 7\.3 TiB .* damaged or crafted"):
        check_npz(crafted, "dataset", 1 << 30)
    # A zip bomb: a small file that unpacks past the budget.
    bomb = _npz(tmp_path / "bomb.npz", {"maps": np.zeros((64, 1024, 1024), np.uint8)})
    with pytest.raises(DataError, match=r"the arrays unpack to 64\.0 MiB, more than a dataset may hold \(1\.0 MiB\)"):
        check_npz(bomb, "dataset", 1 << 20)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "|u1", "fortran_order": False, "shape": (128, 1 << 20)})
    with zipfile.ZipFile(tmp_path / "zipbomb.npz", "w", zipfile.ZIP_DEFLATED) as target:  # 128 MiB of zeros
        target.writestr("maps.npy", header.getvalue() + bytes(128 << 20))
    with pytest.raises(DataError, match=r"unpack to 128\.0 MiB \(\d+ times\): a zip bomb, not a dataset"):
        check_npz(tmp_path / "zipbomb.npz", "dataset", 1 << 30)


def test_dataset_metadata_nesting(tmp_path):
    from pedsimkit.io import load_dataset

    meta = '{"x": ' + "[" * 5000 + "]" * 5000 + "}"
    path = _npz(tmp_path / "d.npz", {"meta": np.array(meta)})
    with pytest.raises(DataError, match=r"meta: JSON nested too deeply|meta: JSON nested deeper than 64"):
        load_dataset(path)


def test_yaml_limits_are_iterative():
    text = "a:\n" + "".join("  " * i + "b:\n" for i in range(1, 5000))
    with pytest.raises(ConfigError, match="nested deeper than 64 levels at line 65"):
        load_yaml_text(text, "deep.yaml")
    with pytest.raises(ConfigError, match=r"nested deeper than 64 levels|exceeded maximum nesting depth"):
        load_yaml_text("[" * 100000, "flow.yaml")  # libyaml's scanner may refuse first: one line either way


def test_malformed_metrics_for_curves(tmp_path, capsys):
    for text, message in [
        ("iteration,mean_reward\n1,abc\n", "line 2 is not a row of numbers"),
        ("a,b\n1,2\n", "no column 'iteration' (not a pedsimkit metrics.csv)"),
        (b"\xff\xfe", "not a text (UTF-8) file"),
    ]:
        run_dir = tmp_path / f"r{len(str(text))}"
        run_dir.mkdir()
        target = run_dir / "metrics.csv"
        target.write_bytes(text) if isinstance(text, bytes) else target.write_text(text)
        code, line = run(capsys, "curves", str(run_dir))
        assert code == 2 and line == f"error: {target}: {message}"
        assert not (run_dir / "training_curves.png").exists()


# -- 6. servers -------------------------------------------------------------------------------------------


def test_view_web_busy_port(tmp_path, capsys):
    scene = tmp_path / "s.yaml"
    scene.write_text(yaml.safe_dump(SCENE))
    assert run(capsys, "simulate", str(scene), "--steps", "3", "--rrd", str(tmp_path / "s.rrd"))[0] == 0
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        # In a subprocess: if the check failed, view would exec the viewer in place of the test.
        result = subprocess.run(
            [sys.executable, "-m", "pedsimkit.cli.main", "view", str(tmp_path / "s.rrd"), "--web", "--port", str(port)],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"error: --port: cannot serve on 127.0.0.1:{port} (already in use); choose another with --port"
    ]


def test_broken_pipe_is_quiet():
    result = subprocess.run(
        f"{sys.executable} -m pedsimkit.cli.main plugins | head -c 1", shell=True, capture_output=True, text=True
    )
    assert "Traceback" not in result.stderr


def test_message_definition_that_contains_itself(tmp_path, capsys):
    """A bag whose embedded TrackedPersons definition nests itself: rosbags would recurse until the stack ends."""
    from rosbags.rosbag1 import Writer

    bag = tmp_path / "loop.bag"
    definition = (
        "spencer_tracking_msgs/TrackedPersons child\nint32 x\n" + "=" * 80 + "\n"
        "MSG: spencer_tracking_msgs/TrackedPersons\nspencer_tracking_msgs/TrackedPersons child\nint32 x\n"
    )
    with Writer(bag) as writer:
        msgtype = "spencer_tracking_msgs/msg/TrackedPersons"
        connection = writer.add_connection(
            "/spencer/perception/tracked_persons", msgtype, msgdef=definition, md5sum="0" * 32
        )
        writer.write(connection, 1, b"\x00" * 8)
    code, line = run(capsys, "import-bag", str(bag), "--out", str(tmp_path / "d.npz"))
    assert code == 2 and "its embedded definition does not parse (ValueError: " in line and "contains itself" in line
    assert not (tmp_path / "d.npz").exists()


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupt_a_library_wraps_still_ends_as_interrupted(monkeypatch, capsys, signum, status):
    # Some libraries catch whatever interrupts them and raise their own error (numba while compiling
    # is one): a signal that arrives there must still end the command as interrupted, not exit 1.
    from pedsimkit.cli import main as cli_main
    from pedsimkit.cli import plugins_cmd

    def wrapping_library() -> None:
        try:
            signal.raise_signal(signum)
        except BaseException as exc:
            raise RuntimeError("compilation failed") from exc

    monkeypatch.setattr(plugins_cmd, "get_registry", wrapping_library)
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in previous:
        signal.signal(s, signal.SIG_DFL)  # as from a terminal (the suite may run as a background job)
    try:
        assert cli_main.main(["plugins"]) == status
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("error: interrupted")
