"""depaint.train: the library trainer from Python (docs/python.md, "Training")."""
import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import depaint
from conftest import run_cli

needs_trainer = pytest.mark.skipif(not depaint._core.HAVE_TRAINER, reason="no library trainer in this build")


def read_metrics(path):
    """metrics.csv as (header, rows), wall_seconds dropped (the only column that may differ)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    keep = [k for k, name in enumerate(header) if name != "wall_seconds"]
    return [header[k] for k in keep], [[r[k] for k in keep] for r in rows[1:]]


def policy_params(path):
    """policy.bin's parameters (the bytes after the two header lines)."""
    with open(path, "rb") as f:
        data = f.read()
    first = data.index(b"\n")
    return data[data.index(b"\n", first + 1) + 1:]


def test_train_is_reserved():
    if depaint._core.HAVE_TRAINER:
        pytest.skip("the trainer is built")
    with pytest.raises(NotImplementedError, match="trainer"):
        depaint.train(iterations=1)


@needs_trainer
def test_train_writes_the_run_and_calls_back(tmp_path):
    rows = []
    result = depaint.train(out=tmp_path / "run", callback=rows.append, iterations=3, batch=2, plot=False)
    assert result["status"] == "completed" and result["iterations_done"] == 3
    assert [r["iteration"] for r in rows] == [0, 1, 2, 3]
    header, csv_rows = read_metrics(result["metrics_path"])
    # The callback gets every metrics.csv column, with the values written there.
    assert set(rows[0]) == set(header) | {"wall_seconds"}
    for row, written in zip(rows, csv_rows):
        assert [float(row[name]) for name in header] == pytest.approx([float(v) for v in written], rel=1e-9)
    assert result["summary"]["iterations"] == 3 and "evaluation" in result["summary"]
    assert depaint.load_policy(result["policy_path"]).num_agents == 3


@needs_trainer
def test_python_and_cli_runs_are_the_same_bit_for_bit(tmp_path):
    sets = {"iterations": 4, "batch": 3, "seed": 5, "agents": 2, "topology": "dense"}
    run_cli("train", "--out", tmp_path / "cli", *[a for k, v in sets.items() for a in ("--set", f"{k}={v}")])
    result = depaint.train(out=tmp_path / "py", plot=False, **sets)
    assert read_metrics(tmp_path / "cli" / "metrics.csv") == read_metrics(result["metrics_path"])
    assert policy_params(tmp_path / "cli" / "policy.bin") == policy_params(result["policy_path"])
    # The last line names the build that wrote it (the binary and the module may be built apart).
    def config_of(run):
        return [l for l in (tmp_path / run / "config.toml").read_text().splitlines() if not l.startswith("# written by")]
    assert config_of("cli") == config_of("py")
    cli_summary = json.loads((tmp_path / "cli" / "summary.json").read_text())
    for s in (cli_summary, result["summary"]):
        s.pop("wall_seconds")
        s.pop("depaint")  # the build, as above
    assert cli_summary == result["summary"]


@needs_trainer
def test_callback_false_stops_and_exceptions_propagate(tmp_path):
    result = depaint.train(out=tmp_path / "a", callback=lambda row: row["iteration"] < 2, iterations=50, batch=2)
    assert result["status"] == "stopped" and result["iterations_done"] == 2
    assert result["summary"] is None
    assert len(read_metrics(result["metrics_path"])[1]) == 3  # iterations 0, 1, 2 kept
    assert depaint.load_policy(result["policy_path"]).num_agents == 3

    def boom(row):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        depaint.train(out=tmp_path / "b", callback=boom, iterations=5, batch=2)
    with pytest.raises(TypeError, match="callback"):
        depaint.train(out=tmp_path / "b2", callback=lambda row: "yes", iterations=5, batch=2)
    with pytest.raises(depaint.ConfigError, match="iterations"):
        depaint.train(out=tmp_path / "c", iterations=0)


@needs_trainer
def test_existing_run_is_refused_unless_force_or_resume(tmp_path):
    out = tmp_path / "run"
    depaint.train(out=out, iterations=4, batch=2, checkpoint_every=2, plot=False)
    before = (out / "metrics.csv").read_text()
    with pytest.raises(depaint.ConfigError, match="already holds a run"):
        depaint.train(out=out, iterations=4, batch=2)
    assert (out / "metrics.csv").read_text() == before
    # resume: the run's own config, extended.
    with pytest.raises(depaint.ConfigError, match="finished"):
        depaint.train(out=out, resume=True)
    with pytest.raises(depaint.ConfigError, match="batch"):
        depaint.train(out=out, resume=True, iterations=6, batch=3)
    resumed = depaint.train(out=out, resume=True, iterations=6, plot=False)
    assert resumed["status"] == "completed" and resumed["iterations_done"] == 6
    straight = depaint.train(out=tmp_path / "straight", iterations=6, batch=2, checkpoint_every=2, plot=False)
    assert read_metrics(resumed["metrics_path"]) == read_metrics(straight["metrics_path"])
    assert policy_params(resumed["policy_path"]) == policy_params(straight["policy_path"])
    # force: replaced.
    forced = depaint.train(out=out, force=True, iterations=2, batch=2, plot=False)
    assert forced["iterations_done"] == 2 and len(read_metrics(out / "metrics.csv")[1]) == 3


CHILD = textwrap.dedent("""
    import json, sys, depaint
    out, mode = sys.argv[1], sys.argv[2]
    sys.path.insert(0, sys.argv[3])
    from test_custom_env import LineEnv
    def tell(row):
        if row["iteration"] == 3:
            print("ready", flush=True)
    try:
        depaint.train(out=out, callback=tell, iterations=1000000, batch=2, plot=False,
                      env=LineEnv if mode == "env" else None)
    except depaint.TrainingInterrupted as e:
        if mode == "raise":
            raise
        print(json.dumps(e.result), flush=True)
        sys.exit(0)
    print("finished?", flush=True)
""")


def interrupted_child(tmp_path, mode):
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    out = tmp_path / f"run_{mode}"
    proc = subprocess.Popen([sys.executable, str(script), str(out), mode, os.path.dirname(__file__)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    return proc.returncode, stdout, stderr, out


@needs_trainer
@pytest.mark.parametrize("mode", ["catch", "env"])
def test_ctrl_c_keeps_the_run(tmp_path, mode):
    """SIGINT to a process in depaint.train (on a built-in task, and on a Python
    environment, whose code must not see the KeyboardInterrupt mid-step)."""
    code, stdout, stderr, out = interrupted_child(tmp_path, mode)
    assert code == 0, stderr
    result = json.loads(stdout.strip().splitlines()[-1])
    assert result["status"] == "stopped" and result["message"] == "interrupted"
    done = result["iterations_done"]
    assert 3 <= done < 1000000
    assert len(read_metrics(out / "metrics.csv")[1]) == done + 1
    assert depaint.load_policy(out / "policy.bin").num_agents == (2 if mode == "env" else 3)


@needs_trainer
def test_uncaught_ctrl_c_raises_keyboard_interrupt(tmp_path):
    # Uncaught, it is an ordinary KeyboardInterrupt (Python's exit for Ctrl-C).
    code, stdout, stderr, out = interrupted_child(tmp_path, "raise")
    assert "TrainingInterrupted" in stderr, stderr
    assert code != 0 and (out / "policy.bin").exists()
