"""The mean pose at rest (core/control/rest_average.py) against numpy's mean of the samples."""

import numpy as np
from rolling_disk_ros.core.control.rest_average import RestAverage
from rolling_disk_ros.core.model.dynamics import DiskState

#: Round-off of a running mean of a few hundred O(1) numbers.
ROUND_OFF = 1e-12


def test_running_mean_is_the_mean_of_the_samples_and_resets():
    rng = np.random.default_rng(7)
    average = RestAverage()
    assert average.mean() is None and average.count == 0
    positions = 1.0 + 1e-3 * rng.standard_normal((400, 3))
    angles = 0.3 + 2e-3 * rng.standard_normal(400)
    headings = np.stack([np.cos(angles), np.sin(angles), np.zeros(400)], axis=1)
    for x, gamma in zip(positions, headings):
        average.add(DiskState(x, gamma, 0.0, 0.0))
    mean = average.mean()
    assert average.count == 400
    np.testing.assert_allclose(mean.position, positions.mean(axis=0), rtol=0.0, atol=ROUND_OFF)
    expected = headings.mean(axis=0) / np.linalg.norm(headings.mean(axis=0))
    np.testing.assert_allclose(mean.heading, expected, rtol=0.0, atol=ROUND_OFF)
    # The noise of the mean falls as 1 / sqrt(k): 1e-3 / 20 here, well below one sample's.
    assert np.linalg.norm(mean.position - 1.0) < 3 * 1e-3 * np.sqrt(3) / 20
    assert (mean.rolling_rate, mean.steering_rate) == (0.0, 0.0)
    average.reset()
    assert average.mean() is None and average.count == 0
