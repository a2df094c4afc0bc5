"""springbench.advise: the question's sweep (every method climbing the ladder of
iterations as far as its answer needs) and its ranked answer; every answer is a row of
the same sweep run by springbench.sweep that reaches the target, every failing method
has no such row."""

import math

import pytest

import springbench as sb


def test_advise_ranks_rows_of_its_own_sweep():
    doc = sb.advise("rope", 0.01, 1e3, accuracy=1e-3, reference_window=1.0, jobs=2)
    assert doc["question"] == {"scene": "rope", "dt": 0.01, "stiffness": 1e3, "accuracy": 1e-3}
    grid = doc["grid"]
    assert grid["time_steps"] == [0.01] and grid["stiffnesses"] == [1e3] and grid["scenes"] == ["rope"]
    # The rungs each method climbed: the ladder's first ones, as many as it needed.
    ladder = [1, 2, 5, 10, 20, 50, 100]
    assert all(counts and counts == ladder[: len(counts)] for counts in grid["iterations"].values())
    assert {c["method"]: c["counts"] for c in doc["ladder"] if c["counts"]} == grid["iterations"]
    # The trajectory error only where the reference agrees with its twin to the target.
    assert grid["reference_agreement"] == 1e-3
    rows = sb.sweep(
        methods=grid["methods"], iterations=grid["iterations"], time_steps=[0.01], stiffnesses=[1e3],
        scenes=["rope"], reference_window=1.0, reference_agreement=grid["reference_agreement"], jobs=2,
    )
    columns = [a["column"] for a in doc["advice"]["answers"]]
    assert columns == ["static_bias_max_m", "error_max_m", "trajectory_error_max_m"]
    for answer in doc["advice"]["answers"]:
        col = answer["column"]

        def reaches(r):
            ok = r["outcome"] != "diverged" and (col != "error_max_m" or r["outcome"] == "rest")
            return ok and not math.isnan(r[col]) and r[col] <= 1e-3

        good = {(r["method"], r["iterations"]) for r in rows if reaches(r)}
        for c in answer["ranked"]:
            assert (c["method"], c["iterations"]) in good
        # Ranked by CPU time per simulated second, the default cost.
        assert doc["advice"]["cost"] == "cpu"
        costs = [c["cpu_per_simulated_s"] for c in answer["ranked"]]
        assert costs == sorted(costs)
        for f in answer["failures"]:
            assert not any(m == f["method"] for m, _ in good)
        methods_ok = {m for m, _ in good}
        assert {c["method"] for c in answer["ranked"]} == methods_ok


def test_advise_refuses_bad_input():
    with pytest.raises(sb.SpringbenchError):
        sb.advise("rope", 0.01, 1e3, accuracy=-1.0)
    with pytest.raises(sb.SpringbenchError):
        sb.advise("rope", -0.01, 1e3)
