"""depaint.train: reserved until the library trainer (target depaint_run) is built."""
import json

import pytest

import depaint

needs_trainer = pytest.mark.skipif(not depaint._core.HAVE_TRAINER, reason="no library trainer in this build")


def test_train_is_reserved():
    if depaint._core.HAVE_TRAINER:
        pytest.skip("the trainer is built")
    with pytest.raises(NotImplementedError, match="trainer"):
        depaint.train(iterations=1)


@needs_trainer
def test_train_writes_the_run_and_calls_back(tmp_path):
    rows = []
    result = depaint.train(out=tmp_path / "run", callback=rows.append, iterations=3, batch=2)
    assert result["status"] == "completed" and result["iterations_done"] == 3
    assert [r["iteration"] for r in rows][-1] == 3 and "objective_return" in rows[0]
    assert json.loads(result["summary_json"])
    team = depaint.load_policy(result["policy_path"])
    assert team.num_agents == 3


@needs_trainer
def test_callback_false_stops_and_exceptions_propagate(tmp_path):
    result = depaint.train(out=tmp_path / "a", callback=lambda row: row["iteration"] < 2, iterations=50, batch=2)
    assert result["status"] == "stopped" and result["iterations_done"] < 50

    def boom(row):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        depaint.train(out=tmp_path / "b", callback=boom, iterations=5, batch=2)
    with pytest.raises(depaint.ConfigError, match="iterations"):
        depaint.train(out=tmp_path / "c", iterations=0)
