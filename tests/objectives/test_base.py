import numpy as np

from stormbo.objectives import FinalDepth, Flooding, FlowExceedance, Objective, Reading


def _series(rng):
    return {
        Reading("link", "O1", "flow"): rng.uniform(0, 8, 400),
        Reading("link", "O2", "flow"): rng.uniform(0, 8, 400),
        Reading("node", "1", "flooding"): np.where(rng.random(400) < 0.1, rng.random(400), 0.0),
        Reading("node", "1", "depth"): rng.uniform(0, 2, 1),
    }


def test_the_term_values_are_each_terms_own_value_and_sum_to_the_objective():
    objective = (FlowExceedance("O1", 4.0) + Flooding("1", weight=1e4) + FinalDepth("1", above=0.1, weight=1e3)
                 + FlowExceedance("O2", 2.0, weight=3.0))
    rng = np.random.default_rng(0)
    for _ in range(20):
        series = _series(rng)
        terms = objective.term_values(series)
        assert terms.dtype == np.float64 and terms.shape == (4,)
        assert terms.tolist() == [float(t.value(series)) for t in objective.terms]  # each term on its own
        # the oracle: the loop of the objective's definition, a sum of the terms' values
        assert objective.value(series) == Objective.total(terms) == float(sum(t.value(series) for t in objective.terms))
        assert np.isclose(terms.sum(), objective.value(series), rtol=1e-14, atol=0.0)
    single = FlowExceedance("O1", 4.0)  # a term is a one-term objective
    assert single.term_values(series).tolist() == [single.value(series)]


def test_term_names_are_short_unique_and_in_order():
    objective = FlowExceedance("O1", 4.0) + Flooding("1", weight=1e4) + FinalDepth("1", above=0.1) + Flooding("1")
    assert objective.term_names == ("FlowExceedance O1", "Flooding 1", "FinalDepth 1", "Flooding 1 #2")
    assert len(objective.term_names) == len(objective.terms)


def test_a_negative_weight_penalty_or_threshold_is_refused_with_the_reason():
    """Minimised, a negative weight or penalty would reward overflow or flooding; no series stays
    under a negative threshold. FlowVolume's weight is signed (pystorms' zeta rewards the plant's
    inflow with -0.1)."""
    import pytest

    from stormbo.objectives import DepthBand, FloodedVolume, FlowChange, FlowVolume, VolumeExceedance

    reward = "the objective is minimised, so a negative one would reward what the term measures"
    for make, key in [(lambda: FlowExceedance("C7", 2.0, weight=-1.0), "weight"),
                      (lambda: FlowExceedance("C7", -2.0), "threshold"),
                      (lambda: Flooding("J3", weight=-1e3), "weight"),
                      (lambda: Flooding("J3", weight=0.0, penalty=-1e6), "penalty"),
                      (lambda: FinalDepth("SU1", above=-0.5), "above"),
                      (lambda: VolumeExceedance("C7", -1.0), "threshold"),
                      (lambda: FloodedVolume("J3", weight=-1.0), "weight"),
                      (lambda: FlowChange("O1", weight=-0.01), "weight"),
                      (lambda: DepthBand("SU1", 0.0, 2.0, weight=-1.0), "weight")]:
        with pytest.raises(ValueError, match=f"{key} must be >= 0, got -") as info:
            make()
        assert (reward in str(info.value)) == (key in ("weight", "penalty"))
    assert FlowVolume("C14", weight=-0.1).weight == -0.1
    assert Flooding("J3", weight=0.0, penalty=0.0).weight == 0.0  # zero: a term that is off
