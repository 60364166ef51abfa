"""Ctrl-C during `fairl.train`, and its progress output."""

import _thread
import signal
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import fairl

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "configs" / "objectworld.toml"
FAIRL = ROOT / "target" / "release" / "fairl"
# About 10 ms an epoch (48 steps of 64 pairs, whatever the default batch): the run takes seconds,
# so a Ctrl-C after a fraction of one stops it.
LONG = {"train.epochs": 300, "train.batch_size": 64, "train.early_stopping.folds": 0,
        "train.ensemble": 1}


def world():
    return fairl.generate("objectworld", grid=16, objects=15, trajectories=64, length=48, seed=4)


def test_ctrl_c_stops_at_an_epoch_boundary_and_the_run_resumes(tmp_path):
    ds = world()
    # A process started in the background of a non-interactive shell (`cmd &` in a script)
    # inherits SIGINT ignored, and then `interrupt_main` does nothing: give the test Python's own
    # Ctrl-C handler whatever the parent did.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.4, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt, match="fairl resume"):
            fairl.train(data=ds, config=CONFIG, set=LONG, out=tmp_path / "run")
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    run_dir = tmp_path / "run"
    assert not (run_dir / "summary.json").exists()
    checkpoints = sorted((run_dir / "checkpoints").iterdir())
    assert checkpoints, "an interrupted run keeps a checkpoint of its last epoch"
    stopped_at = int(checkpoints[-1].name.split("-")[1])
    assert 0 < stopped_at < LONG["train.epochs"]
    lines = (run_dir / "metrics.csv").read_text().splitlines()
    assert len(lines) == 1 + stopped_at
    resumed = subprocess.run([FAIRL, "resume", run_dir, "--quiet"], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    # The same reward as a run that was never interrupted.
    whole = fairl.train(data=ds, config=CONFIG, set=LONG)
    np.testing.assert_array_equal(fairl.Run.load(run_dir).reward, whole.reward)


def test_progress_prints_the_command_lines_epochs(capfd):
    small = fairl.generate("objectworld", grid=6, objects=5, trajectories=8, length=5, seed=1)
    fairl.train(data=small, config=CONFIG, set={"train.epochs": 3, "train.early_stopping.folds": 0},
                progress=True)
    out = capfd.readouterr().out
    assert "epoch    3" in out, out
    fairl.train(data=small, config=CONFIG, set={"train.epochs": 3, "train.early_stopping.folds": 0})
    assert "epoch" not in capfd.readouterr().out
