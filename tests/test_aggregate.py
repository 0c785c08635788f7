"""The rliable aggregates of a study report: reproducible, and the figures they are about."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from multiswipt.orchestration.experiments.report.aggregate import (
    improvement_estimates,
    iqm_estimates,
)

pytestmark = pytest.mark.filterwarnings("ignore::FutureWarning")


def _scores() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(3)
    return {"a": rng.random((5, 3)), "b": 0.5 * rng.random((5, 3))}


def test_iqm_is_the_interquartile_mean_and_its_interval_holds_it():
    scores = _scores()
    est = iqm_estimates(scores)
    for k, (point, low, high) in est.items():
        assert point == pytest.approx(stats.trim_mean(scores[k].ravel(), 0.25))
        assert low <= point <= high


def test_intervals_reproduce_and_do_not_depend_on_the_other_rows():
    scores = _scores()
    np.random.seed(0)
    before = np.random.random()
    np.random.seed(0)
    first = iqm_estimates(scores)
    assert np.random.random() == before  # the caller's global numpy state is put back
    assert iqm_estimates(scores) == first
    assert iqm_estimates({"a": scores["a"]})["a"] == first["a"]
    pairs = [("a", "b")]
    assert improvement_estimates(scores, pairs) == improvement_estimates(scores, pairs)


def test_probability_of_improvement_of_a_dominating_configuration_is_one():
    scores = _scores()
    dominating = {"hi": scores["b"] + 1.0, "lo": scores["b"]}
    point, low, high = improvement_estimates(dominating, [("hi", "lo")])[("hi", "lo")]
    assert (point, low, high) == (1.0, 1.0, 1.0)
    point, _, _ = improvement_estimates(dominating, [("lo", "hi")])[("lo", "hi")]
    assert point == 0.0
