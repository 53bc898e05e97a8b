"""The world's fast vector lengths give the floats of ``np.linalg.norm(v, axis=-1)``, bit for bit."""

from __future__ import annotations

import numpy as np

from pedsimkit.core.world import _length


def test_lengths_equal_numpys_norm_bit_for_bit():
    rng = np.random.default_rng(0)
    with np.errstate(over="ignore", under="ignore"):
        for scale in (1e-300, 1e-160, 1e-8, 1.0, 1e3, 1e150, 1e200):  # underflow and overflow included
            v = rng.normal(size=(40, 30, 2)) * scale
            v[0, :4] = [[np.inf, 1.0], [np.nan, 0.0], [-0.0, 0.0], [0.0, -np.inf]]
            np.testing.assert_array_equal(_length(v), np.linalg.norm(v, axis=-1), err_msg=str(scale))
            strided = v[:, ::3]  # a view, as the world passes differences of its arrays
            np.testing.assert_array_equal(_length(strided), np.linalg.norm(strided, axis=-1))
