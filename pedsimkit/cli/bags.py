"""``pedsimkit import-bag`` and ``pedsimkit convert-trajectories``: real recordings in and out of bags."""

from __future__ import annotations

import inspect
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from pedsimkit._atomic import _UMASK, check_replaceable
from pedsimkit.cli.common import fields_as_flags
from pedsimkit.errors import ConfigError
from pedsimkit.io import (
    EgoPedestrian,
    ImportOptions,
    ImportResult,
    PathFollower,
    VirtualRobot,
    import_bag,
    list_topics,
    read_trajectories,
    write_trajectory_bag,
)

__all__ = ["check_output", "register"]


def _floats(text: str, count: int, flag: str) -> tuple[float, ...]:
    """``"1,2,3"`` -> (1.0, 2.0, 3.0), exactly ``count`` finite numbers."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{flag}: expected {count} comma-separated numbers, got {text!r}") from None
    if len(values) != count or not all(abs(v) < float("inf") for v in values):
        raise ConfigError(f"{flag}: expected {count} comma-separated finite numbers, got {text!r}")
    return values


def check_output(path: Path | None, flag: str) -> None:
    """Before any work: ``path`` can be written (not a directory, its directory exists and is writable)."""
    if path is None:
        return
    if path.is_dir():
        raise ConfigError(f"{flag}: {path} is a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"{flag}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ConfigError(f"{flag}: the directory {parent} is not writable")


def _print_topics(bags: list[Path]) -> None:
    topics, warnings = list_topics(bags)
    rows = [(t.name, t.msgtype, str(t.count), t.source if not t.decodable else f"ok ({t.source})") for t in topics]
    heads = ("topic", "type", "messages", "decoding")
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(heads)]
    typer.echo("  ".join(f"{h:<{w}}" for h, w in zip(heads, widths, strict=True)).rstrip())
    for row in rows:
        typer.echo("  ".join(f"{c:<{w}}" for c, w in zip(row, widths, strict=True)).rstrip())
    for warning in warnings:
        typer.echo(f"warning: {warning}", err=True)


def _print_summary(result: ImportResult) -> None:
    """What an import made, one line per part."""
    d, sel = result.dataset, result.selection
    typer.echo(f"frames      {len(d)} ({d.time[-1]:.1f} s, clock {d.meta['clock']})")
    typer.echo(f"tracks      {sel.tracks[0] if sel.tracks else 'none'} ({int(d.track_mask.sum())} track samples)")
    typer.echo(f"lasers      {', '.join(sel.lasers) or 'none'} ({int(d.has_laser.sum())} frames with a scan)")
    typer.echo(f"robot pose  {d.meta['robot_pose_source']}; velocity: {d.meta['robot_velocity_source']}")
    typer.echo(f"cmd_vel     {sel.cmd_vel[0] if sel.cmd_vel else 'none'}")
    typer.echo(f"messages    {result.messages}")


_FLAG_OF_FIELD = {"rate_hz": "--rate", "world_frame": "--odom-frame", "laser_topics": "--laser-topic"}
"""ImportOptions fields whose option is not the field's name (``--tf-tolerance`` for ``tf_tolerance_s``:
a ``_s``/``_hz`` unit suffix is dropped)."""

_CLI_SPECIFIC = {
    "laser_topics": (
        list[str] | None,
        None,
        "LaserScan topic; repeat for several (default: all but echo1/echo2)",
    ),
    "use_laser": (bool, False, "ignore laser scans (sensor maps stay zero)"),
    "laser_mount": (str | None, None, "X,Y,YAW_DEG of laser frames without a transform"),
    "footprint_radius": (float, "field", "robot footprint in the sensor map, m (0: none)"),
}
"""Options that differ from their field in type: (annotation, default, help); ``--no-laser`` sets
``use_laser`` False, ``--laser-mount`` is parsed from ``X,Y,YAW_DEG``, ``--footprint-radius 0`` is None;
``"field"``: the field's default."""

_SINGLE_FLAG_BOOLS = {"use_laser": "--no-laser", "drop_scanless": "--drop-scanless"}
"""Boolean options with one flag (the others get typer's ``--x/--no-x`` pair)."""


