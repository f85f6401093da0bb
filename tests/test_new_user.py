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


# --------------------------------------------------------------------------- one command-line home
def test_sliprun_help_lists_every_command(capsys):
    from agents import cli

    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("simulate", "reproduce", "identify", "calibrate", "grid", "base-gains", "train", "tune"):
        assert f"\n  {name} " in out
    assert set(cli.COMMANDS) == {"simulate", "reproduce", "identify", "calibrate", "grid", "base-gains", "train",
                                 "tune"}
    assert cli.main([]) == 2 and "usage: sliprun" in capsys.readouterr().err
    assert cli.main(["fly"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sliprun: error: unknown command 'fly'") and len(err.splitlines()) == 1


def _help(argv, monkeypatch, capsys):
    from agents import cli

    monkeypatch.setenv("COLUMNS", "100")
    assert cli.main([*argv, "--help"]) == 0
    return capsys.readouterr().out


import pytest  # noqa: E402


@pytest.mark.parametrize("command", ["simulate", "reproduce", "identify", "calibrate", "grid", "base-gains", "train",
                                     "tune", "train --population"])
def test_every_command_help_fits_100_columns_and_names_sliprun(command, monkeypatch, capsys):
    out = _help(command.split(), monkeypatch, capsys)
    assert out.startswith(f"usage: sliprun {command} ")
    too_long = [line for line in out.splitlines() if len(line) > 100]
    assert not too_long, too_long


def test_python_m_forms_keep_their_own_names(monkeypatch, capsys):
    from agents import tune
    from slip_env import cli

    monkeypatch.setenv("COLUMNS", "100")
    assert cli.main(["simulate", "--help"]) == 0
    assert capsys.readouterr().out.startswith("usage: python -m slip_env simulate ")
    with pytest.raises(SystemExit):
        tune.main(["--help"])
    assert capsys.readouterr().out.startswith("usage: python -m agents.tune ")


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--participant", "P1", "--weight", "1,1,1"], "unrecognized arguments: --weight"),
    (["train", "--participant", "P3", "--timestep", "1000"], "unrecognized arguments: --timestep"),
    (["tune", "--part", "P3"], "the following arguments are required: --participant"),
])
def test_abbreviated_flags_are_refused(argv, words, capsys):
    from agents import cli

    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err


def test_sliprun_errors_say_sliprun(capsys):
    from agents import cli

    assert cli.main(["train", "--participant", "P3", "--seed", "-3"]) == 2
    assert capsys.readouterr().err.startswith("sliprun train: error: ")
    assert cli.main(["grid", "--participant", "P3", "--w-step", "0"]) == 2
    assert capsys.readouterr().err.startswith("sliprun grid: error: ")
    for argv in (["simulate", "--participant", "P9"], ["tune", "--participant", "P9"], ["identify"],
                 ["calibrate", "--bogus"], ["reproduce", "--bogus"]):
        assert cli.main(argv) == 2
        assert capsys.readouterr().err.startswith(f"sliprun {argv[0]}: error: "), argv


