"""recipes/reproduce.py and recipes/tune_fusion.py take hydra overrides as the stage recipes do: their own section,
``backend``, and every other override applied to each run they load."""

from pathlib import Path

import pytest
import recipe_runs

from torchrl_fusion.pipeline.config import run_overrides

REPO = Path(__file__).resolve().parents[1]
REPRODUCE = str(REPO / "recipes" / "reproduce.py")


@pytest.fixture
def in_repo(monkeypatch):
    monkeypatch.chdir(REPO)  # the recipe moves to the repository root; the test's directory comes back afterwards


def test_overrides_for_the_runs_leave_out_the_drivers_own_sections():
    given = ["reproduce.only=[grid]", "evaluate.seeds=2", "backend.name=ray", "tune.seed=3", "env=pong", "~run.logger"]
    assert run_overrides(given) == ["evaluate.seeds=2", "env=pong", "~run.logger"]


def test_reproduce_refuses_in_one_line(monkeypatch, capsys, in_repo):
    refused = recipe_runs.refused
    assert "did you mean reproduce.only" in refused(monkeypatch, capsys, REPRODUCE, "reproduce.onl=[grid]")
    assert "did you mean evaluate.seeds" in refused(monkeypatch, capsys, REPRODUCE, "evaluate.sedes=2")
    assert "backend.name = 'nope' is not a backend" in refused(monkeypatch, capsys, REPRODUCE, "backend.name=nope")
    assert "reproduce.only names no table" in refused(monkeypatch, capsys, REPRODUCE, "reproduce.only=[]")
    unknown = refused(monkeypatch, capsys, REPRODUCE, "reproduce.only=[nosuchtable]", "reproduce.evaluate=false")
    assert "nosuchtable" in unknown


def test_reproduce_hands_its_settings_and_the_runs_overrides_to_the_driver(monkeypatch, capsys, in_repo):
    import torchrl_fusion.reproduction as reproduction
    from torchrl_fusion.backends import LocalBackend

    calls = []
    monkeypatch.setattr(reproduction, "reproduce", lambda *args, **kwargs: calls.append((args, kwargs)))
    recipe_runs.run_recipe(
        monkeypatch,
        REPRODUCE,
        "reproduce.only=[grid_table2,pong_table5/preference]",
        "reproduce.train=true",
        "evaluate.seeds=2",
        "env.num_workers=1",
    )
    ((args, kwargs),) = calls
    assert args == (["grid_table2", "pong_table5/preference"],)
    assert kwargs["train"] and kwargs["evaluate_runs"]
    assert kwargs["overrides"] == ["evaluate.seeds=2", "env.num_workers=1"]
    assert isinstance(kwargs["backend"], LocalBackend)
    assert "reproduce:" in capsys.readouterr().out


def test_ctrl_c_stops_reproduce_with_130_and_says_how_to_resume(monkeypatch, capsys, in_repo):
    import torchrl_fusion.reproduction as reproduction

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduction, "reproduce", interrupted)
    with pytest.raises(SystemExit) as exit_:
        recipe_runs.run_recipe(monkeypatch, REPRODUCE, "reproduce.only=[grid_table2]")
    assert exit_.value.code == 130
    err = capsys.readouterr().err
    assert "Run the same command again to resume" in err and "Traceback" not in err


def test_a_reproduction_composes_each_run_config_once_and_hands_out_copies(monkeypatch):
    from torchrl_fusion.reproduction import manifest

    calls = []
    real = manifest.load_config
    monkeypatch.setattr(manifest, "load_config", lambda *args: calls.append(args) or real(*args))
    results, spec = REPO / "results", {"name": "preference"}
    with manifest.configs_loaded_once():
        first, _ = manifest.run_config(results, "grid_table2", spec)
        first["fusion"]["t_max"] = -1.0  # a caller's change stays in its copy
        second, _ = manifest.run_config(results, "grid_table2", spec)
        other, _ = manifest.run_config(results, "grid_table2", spec, ["evaluate.seeds=2"])
    assert len(calls) == 2 and second["fusion"]["t_max"] == 0.5 and other["evaluate"]["seeds"] == 2
    manifest.run_config(results, "grid_table2", spec)  # outside a reproduction: composed afresh
    assert len(calls) == 3