def import_option_flag(field: str) -> str:
    """The ``import-bag`` option of an :class:`~pedsimkit.io.ImportOptions` field."""
    if field in _SINGLE_FLAG_BOOLS:
        return _SINGLE_FLAG_BOOLS[field]
    if field in _FLAG_OF_FIELD:
        return _FLAG_OF_FIELD[field]
    return "--" + field.removesuffix("_hz").removesuffix("_s").replace("_", "-")


def _import_option_parameters() -> list[inspect.Parameter]:
    """One typer option per :class:`~pedsimkit.io.ImportOptions` field: its type, default and help."""
    parameters = []
    for name, field in ImportOptions.model_fields.items():
        annotation, default, help_text = _CLI_SPECIFIC.get(name, (field.annotation, "field", field.description))
        if default == "field":
            default = field.default
        # Booleans other than the single-flag ones get typer's --x/--no-x pair from the field's name.
        pair = annotation is bool and name not in _SINGLE_FLAG_BOOLS
        names = [] if pair else [import_option_flag(name)]
        option = typer.Option(*names, help=help_text)
        parameters.append(
            inspect.Parameter(
                name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=Annotated[annotation, option]
            )
        )
    return parameters


def _import_options_from_flags(values: dict[str, Any]) -> ImportOptions:
    """The validated :class:`~pedsimkit.io.ImportOptions` of the command's options; errors name the flag."""
    values = dict(values)
    values["laser_topics"] = tuple(values["laser_topics"] or ())
    values["use_laser"] = not values["use_laser"]  # the option is --no-laser
    if values["laser_mount"]:
        values["laser_mount"] = _floats(values["laser_mount"], 3, "--laser-mount")
    if values["footprint_radius"] == 0:
        values["footprint_radius"] = None  # 0 draws no footprint
    flags = {name: import_option_flag(name) for name in ImportOptions.model_fields}
    with fields_as_flags(flags):
        return ImportOptions(**values)


def _import_bag(
    bags: list[Path],
    out: Path | None,
    list_only: bool,
    rrd: Path | None,
    **option_values: Any,
) -> None:
    """Import a people-tracking recording into a replay dataset (per-frame ego maps, robot motion, tracks)."""
    if list_only:
        _print_topics(bags)
        return
    if out is None:
        raise ConfigError("--out: give the dataset file to write (or --list to only list the topics)")
    check_output(out, "--out")  # both outputs checked before a long import, not after
    check_output(rrd, "--rrd")
    if rrd is not None and rrd.resolve() == out.resolve():
        raise ConfigError(f"--rrd: {rrd} is also the --out dataset")
    options = _import_options_from_flags(option_values)
    started = time.perf_counter()
    result = import_bag(bags, options)
    for warning in result.warnings:
        typer.echo(f"warning: {warning}", err=True)
    # The recording goes to a temporary sibling first: a failure leaves neither output behind.
    pending = _record_pending(result.dataset, rrd) if rrd is not None else None
    try:
        result.dataset.save(out)
    except BaseException:
        if pending is not None:
            pending.unlink(missing_ok=True)
        raise
    if pending is not None and rrd is not None:
        os.replace(pending, rrd)
    _print_summary(result)
    typer.echo(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB) in {time.perf_counter() - started:.1f} s")
    if rrd is not None:
        typer.echo(f"wrote {rrd}")


def _import_bag_command() -> Callable[..., None]:
    """``import-bag``'s typer command: the fixed arguments, then one option per ImportOptions field."""

    def import_bag_cmd(**values: Any) -> None:
        _import_bag(**values)

    fixed = [
        inspect.Parameter(
            "bags",
            inspect.Parameter.POSITIONAL_OR_KEYWORD,
            annotation=Annotated[
                list[Path], typer.Argument(help="ROS1 .bag files, or one ROS2 bag (directory, .db3 or .mcap)")
            ],
        ),
        inspect.Parameter(
            "out",
            inspect.Parameter.KEYWORD_ONLY,
            default=None,
            annotation=Annotated[Path | None, typer.Option("--out", help="dataset to write (.npz)")],
        ),
        inspect.Parameter(
            "list_only",
            inspect.Parameter.KEYWORD_ONLY,
            default=False,
            annotation=Annotated[bool, typer.Option("--list", help="only list the topics (name, type, count)")],
        ),
    ]
    rrd = inspect.Parameter(
        "rrd",
        inspect.Parameter.KEYWORD_ONLY,
        default=None,
        annotation=Annotated[
            Path | None, typer.Option(help="also write the dataset as a rerun recording (pedsimkit view)")
        ],
    )
    import_bag_cmd.__signature__ = inspect.Signature([*fixed, *_import_option_parameters(), rrd])  # type: ignore[attr-defined]  # typer reads the generated signature
    import_bag_cmd.__doc__ = _import_bag.__doc__
    return import_bag_cmd