def test_a_closed_pipe_ends_the_output_quietly():
    import subprocess
    import sys

    from slip_env.cli.common import EXIT_CLOSED_PIPE

    p = subprocess.Popen([sys.executable, "-m", "slip_env", "reproduce", "--duration", "5"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    first = p.stdout.readline()
    p.stdout.close()  # (as `| head -1` does)
    rc = p.wait(timeout=120)
    err = p.stderr.read().decode()
    p.stderr.close()
    from slip_env.model.jit import COMPILING_MESSAGE

    err = err.replace(COMPILING_MESSAGE + "\n", "")  # (a cold numba cache says so first)
    assert first.startswith(b"Table 5") and err == "" and rc == EXIT_CLOSED_PIPE


def test_the_packaged_hyperparameters_serve_rl_zoo_as_a_module():
    import importlib

    import yaml

    from agents.hyperparams import PPO_YAML
    from agents.ppo.hyperparams import YAML_PATH

    zoo = importlib.import_module("agents.hyperparams.zoo")  # (what --conf-file agents.hyperparams.zoo imports)
    assert zoo.hyperparams == yaml.safe_load(PPO_YAML.read_text()) and "SlipRun-v1" in zoo.hyperparams
    assert YAML_PATH == PPO_YAML and PPO_YAML.parent.name == "hyperparams"


# --------------------------------------------------------------------------- printed tables
def test_reproduce_four_tactics_flags_fallen_runs_and_keeps_columns_apart(capsys):
    from slip_env import cli
    from slip_env.analysis.reproduce import FELL_MARK

    assert cli.main(["reproduce", "--tactics", "4"]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = next(line for line in lines if line.startswith("P  metric"))
    assert " paper sim 4 tactics/sim " in head
    statuses = [line.split()[1:] for line in lines if line.split()[:1] == ["status"]]
    assert len(statuses) == 4 and all(len(s) == 2 for s in statuses), statuses  # never glued
    blocks = [i for i, line in enumerate(lines) if line[:2] in ("P1", "P2", "P3", "P4")]
    for (three, four), i in zip(statuses, blocks):
        stride = lines[i].split()
        if four != "ok":
            assert stride[4].endswith(FELL_MARK) and "%" not in lines[i], lines[i]
        else:
            assert not stride[4].endswith(FELL_MARK) and "%" in lines[i]
    fell = any(s[1] != "ok" for s in statuses)
    assert any(line.startswith(f"{FELL_MARK} the run fell") for line in lines) == fell


def _file_runner(tmp_path):
    import dataclasses

    from slip_env.model.participants import PARTICIPANTS, GaitStats, load_participant, save_participant

    p3 = PARTICIPANTS["P3"]
    e = p3.experiment.as_dict()
    runner = dataclasses.replace(p3.replace(k=p3.k_n_per_m * 1.01), name="runner",
                                 experiment=GaitStats(**{**e, "stride_m": 0.808776591798847}))
    path = tmp_path / "runner.toml"
    save_participant(runner, path)
    return load_participant(path)


def test_a_file_runner_targets_are_labelled_as_its_own_and_rounded(tmp_path):
    from agents.compare import format_table, target_dict
    from agents.train import paper_table4_note
    from slip_env.model.participants import PARTICIPANTS

    runner = _file_runner(tmp_path)
    t = target_dict(runner)
    assert t["source"] == "runner's [experiment] table, mean and SD"
    assert target_dict(PARTICIPANTS["P3"])["source"] == "Table 5 (Exp), mean and SD"
    first = format_table({"participant": "runner", "target": t, "rows": []}).splitlines()[0]
    assert "target stride 0.8088 m," in first and "0.808776" not in first and "Table 5" not in first
    assert "paper's full grid" not in paper_table4_note(runner) and "participant file" in paper_table4_note(runner)
    assert "paper's full grid" in paper_table4_note(PARTICIPANTS["P3"])


def test_the_identify_header_does_not_contradict_the_stored_height(tmp_path):
    from slip_env.cli.identify import cli_identify as identify_main
    from slip_env.identify.synthetic import synthetic_trial, write_trial_csv
    from slip_env.model.participants import get_participant

    cols, _ = synthetic_trial("P1", duration_s=6.0)
    write_trial_csv(cols, tmp_path / "p1.csv")
    assert identify_main(["--csv", str(tmp_path / "p1.csv"), "--out", str(tmp_path / "runner.toml")]) == 0
    text = (tmp_path / "runner.toml").read_text()
    header = [line for line in text.splitlines() if line.startswith("# height_m")]
    assert len(header) == 1 and "not measured (unused" not in header[0], header
    assert "nearest participant's (Table 1)" in header[0]
    assert get_participant(str(tmp_path / "runner.toml")).height_m == get_participant("P1").height_m


@pytest.mark.parametrize("text, words", [
    ('base = "P3"\nk = -5\n', "k_n_per_m must be finite and in (0, 1e+06], got -5"),
    ('base = "P3"\nk = "abc"\n', "k_n_per_m must be a number"),
    ('base = "P3"\nkk = 3\n', "unknown participant parameter 'kk'"),
    ('k = 3\n', "a participant without 'base' needs a 'name'"),
])
def test_a_bad_value_in_a_participant_file_names_the_file(tmp_path, text, words, capsys):
    from agents import cli

    path = tmp_path / "runner.toml"
    path.write_text(text)
    assert cli.main(["tune", "--participant", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"participant file {str(path)!r}: " in err and words in err, err
    assert err.count(str(path)) == 1


def test_evaluate_policy_uses_the_env_the_policy_acts_on_and_has_a_short_repr():
    from agents.baseline import TacticsPolicy
    from agents.evaluate import evaluate_policy
    from agents.generalist import GeneralistPolicy

    gen = GeneralistPolicy()
    assert evaluate_policy(gen, "P3", duration_s=10.0) == evaluate_policy(gen, "P3", duration_s=10.0,
                                                                          env_id="SlipRun-v1")
    ev = evaluate_policy(TacticsPolicy.table4("P3"), "P3", duration_s=10.0)
    assert ev == evaluate_policy(TacticsPolicy.table4("P3"), "P3", duration_s=10.0, env_id="SlipRun-v0")
    assert len(repr(ev)) < 400 and repr(ev).startswith("Evaluation(participant='P3'")

    class Bare:  # predict only, like a Stable-Baselines3 model
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            raise AssertionError("not reached")

    with pytest.raises(ValueError, match="pass env_id="):
        evaluate_policy(Bare(), "P3")
    with pytest.raises(ValueError, match="env_id must be"):
        evaluate_policy(Bare(), "P3", env_id="SlipRun-v9")


# --------------------------------------------------------------------------- first-run compilation
def _python_stderr(env_extra, code):
    import os
    import subprocess
    import sys

    env = {**os.environ, **env_extra}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    return r.stderr


def test_first_run_compilation_is_announced_in_one_line_and_only_then(tmp_path):
    """Importing the simulator says nothing; the first call of an entry point numba will compile
    says so in one line, once per process; an entry point whose machine code is cached says
    nothing (a single run used to say it compiled at every start, since the check looked at the
    batch's entry points only)."""
    from slip_env import simulate
    from slip_env.model.jit import COMPILING_MESSAGE

    cold = {"NUMBA_CACHE_DIR": str(tmp_path)}  # an empty cache
    assert _python_stderr(cold, "import slip_env.model.kernel") == ""
    both = "import slip_env.model.kernel as K; K.COMPILE_NOTICE.before(K.run_until); K.COMPILE_NOTICE.before(K.run_batch)"
    assert _python_stderr(cold, both) == COMPILING_MESSAGE + "\n"
    simulate("P1", duration_s=1.0)  # (run_until compiled or loaded, and cached, in this process)
    assert _python_stderr({}, "import slip_env.model.kernel as K; K.COMPILE_NOTICE.before(K.run_until)") == ""


def test_a_refused_input_is_one_line_on_a_cold_cache(tmp_path):
    """On a fresh install the compile notice came before every error line (two lines)."""
    import os
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "slip_env", "simulate", "--duration", "-1"], capture_output=True,
                       text=True, timeout=120, env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "duration_s" in r.stderr, r.stderr
    from slip_env.model.jit import COMPILING_MESSAGE

    lib = subprocess.run([sys.executable, "-c", "import slip_env; slip_env.simulate('P1', duration_s=-1)"],
                         capture_output=True, text=True, timeout=120, env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})
    assert "duration_s must be" in lib.stderr and COMPILING_MESSAGE not in lib.stderr, lib.stderr  # (checked first)


def test_comparison_zoom_panel_shows_every_marker_it_lists():
    from agents.compare import figure_comparison, target_dict
    from slip_env.model.participants import PARTICIPANTS

    t = target_dict(PARTICIPANTS["P3"])

    def row(method, stride, cadence):
        return {"method": method, "stride_m": stride, "cadence_hz": cadence}

    same = (t["stride_m"] + 0.0005, t["cadence_hz"] - 0.002)
    rows = [row("base", t["stride_m"] - 0.05, t["cadence_hz"] + 0.2), row("online", *same), row("ppo_step", *same)]
    fig = figure_comparison({"participant": "P3", "target": t, "rows": rows})
    zoom = fig.axes[1]
    labels = [text.get_text() for text in zoom.get_legend().get_texts()]
    assert "online" in labels and "ppo_step" in labels and "base" not in labels
    assert any("outside this view: base" in text.get_text() for text in zoom.texts)
    drawn = [(line.get_label(), line.get_markersize()) for line in zoom.get_lines() if line.get_label() in
             ("online", "ppo_step")]
    assert [d[0] for d in drawn] == ["online", "ppo_step"] and drawn[0][1] > drawn[1][1]  # the one below is bigger
    assert "base" in fig.axes[0].get_legend_handles_labels()[1]  # the whole-grid panel shows it


# --------------------------------------------------------------------------- the env spec
def test_spec_max_episode_steps_bounds_every_allowed_run_and_never_cuts_one():
    import gymnasium as gym
    import numpy as np

    from slip_env.env.registration import MAX_EPISODE_STEPS, step_bound
    from slip_env.simulate import DURATION_RANGE

    assert MAX_EPISODE_STEPS == step_bound(DURATION_RANGE[1])
    for env_id in ("SlipRun-v0", "SlipRun-v1"):
        assert gym.spec(env_id).max_episode_steps == MAX_EPISODE_STEPS and gym.spec(env_id).reward_threshold is None
    env = gym.make("SlipRun-v1", participant="P3", duration_s=20.0)
    env.reset(seed=0)
    n, done = 0, False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(4, dtype=np.float32))
        n, done = n + 1, term or trunc
    assert trunc and not term and 40 < n < step_bound(20.0)  # the env's own end (20 s), not the time limit


def test_render_mode_human_shows_frames_in_a_pygame_window(monkeypatch):
    import gymnasium as gym
    import numpy as np

    pygame = pytest.importorskip("pygame", reason="the human extra (pygame) is not installed")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    shown = []
    from slip_env.env import render

    real_show = render.HumanWindow.show
    monkeypatch.setattr(render.HumanWindow, "show", lambda self, frame: (shown.append(frame.shape),
                                                                          real_show(self, frame)))
    env = gym.make("SlipRun-v1", participant="P3", render_mode="human")
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(4, dtype=np.float32))
    assert shown == [render.FRAME_SHAPE] * 4 and pygame.display.get_surface() is not None
    env.close()
    assert pygame.display.get_init() is False


def test_render_mode_human_without_pygame_is_one_line(monkeypatch):
    import sys

    from slip_env.env import SlipRunV1Env

    monkeypatch.setitem(sys.modules, "pygame", None)  # (import pygame raises ImportError)
    with pytest.raises(ValueError, match=r'needs pygame: pip install "sliprun\[human\]"'):
        SlipRunV1Env("P3", render_mode="human")


def test_make_vec_takes_the_spec_bound_and_refuses_a_step_limit_it_would_ignore():
    import gymnasium as gym

    vec = gym.make_vec("SlipRun-v1", num_envs=2, vectorization_mode="vector_entry_point")  # (spec's bound passed)
    assert vec.num_envs == 2
    with pytest.raises(ValueError, match=r"max_episode_steps must be None or an integer >= 737"):
        gym.make_vec("SlipRun-v1", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=100)


def test_agents_has_the_package_version():
    import importlib.metadata

    import agents
    import slip_env

    assert agents.__version__ == slip_env.__version__ == importlib.metadata.version("sliprun")
