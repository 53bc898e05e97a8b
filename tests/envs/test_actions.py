import numpy as np
import pytest

from pedsimkit.envs.actions import DISCRETE_ACTIONS, continuous_to_commands, discrete_to_commands
from pedsimkit.errors import ConfigError


def test_the_28_pairs():
    assert DISCRETE_ACTIONS.shape == (28, 2)
    assert set(np.round(DISCRETE_ACTIONS[:, 0], 6)) == {0.0, 0.2, 0.4, 0.6}
    assert set(np.round(DISCRETE_ACTIONS[:, 1], 6)) == {-0.9, -0.6, -0.3, 0.0, 0.3, 0.6, 0.9}
    assert len({tuple(a) for a in DISCRETE_ACTIONS}) == 28
    assert np.all(DISCRETE_ACTIONS[:, 0] >= 0)


def test_discrete_accepts_float_indices():
    np.testing.assert_array_equal(discrete_to_commands(np.array([[3.0], [27.0]])), DISCRETE_ACTIONS[[3, 27]])


@pytest.mark.parametrize("bad", [28, -1, 2.5, np.nan])
def test_discrete_out_of_range(bad):
    with pytest.raises(ConfigError, match="expected an"):
        discrete_to_commands(np.array([bad]))


def test_continuous_clipped_never_backwards():
    out = continuous_to_commands(np.array([[-1.0, 2.0], [0.3, -0.2], [9.0, -9.0]]))
    np.testing.assert_allclose(out, [[0.0, 0.9], [0.3, -0.2], [0.6, -0.9]])


def test_continuous_nan_is_an_error():
    with pytest.raises(ConfigError, match="NaN"):
        continuous_to_commands(np.array([[np.nan, 0.0]]))
