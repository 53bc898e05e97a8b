"""``pedsimkit import-bag`` and ``pedsimkit convert-trajectories``: real recordings in and out of bags."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from pedsimkit._atomic import check_replaceable
from pedsimkit.errors import ConfigError

if TYPE_CHECKING:
    from pedsimkit.io import ImportResult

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
    from pedsimkit.io import list_topics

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


def import_bag_cmd(
    bags: Annotated[list[Path], typer.Argument(help="ROS1 .bag files, or one ROS2 bag (directory, .db3 or .mcap)")],
    out: Annotated[Path | None, typer.Option("--out", help="dataset to write (.npz)")] = None,
    list_only: Annotated[bool, typer.Option("--list", help="only list the topics (name, type, count)")] = False,
    tracks_topic: Annotated[
        str | None,
        typer.Option(help="track topic (SPENCER TrackedPersons, pedsim AgentStates, people_msgs/People)"),
    ] = None,
    laser_topic: Annotated[
        list[str] | None,
        typer.Option(help="LaserScan topic; repeat for several (default: all but echo1/echo2)"),
    ] = None,
    no_laser: Annotated[bool, typer.Option("--no-laser", help="ignore laser scans (sensor maps stay zero)")] = False,
    odom_topic: Annotated[
        str | None, typer.Option(help="nav_msgs/Odometry topic (pose if tf lacks it; velocity)")
    ] = None,
    cmd_vel_topic: Annotated[
        str | None,
        typer.Option(help="geometry_msgs/Twist(Stamped) topic of recorded commands (default: /cmd_vel)"),
    ] = None,
    odom_frame: Annotated[str, typer.Option(help="world (odometry) frame id")] = "odom",
    base_frame: Annotated[str, typer.Option(help="robot frame id")] = "base_footprint",
    rate: Annotated[float, typer.Option(help="frames per second (0: one frame per track message)")] = 10.0,
    goal_horizon: Annotated[float, typer.Option(help="local target: the robot pose this many s ahead")] = 2.0,
    max_age: Annotated[float, typer.Option(help="ignore tracks, scans, commands older than this at a frame, s")] = 0.5,
    tf_tolerance: Annotated[float, typer.Option(help="clamp transforms this far outside their range, s")] = 0.1,
    keep_occluded: Annotated[bool, typer.Option(help="draw tracks flagged occluded in the pedestrian map")] = False,
    relative_velocity: Annotated[bool, typer.Option(help="pedestrian-map velocities relative to the robot")] = False,
    pedestrian_radius: Annotated[float, typer.Option(help="pedestrian disc radius in the map, m")] = 0.3,
    velocity_scale: Annotated[
        float | None, typer.Option(help="m/s mapped to 1 in the pedestrian map (default 0.5; relative 1.1)")
    ] = None,
    footprint_radius: Annotated[float, typer.Option(help="robot footprint in the sensor map, m (0: none)")] = 0.17,
    inflation_radius: Annotated[float, typer.Option(help="also mark sensor-map cells this close to a hit, m")] = 0.0,
    map_size: Annotated[int, typer.Option(help="map cells per side")] = 48,
    map_resolution: Annotated[float, typer.Option(help="map cell side, m")] = 0.125,
    laser_mount: Annotated[str | None, typer.Option(help="X,Y,YAW_DEG of laser frames without a transform")] = None,
    drop_scanless: Annotated[
        bool, typer.Option("--drop-scanless", help="leave out frames without a laser scan (default: keep, warn)")
    ] = False,
    rrd: Annotated[
        Path | None, typer.Option(help="also write the dataset as a rerun recording (pedsimkit view)")
    ] = None,
) -> None:
    """Import a people-tracking recording into a replay dataset (per-frame ego maps, robot motion, tracks)."""
    from pedsimkit.io import ImportOptions, import_bag

    if list_only:
        _print_topics(bags)
        return
    if out is None:
        raise ConfigError("--out: give the dataset file to write (or --list to only list the topics)")
    check_output(out, "--out")  # both outputs checked before a long import, not after
    check_output(rrd, "--rrd")
    if rrd is not None and rrd.resolve() == out.resolve():
        raise ConfigError(f"--rrd: {rrd} is also the --out dataset")
    mount = _floats(laser_mount, 3, "--laser-mount") if laser_mount else None
    options = ImportOptions(
        tracks_topic=tracks_topic,
        laser_topics=tuple(laser_topic or ()),
        use_laser=not no_laser,
        odom_topic=odom_topic,
        cmd_vel_topic=cmd_vel_topic,
        world_frame=odom_frame,
        base_frame=base_frame,
        rate_hz=rate,
        goal_horizon_s=goal_horizon,
        max_age_s=max_age,
        tf_tolerance_s=tf_tolerance,
        keep_occluded=keep_occluded,
        relative_velocity=relative_velocity,
        pedestrian_radius=pedestrian_radius,
        velocity_scale=velocity_scale,
        inflation_radius=inflation_radius,
        footprint_radius=footprint_radius if footprint_radius > 0 else None,
        map_size=map_size,
        map_resolution=map_resolution,
        laser_mount=mount,  # type: ignore[arg-type]  # three floats, checked
        drop_scanless=drop_scanless,
    )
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


def _record_pending(dataset: Any, rrd: Path) -> Path:
    """The dataset's rerun recording, written to a temporary sibling of ``rrd`` (renamed by the caller)."""
    import tempfile

    from pedsimkit._atomic import _UMASK
    from pedsimkit.viz.dataset import record_dataset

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
    from pedsimkit.io import (
        EgoPedestrian,
        PathFollower,
        VirtualRobot,
        read_trajectories,
        write_trajectory_bag,
    )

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
    summary = write_trajectory_bag(traj, ego, out, fmt, start_stamp_s=start_stamp, overwrite=overwrite)
    typer.echo(f"read        {trajectories} ({len(traj.ids)} samples, velocities {traj.velocity_source})")
    typer.echo(f"frames      {summary['frames']} ({summary['duration_s']:.1f} s)")
    typer.echo(f"tracks      {summary['tracks_written']} ({summary['pedestrians']} pedestrians)")
    typer.echo(f"wrote {out} ({summary['format']})")


def register(app: typer.Typer) -> None:
    app.command("import-bag")(import_bag_cmd)
    app.command("convert-trajectories")(convert_trajectories_cmd)