def _record_pending(dataset: Any, rrd: Path) -> Path:
    """The dataset's rerun recording, written to a temporary sibling of ``rrd`` (renamed by the caller)."""
    from pedsimkit.viz.dataset import record_dataset  # rerun loads only when --rrd asks for a recording

    fd, name = tempfile.mkstemp(prefix=f".{rrd.name}.", suffix=".tmp", dir=rrd.parent if str(rrd.parent) else ".")
    os.close(fd)
    tmp = Path(name)
    try:
        record_dataset(dataset, tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def convert_trajectories_cmd(
    trajectories: Annotated[Path, typer.Argument(help="ETH/UCY obsmat.txt (8 columns) or a 'frame id x y' file")],
    out: Annotated[Path, typer.Option("--out", help="bag to write: .bag (ROS1); a directory, .db3 or .mcap (ROS2)")],
    fmt: Annotated[
        str | None, typer.Option("--format", help="ros1, sqlite3 or mcap (default: by --out suffix)")
    ] = None,
    ego_id: Annotated[int | None, typer.Option(help="this pedestrian is the robot (it leaves the tracks)")] = None,
    virtual_robot: Annotated[str | None, typer.Option(help="X0,Y0,X1,Y1: a robot driving from start to goal")] = None,
    follow_id: Annotated[int | None, typer.Option(help="a robot driving along this pedestrian's path")] = None,
    robot_speed: Annotated[float, typer.Option(help="virtual robot speed, m/s")] = 0.5,
    start_time: Annotated[float, typer.Option(help="virtual robot start, s after the first annotation")] = 0.0,
    frame_rate: Annotated[float | None, typer.Option(help="frame numbers per second (default: from 2.5 Hz)")] = None,
    annotation_rate: Annotated[float, typer.Option(help="annotations per second without --frame-rate, Hz")] = 2.5,
    start_stamp: Annotated[float, typer.Option(help="ROS time of the first annotation, s")] = 1.0e9,
    overwrite: Annotated[bool, typer.Option(help="replace an existing output")] = False,
) -> None:
    """Convert ETH/UCY trajectories into a SPENCER-format bag (tracks in odom, the ego robot on /tf)."""
    chosen = [x is not None for x in (ego_id, virtual_robot, follow_id)]
    if sum(chosen) != 1:
        raise ConfigError("give exactly one of --ego-id ID, --virtual-robot X0,Y0,X1,Y1 or --follow-id ID")
    if not out.parent.is_dir():  # before reading the trajectories
        raise ConfigError(f"--out: the directory {out.parent} does not exist")
    if out.exists() and not overwrite:
        raise ConfigError(f"--out: {out} exists already (pass --overwrite to replace it)")
    check_replaceable(out, "--out")  # only a file or a bag pedsimkit wrote, even with --overwrite
    traj = read_trajectories(trajectories, frame_rate, annotation_rate)
    if ego_id is not None:
        ego: EgoPedestrian | VirtualRobot | PathFollower = EgoPedestrian(ego_id)
    elif virtual_robot is not None:
        x0, y0, x1, y1 = _floats(virtual_robot, 4, "--virtual-robot")
        ego = VirtualRobot((x0, y0), (x1, y1), robot_speed, start_time)
    else:
        assert follow_id is not None
        ego = PathFollower(follow_id, robot_speed)
    with fields_as_flags({"speed": "--robot-speed", "format": "--format"}):
        summary = write_trajectory_bag(traj, ego, out, fmt, start_stamp_s=start_stamp, overwrite=overwrite)
    typer.echo(f"read        {trajectories} ({len(traj.ids)} samples, velocities {traj.velocity_source})")
    typer.echo(f"frames      {summary['frames']} ({summary['duration_s']:.1f} s)")
    typer.echo(f"tracks      {summary['tracks_written']} ({summary['pedestrians']} pedestrians)")
    typer.echo(f"wrote {out} ({summary['format']})")


def register(app: typer.Typer) -> None:
    app.command("import-bag")(_import_bag_command())
    app.command("convert-trajectories")(convert_trajectories_cmd)
