import numpy as np
import pytest
import torch

from quadgen.utils.arrays import float_vector


def test_float_vector_flattens_any_input_to_n_float64_values():
    for x in (torch.arange(6, dtype=torch.float32).view(2, 3), np.arange(6).reshape(3, 2), list(range(6))):
        a = float_vector(x, 6)
        assert a.dtype == np.float64 and a.shape == (6,) and a.tolist() == [0, 1, 2, 3, 4, 5]
    with pytest.raises(ValueError, match="expected 4 values"):
        float_vector([1.0, 2.0, 3.0], 4)
