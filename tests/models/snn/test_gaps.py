"""Gap classes (spikekal.models.snn.gaps): the class of a gap, the nearest seen class, and
the adaptation's move spread over the classes, by hand."""
import numpy as np
import pytest

from spikekal.models.config import NetworkConfig
from spikekal.models.snn.gaps import GapTable, gap_class, nearest_seen


@pytest.mark.parametrize("gap, classes, expected", [
    (0, 8, 0), (1, 8, 1), (2, 8, 1), (3, 8, 2), (6, 8, 2), (7, 8, 3), (14, 8, 3), (15, 8, 4),
    (126, 8, 6), (127, 8, 7), (10_000, 8, 7), (5, 1, 0), (5, 2, 1),
])
def test_the_class_of_a_gap_is_the_log2_of_its_interval(gap, classes, expected):
    assert gap_class(gap, classes) == expected


def test_an_unseen_class_takes_the_nearest_seen_one_the_lower_of_two():
    assert nearest_seen(np.array([False, True, False, False, True, False])) == [1, 1, 1, 4, 4, 4]
    assert nearest_seen(np.array([True, False, True])) == [0, 0, 2]
    assert nearest_seen(np.array([False, False])) == [0, 1]


def test_the_adaptations_move_spreads_to_every_class_inside_its_box():
    table = GapTable(NetworkConfig(n_state=4, n_obs=2, gain_elements=(0, 3),
                                   gap_classes=3), outputs=2)
    table.constants[:] = [[0.5, 0.1], [0.6, 0.2], [0.7, 0.3]]
    table.boxes = [(np.array([0.0, 0.0]), np.array([1.0, 1.0]))] * 2 \
        + [(np.array([0.0, 0.0]), np.array([0.72, 1.0]))]
    share = np.array([0.0, 0.05])
    table.spread(0, np.array([0.04, 0.0]), share)
    # class 0 is the step's own (stored by the filter); the second output did not move
    np.testing.assert_allclose(table.constants, [[0.5, 0.1], [0.64, 0.2], [0.72, 0.3]])
