"""What a new user meets: the documented commands from a fresh install (progress bars, the
console script, flags, errors, printed tables)."""

from __future__ import annotations

from agents.ppo.monitor import LRSchedule, TrainingMonitor


class _Bar:
    n = 0

    def __init__(self):
        self.postfix = None

    def set_postfix_str(self, s, refresh=False):
        self.postfix = s

    def update(self, n):
        self.n += n


def _monitor_step(row):
    mon = TrainingMonitor(evaluate=lambda: dict(row), schedule=LRSchedule(1e-3, 0, 10_000), stop_at=10_000,
                          eval_freq=100, progress=True)
    cb = mon.callback()
    cb.bar = _Bar()
    cb.locals = {"infos": [{"env_steps": 150}]}
    assert cb._on_step()
    return cb.bar.postfix


def test_progress_bar_shows_a_generalist_validation_row():
    # the generalist's validation rows have no cadence error: the bar printed a KeyError before
    row = {"status": "ok", "steps": 40, "return": 1.0, "window_reward": 0.5, "n_window": 0, "success_rate": 0.75,
           "met": 3, "falls": 1, "time_median_s": 12.0, "time_p90_s": 20.0, "stride_error_m": 0.00123,
           "meets_target": False}
    assert _monitor_step(row) == "met 75%, falls 1, median |stride error| 1.23 mm"


def test_progress_bar_shows_a_single_runner_row():
    row = {"status": "ok", "steps": 40, "return": 1.0, "window_reward": 0.5, "stride_error_m": -0.002,
           "cadence_error_hz": 0.01}
    assert _monitor_step(row) == "stride -2.00 mm, cadence +0.0100/s"


def test_device_cuda_on_a_cpu_only_torch_is_one_line_error(capsys):
    import pytest
    import torch

    from agents import train

    if torch.cuda.is_available():
        pytest.skip("this PyTorch has CUDA")
    with pytest.raises(SystemExit) as e:
        train.parse_args(["--participant", "P3", "--device", "cuda"])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1
    assert err.startswith("train.py: error: --device cuda: this PyTorch") and "use --device cpu" in err
    with pytest.raises(SystemExit):
        train.parse_args(["--participant", "P3", "--device", "tpu"])
    assert "--device must be" in capsys.readouterr().err


def test_python_m_agents_train_runs_the_command():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "agents.train", "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "--participant" in r.stdout
