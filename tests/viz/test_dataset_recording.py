"""`import-bag --rrd`: an imported recording read back with rerun's own reader."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_import_bag_writes_a_rerun_recording(tmp_path, cli):
    from rerun.chunk import RrdReader
    from testsupport.bags import spencer_texts, write_scenario

    bag = tmp_path / "s.bag"
    write_scenario(bag, "ros1", spencer_texts(None))
    rrd = tmp_path / "s.rrd"
    result = cli("import-bag", str(bag), "--out", str(tmp_path / "d.npz"), "--rrd", str(rrd))
    assert result.returncode == 0, result.stderr
    entities, rows = set(), {}
    for chunk in RrdReader(str(rrd)).stream().to_chunks():
        entities.add(chunk.entity_path)
        if "step" in chunk.timeline_names:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    from pedsimkit.io import load_dataset

    frames = len(load_dataset(tmp_path / "d.npz"))
    assert any(e.endswith("/world/robots") or "/world/robot" in e for e in entities), entities
    maps = [e for e in entities if "sensor_map" in e]
    assert maps, entities
    assert max(rows.values()) == frames


def test_validate_replay_writes_a_rerun_recording(tmp_path, cli):
    from rerun.chunk import RrdReader
    from testsupport.bags import spencer_texts, write_scenario

    bag = tmp_path / "s.bag"
    write_scenario(bag, "ros1", spencer_texts(None))
    assert cli("import-bag", str(bag), "--out", str(tmp_path / "d.npz")).returncode == 0
    rrd = tmp_path / "v.rrd"
    result = cli("validate", "orca", str(tmp_path / "d.npz"), "--mode", "replay", "--window", "4", "--rrd", str(rrd))
    if result.returncode == 2 and "nothing to replay" in result.stderr:
        import pytest

        pytest.skip("the synthetic recording's robot moves too little for a replay window")
    assert result.returncode == 0, result.stderr
    entities = {chunk.entity_path for chunk in RrdReader(str(rrd)).stream().to_chunks()}
    assert any("/world/" in e for e in entities), entities
