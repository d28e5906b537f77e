"""A series is stored as the same JSON text whether or not it takes the fast path."""

import numpy as np

from tlqr_drake.montecarlo.store import _dumps, _jsonable, _series_json


def test_series_json_is_the_element_by_element_conversion_text():
    rng = np.random.default_rng(0)
    states = rng.standard_normal((36, 3, 4))
    runaway = states.copy()
    runaway[20:, 1, 2] = np.inf
    runaway[30:, 0, 0] = np.nan
    series = [None, [], states.tolist(), np.round(states, 9).tolist(), runaway.tolist(),
              [3, 7, 12], [np.float64(0.25), np.int64(3)], [(1.0, 2.0), (3.0, -0.0)],
              [[1e-300, 1.7976931348623157e308, 5e-324]], states]
    for value in series:
        assert _series_json(value) == _dumps(_jsonable(value))
    assert _series_json(runaway.tolist()).count('"inf"') == 16
