import pytest
import torch
from pydantic import ValidationError

from pedsimkit.policies.network import MapEncoder, NetworkConfig


@pytest.mark.parametrize(("strides", "side"), [((1, 1, 1), 6), ((2, 1, 1), 3), ((2, 2, 1), 1)])
def test_strides_set_the_trunk_output(strides, side):
    config = NetworkConfig(channels=(4, 8, 8), strides=strides, feature_dim=16)
    assert config.output_side(48) == side
    encoder = MapEncoder([1, 3], 48, config)
    flat = encoder.trunks[0](torch.zeros(2, 4, 48, 48))
    assert flat.shape == (2, 8 * side * side)
    assert encoder([torch.zeros(5, 1, 48, 48), torch.zeros(5, 3, 48, 48)]).shape == (5, 16)


@pytest.mark.parametrize(
    ("strides", "pools", "side"), [((2, 1, 1), (True, True, False), 6), ((1, 1, 1), (True, False, True), 12)]
)
def test_a_dropped_pool_keeps_a_finer_trunk_output(strides, pools, side):
    config = NetworkConfig(channels=(4, 8, 8), strides=strides, pools=pools, feature_dim=16)
    assert config.output_side(48) == side
    encoder = MapEncoder([1, 3], 48, config)
    assert sum(isinstance(layer, torch.nn.MaxPool2d) for layer in encoder.trunks[0]) == sum(pools)
    assert encoder.trunks[0](torch.zeros(2, 4, 48, 48)).shape == (2, 8 * side * side)
    assert encoder.fc[0].in_features == 8 * side * side


@pytest.mark.parametrize("fusion", ["stack", "separate"])
def test_channels_last_gives_the_plain_layout_values(fusion):
    torch.manual_seed(0)
    config = NetworkConfig(channels=(4, 8, 8), strides=(2, 1, 1), feature_dim=16, fusion=fusion)
    encoder = MapEncoder([1, 3], 48, config)
    maps = [torch.rand(3, 1, 48, 48), torch.rand(3, 3, 48, 48)]
    if fusion == "stack":
        parts = [encoder.trunks[0](torch.cat(maps, dim=1).contiguous())]
    else:
        parts = [trunk(m.contiguous()) for trunk, m in zip(encoder.trunks, maps, strict=True)]
    expected = encoder.fc(torch.cat(parts, dim=1))
    torch.testing.assert_close(encoder(maps), expected, rtol=1e-5, atol=1e-6)


def test_bad_network_configs_are_refused():
    with pytest.raises(ValidationError, match="strides must be positive"):
        NetworkConfig(strides=(0, 1, 1))
    with pytest.raises(ValidationError, match="odd"):
        NetworkConfig(kernel_sizes=(2, 3, 3))
    with pytest.raises(ValueError, match="too small"):
        MapEncoder([1], 8, NetworkConfig(strides=(2, 2, 2)))
