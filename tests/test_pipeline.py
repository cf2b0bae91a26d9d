"""End-to-end runs of the recipes' stages at tiny scale, the zero-shot property and reproducibility."""

import json
from pathlib import Path

import pytest
import torch

from torchrl_fusion.envs import GridNavigationEnv, PongEnv
from torchrl_fusion.modules import FusionOperator
from torchrl_fusion.objectives import RUDDERLoss
from torchrl_fusion.pipeline import (
    build_actor,
    evaluate,
    load_config,
    run_pipeline,
    train_intent,
    train_morl,
    train_task,
)
from torchrl_fusion.pipeline.calibration import resolve_fusion_settings
from torchrl_fusion.pipeline.config import apply_overrides
from torchrl_fusion.pipeline.fusion_settings import FusionSettings, FusionTransforms
from torchrl_fusion.pipeline.intent import load_intent_model, load_vae
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.task import load_task_actor
from torchrl_fusion.testing import QUICKSTART_TINY

# Under pytest-xdist the tests that read the module-scoped grid run stay on one worker, which trains it once.
uses_grid_run = pytest.mark.xdist_group("pipeline_grid_run")

TINY_GRID = list(QUICKSTART_TINY)


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("grid")
    config = load_config("quickstart", [f"run.dir={run_dir}", *TINY_GRID])
    summary = run_pipeline(config, log=lambda *_: None)
    return config, summary


@uses_grid_run
def test_grid_pipeline_end_to_end(grid_run):
    config, summary = grid_run
    out = config["run"]["dir"]
    for name in [
        "evaluation/results.csv",
        "evaluation/results.json",
        "evaluation/results.md",
        "evaluation/metrics.png",
        "evaluation/temperature_trace.png",
        "intent_loss.png",
        "checkpoints/task.pt",
        "checkpoints/intent.pt",
        "checkpoints/morl.pt",
        "config_task.yaml",
        "config_evaluate.yaml",  # written with the results
        "logs/task",
    ]:
        assert Path(out, name).exists(), name
    table = summary["table"].splitlines()
    assert [row.split("|")[1].strip() for row in table[2:]] == config["evaluate"]["methods"]
    results = json.loads(Path(out, "evaluation/results.json").read_text())
    assert set(results["results"]["dynamic"]) == {"desired_visits", "undesired_visits", "score", "desired_reached"}
    assert results["spreads"]["task_q_spread"] >= 0
    # The torchrl logger receives the resolved settings with their sources, and every method's mean metrics.
    logged = Path(out, "logs", "evaluate")
    hparams = (logged / "texts" / "hparams0.txt").read_text()
    assert f"fusion.t_max: {results['fusion']['t_max']}" in hparams and "fusion.t_max.source: calibrated" in hparams
    score = (logged / "scalars" / "dynamic" / "score.csv").read_text()
    assert score.strip().endswith(str(results["results"]["dynamic"]["score"]["mean"]))


@uses_grid_run
def test_an_evaluation_of_dqn_alone_beside_an_intent_model_runs(grid_run, tmp_path):
    """DQN alone reads no fusion setting: the plan leaves them unresolved, and the unit resolves what the actor it
    builds needs (the intent model beside DQN only tracks g)."""
    config, _ = grid_run
    child = apply_overrides(
        config, [f"run.dir={tmp_path / 'dqn'}", f"run.inherit=[{config['run']['dir']}]", "evaluate.methods=[dqn]"]
    )
    assert set(evaluate(child)["results"]) == {"dqn"}


@uses_grid_run
def test_evaluate_is_reproducible(grid_run):
    config, _ = grid_run
    first = evaluate(config)["results"]
    second = evaluate(config)["results"]
    assert first == second


class CountingSteps:
    """Counts environment steps by wrapping the envs' ``_step`` methods."""

    def __init__(self, monkeypatch):
        self.count = 0
        for cls in (GridNavigationEnv, PongEnv):
            original = cls._step

            def counted(env, tensordict, _original=original):
                self.count += int(env.batch_size.numel())
                return _original(env, tensordict)

            monkeypatch.setattr(cls, "_step", counted)


@pytest.mark.slow
def test_zero_shot_only_task_training_and_evaluation_step_an_env(tmp_path, monkeypatch):
    counter = CountingSteps(monkeypatch)
    config = load_config("quickstart", [f"run.dir={tmp_path}", *TINY_GRID])
    train_task(config)
    assert counter.count > 0
    counter.count = 0
    train_intent(config)
    train_morl(config)
    task_actor, intent = load_task_actor(config), load_intent_model(config)
    build_actor(resolve_fusion_settings(config), "dynamic", task_actor, intent)
    assert counter.count == 0, "intent training, MORL or building the fused actor stepped an environment"
    evaluate(config)
    assert counter.count > 0


class ScaledRUDDERLoss(RUDDERLoss):
    """A user's loss module, named in the config by import path."""

    calls = 0

    def forward(self, tensordict):
        ScaledRUDDERLoss.calls += 1
        return super().forward(tensordict)


class HalfGeometric(FusionOperator):
    """A user's fusion operator, named in the config by import path."""

    calls = 0

    def fuse(self, task_log_prob, intent_log_prob):
        HalfGeometric.calls += 1
        return 0.5 * (task_log_prob + intent_log_prob)


@uses_grid_run
def test_loss_and_fusion_operator_come_from_the_config(grid_run, tmp_path, capsys):
    config, _ = grid_run
    # Its own run dir (task policy and trajectories inherited), so the shared run's intent model stays as trained.
    config = apply_overrides(
        config,
        [
            f"intent.loss._target_={__name__}.ScaledRUDDERLoss",
            f"fusion.operator={{_target_: {__name__}.HalfGeometric}}",
            "intent.updates=3",
            "evaluate.methods=[dynamic]",
            "evaluate.seeds=1",
            f"run.dir={tmp_path}",
            f"run.inherit=[{config['run']['dir']}]",
        ],
    )
    train_intent(config)
    assert ScaledRUDDERLoss.calls == 3
    evaluate(config)
    assert HalfGeometric.calls > 0
    # The predicted front replays registered operators only: a user's one is calibrated by the rules, said so.
    assert "the calibration rules' own setting is used" in capsys.readouterr().out


class OwnLoss(torch.nn.Module):
    """A user's loss taking only the model: RUDDERLoss's own arguments (delta, weights) must not be passed to it."""

    def __init__(self, model):
        super().__init__()
        self.inner = RUDDERLoss(model, delta=2)

    def forward(self, tensordict):
        return self.inner(tensordict)


@uses_grid_run
def test_a_users_loss_gets_only_its_own_arguments(grid_run, tmp_path):
    # Before: intent.loss.target=mypkg.MyLoss passed RUDDERLoss's delta & co → TypeError: unexpected keyword 'delta'.
    config, _ = grid_run
    config = apply_overrides(
        config,
        [
            f"intent.loss._target_={__name__}.OwnLoss",
            "intent.updates=2",
            f"run.dir={tmp_path}",
            f"run.inherit=[{config['run']['dir']}]",
        ],
    )
    assert train_intent(config)["labelled_episodes"] > 0


def _assert_a_complete_run(run_dir, config, summary, bounds):
    """Every stage left its product, every method was evaluated on every seed, and every metric lies in its range."""
    import math

    from torchrl_fusion.data import TrajectoryStorage

    storage = TrajectoryStorage.load(Path(run_dir) / "trajectories", writable=False)
    assert len(storage) > 0 and summary["train_task"]["stored_episodes"] == len(storage)
    assert summary["train_intent"]["labelled_episodes"] > 0 and math.isfinite(summary["train_intent"]["intent_loss"])
    for stage in ("task", "intent", *(["morl"] if "morl" in config["evaluate"]["methods"] else [])):
        assert torch.load(Path(run_dir) / "checkpoints" / f"{stage}.pt", weights_only=True)["stage"] == stage
    saved = json.loads(Path(run_dir, "evaluation/results.json").read_text())
    assert set(saved["results"]) == set(config["evaluate"]["methods"])
    for method, row in saved["results"].items():
        assert len(saved["per_seed"][method]) == config["evaluate"]["seeds"]
        for metric, (low, high) in bounds.items():
            value = row[metric]["mean"]
            assert math.isfinite(value) and low <= value <= high, (method, metric, value)
            assert metric.replace("_", " ") in summary["table"]
    if config["fusion"]["calibrate"]:
        settings = json.loads(Path(run_dir, "calibration.json").read_text())["settings"]
        assert all(math.isfinite(settings[k]) for k in ("t_task", "t_min", "t_max", "eta", "slope"))


@pytest.mark.slow
def test_pong_pipeline_smoke(tmp_path):
    config = load_config(
        "config",
        [
            "env=pong",
            f"run.dir={tmp_path}",
            "env.num_envs=4",
            "env.registration.max_steps=100",
            "task.total_frames=400",
            "task.frames_per_batch=100",
            "task.episodes_per_batch=4",
            "task.learning_starts=100",
            "task.eval_every=100",
            "task.eval_episodes=2",
            "intent.episodes=4",
            "intent.updates=5",
            "intent.snippet_length=20",
            "morl.updates=20",
            "evaluate.seeds=1",
            "evaluate.episodes=2",
            "evaluate.num_envs=2",
            "fusion.calibration.fitted_updates=60",  # the predicted front at a test's scale (3000 updates by default)
            "fusion.continuation_updates=60",  # the continuation values the front compares (intent_values: auto)
        ],
    )
    summary = run_pipeline(config, log=lambda *_: None)
    _assert_a_complete_run(tmp_path, config, summary, {"desired_percent": (0, 100), "score": (0, 1)})


@pytest.mark.slow
def test_highway_pipeline_smoke(tmp_path):
    config = load_config(
        "config",
        [
            "env=highway",
            f"run.dir={tmp_path}",
            "env.num_envs=2",
            "env.num_workers=2",
            "env.registration.config={duration: 8}",
            "task.total_frames=40",
            "task.frames_per_batch=10",
            "task.episodes_per_batch=1",
            "task.learning_starts=10",
            "task.batch_size=8",
            "task.eval_every=100",
            "task.eval_episodes=1",
            "intent.episodes=2",
            "intent.updates=3",
            "morl.updates=10",
            "evaluate.seeds=1",
            "evaluate.episodes=1",
            "evaluate.num_envs=2",
            "evaluate.methods=[dqn,dynamic]",
            # Two workers collect in an order that varies between runs, and an intent model trained on 2 episodes for 3
            # updates may never disagree with the task on the stored states: no conflict state, nothing to calibrate.
            "fusion.calibrate=false",
        ],
    )
    summary = run_pipeline(config, log=lambda *_: None)
    _assert_a_complete_run(tmp_path, config, summary, {"desired_lane_visits": (0, 8), "hits": (0, 1)})


def test_config_errors(tmp_path):
    from torchrl_fusion.pipeline import ConfigError

    with pytest.raises(ConfigError, match=r"Key 'total_frame' not in 'TaskConfig' full_key: task.total_frame"):
        load_config("config", ["task.total_frame=10"])
    with pytest.raises(ConfigError, match="available"):
        load_config("nope")
    with pytest.raises(ConfigError, match=r"evaluate.methods names unknown methods \['best'\]"):
        load_config("config", ["evaluate.methods=[best]"])
    with pytest.raises(ConfigError, match="Could not find 'env/nope'.*Available options in 'env': grid highway pong"):
        load_config("config", ["env=nope"])
    # A YAML file with an unknown key, a mistyped value and a bad range: each names the key (and the file).
    for body, message in [
        ("fusion: {t_mx: 99}", r"In 'bad': .*Key 't_mx' not in 'FusionConfig' full_key: fusion.t_mx"),
        ("task: {total_frames: 1e3}", r"In 'bad': .*could not be converted to Integer full_key: task.total_frames"),
        ("task: {eval_every: 0}", r"task.eval_every must be > 0, got 0"),
        ("task: {total_frames: -5}", r"task.total_frames must be > 0, got -5"),
        ("fusion: {static_temperature: 0}", r"fusion.static_temperature must be > 0, got 0"),
    ]:
        path = tmp_path / "bad.yaml"
        path.write_text("defaults:\n  - /quickstart@_here_\n  - _self_\n" + body + "\n")
        with pytest.raises(ConfigError, match=message):
            load_config(path)
    # The same through overrides.
    for override, message in [
        ("fusion.t_mx=99", r"Key 't_mx' not in 'FusionConfig'"),
        ("task.total_frames=1e3", r"could not be converted to Integer full_key: task.total_frames"),
        ("task.eval_every=0", "task.eval_every must be > 0"),
    ]:
        with pytest.raises(ConfigError, match=message):
            load_config("quickstart", [override])
        applied = "fusion.t_mx is not a setting; did you mean fusion.t_max" if "t_mx" in override else message
        with pytest.raises(ConfigError, match=applied):
            apply_overrides(load_config("quickstart"), [override])
    # A key added with + is refused too (hydra would add it), with the nearest keys of its section.
    with pytest.raises(ConfigError, match=r"task.total_frame is not a setting; did you mean task.total_frames\?"):
        load_config("quickstart", ["+task.total_frame=100"])
    with pytest.raises(ConfigError, match=r"did you mean fusion.t_max"):
        load_config("quickstart", ["fusion.t_mx=99"])


@pytest.mark.slow
def test_recipes_print_one_line_and_exit_non_zero_on_a_bad_config(tmp_path):
    import subprocess
    import sys

    recipe = Path(__file__).resolve().parents[1] / "recipes" / "train_task.py"
    for override, message in [
        ("task.total_frames=0", "error: task.total_frames must be > 0, got 0."),
        ("intent.mode=nope", "error: intent.mode = 'nope' is not a wish of 'grid'"),
    ]:
        out = subprocess.run(
            [sys.executable, str(recipe), f"run.dir={tmp_path / 'run'}", override],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            timeout=120,
        )
        assert out.returncode == 2 and out.stderr.strip().startswith(message) and "Traceback" not in out.stderr, (
            out.stderr
        )
        assert not (tmp_path / "run").exists(), "a config that cannot run must not write into run.dir"
    out = subprocess.run(
        [sys.executable, str(recipe), "fusion.t_mx=1"], capture_output=True, text=True, cwd=tmp_path, timeout=120
    )
    assert out.returncode != 0 and "Key 't_mx' not in 'FusionConfig'" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.slow
def test_grid_pixels_pipeline_with_the_vae(tmp_path):
    # The paper's grid setting: the CNN DQN on 40×40 frames and the intent model on the VAE's latent mean.
    config = load_config(
        "quickstart",
        [
            f"run.dir={tmp_path}",
            *TINY_GRID,
            "env.registration.observation=pixels",
            "intent.features=vae",
            "vae.updates=5",
            "vae.batch_size=16",
            "task.total_frames=640",
            "intent.episodes=20",
            "task.eval_every=100",
            "evaluate.methods=[dqn,dynamic]",
            "evaluate.seeds=1",
            # The predicted front on frames, with one source of intent values and one fit per policy (auto's
            # continuation and the fits' spread are test_calibration's and the grid run's to cover).
            "fusion.intent_values=rudder",
            "fusion.calibration.prediction_fits=1",
        ],
    )
    summary = run_pipeline(config, log=lambda *_: None)
    assert "train_vae" in summary
    model = load_intent_model(config)
    assert model.feature_extractor.out_features == 16
    # The intent checkpoint leaves the frozen VAE encoder's weights to the VAE checkpoint, and names the VAE.
    run = RunDirectory(config)
    saved = run.load_checkpoint("intent")
    assert not any(key.startswith("feature_extractor.") for key in saved["model"])
    encoder = {
        k.removeprefix("feature_extractor."): v for k, v in model.state_dict().items() if "feature_extractor" in k
    }
    assert all(torch.equal(v, load_vae(config).mean_encoder().state_dict()[k]) for k, v in encoder.items())
    vae = run.load_checkpoint("vae")
    vae["vae"] = {k: v + 1.0 if v.is_floating_point() else v for k, v in vae["vae"].items()}
    run.save_checkpoint("vae", vae)  # another VAE under the same config
    with pytest.raises(ValueError, match="trained on the features of another VAE"):
        load_intent_model(config)


@uses_grid_run
def test_user_score_file_and_checkpoint_mismatch(grid_run, tmp_path):
    config, _ = grid_run
    from torchrl_fusion.data import TrajectoryStorage

    storage = TrajectoryStorage.load(Path(config["run"]["dir"]) / "trajectories")
    scores = tmp_path / "scores.csv"
    ids = storage.episode_ids[:30].tolist()
    scores.write_text("episode_id,score\n" + "".join(f"{i},{i % 3}\n" for i in ids))
    user = apply_overrides(
        config,
        [f"intent.score_file={scores}", "intent.episodes=30", "intent.updates=2", f"run.dir={tmp_path / 'user_run'}"],
    )
    import shutil

    shutil.copytree(Path(config["run"]["dir"]) / "trajectories", tmp_path / "user_run" / "trajectories")
    assert train_intent(user)["labelled_episodes"] == 30
    with pytest.raises(ValueError, match="intent.episodes = 31 asks for 31 episodes but .* holds 30"):
        train_intent(apply_overrides(user, ["intent.episodes=31"]))
    # A checkpoint trained with another intent width does not load silently: the config check names the setting,
    # the state-dict check the entry and both shapes.
    with pytest.raises(ValueError, match=r"different 'intent' config \(changed: \['hidden_size'\]\)"):
        load_intent_model(apply_overrides(user, ["intent.hidden_size=32"]))
    from torchrl_fusion.pipeline.factories import make_intent_model
    from torchrl_fusion.pipeline.run import RunDirectory, load_state_dict_checked

    state = RunDirectory(user).load_checkpoint("intent")["model"]
    with pytest.raises(
        ValueError, match=r"'cell.input_weight' has shape \(64, 100\) in the checkpoint but \(32, 100\) in the model"
    ):
        load_state_dict_checked(make_intent_model(apply_overrides(user, ["intent.hidden_size=32"])), state, "intent")


def test_corrupt_or_missing_checkpoints_fail_clearly(tmp_path):
    config = load_config("quickstart", [f"run.dir={tmp_path}"])
    with pytest.raises(FileNotFoundError, match="no 'task' checkpoint .* run the 'task' stage first"):
        load_task_actor(config)
    (tmp_path / "checkpoints" / "task.pt").write_bytes(b"\x80\x02truncated")
    with pytest.raises(ValueError, match="is not a readable torchrl_fusion checkpoint"):
        load_task_actor(config)


def test_a_damaged_checkpoint_met_by_an_evaluation_unit_is_one_line(tmp_path, capsys):
    """It reached the user as a traceback through the backend's UnitFailed before."""
    from omegaconf import OmegaConf

    from torchrl_fusion.pipeline.cli import run_stage
    from torchrl_fusion.pipeline.stages import EVALUATE

    config = load_config("quickstart", [f"run.dir={tmp_path}", "evaluate.methods=[dqn]", "evaluate.seeds=1"])
    (tmp_path / "checkpoints").mkdir(parents=True)
    (tmp_path / "checkpoints" / "task.pt").write_bytes(b"PK\x03\x04half a zip")
    with pytest.raises(SystemExit) as exit_:
        run_stage(EVALUATE, OmegaConf.create(config))
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert exit_.value.code == 2 and err.startswith("error: ") and "task.pt is not a readable" in err
    assert "retrain the 'task' stage or restore the file" in err


@pytest.mark.slow
def test_same_seed_same_results_bit_for_bit(tmp_path):
    tables = []
    for name in ("a", "b"):
        config = load_config("quickstart", [f"run.dir={tmp_path / name}", *TINY_GRID, "evaluate.methods=[dqn,dynamic]"])
        run_pipeline(config, log=lambda *_: None)
        tables.append(json.loads(Path(tmp_path / name / "evaluation" / "results.json").read_text())["results"])
    assert tables[0] == tables[1]


@uses_grid_run
def test_checkpoint_for_another_environment_is_refused(grid_run):
    config, _ = grid_run
    with pytest.raises(
        ValueError,
        match=r"was trained for \{'env': 'grid', 'observation': 'observation', 'num_actions': 4\} "
        r"but the current config describes \{'env': 'grid', 'observation': 'pixels'",
    ):
        load_task_actor(apply_overrides(config, ["env.registration.observation=pixels"]))


@uses_grid_run
def test_settings_are_validated(grid_run):
    config, _ = grid_run
    with pytest.raises(ValueError, match=r"morl.alpha must lie in \[0, 1\], got 1.5"):
        apply_overrides(config, ["morl.alpha=1.5"])
    with pytest.raises(
        ValueError, match=r"intent.loss.delta = 30 must be below the longest training episode \(20 steps\)"
    ):
        train_intent(apply_overrides(config, ["intent.loss.delta=30"]))
    with pytest.raises(
        ValueError, match="intent.episodes = 100000 asks for 100000 episodes but the trajectory storage holds"
    ):
        train_intent(apply_overrides(config, ["intent.episodes=100000"]))
    with pytest.raises(ValueError, match="fusion.t_min = 5.0 must not exceed fusion.t_max = 1.0"):
        apply_overrides(config, ["fusion.t_min=5.0", "fusion.t_max=1.0"])


@uses_grid_run
def test_a_full_task_advantage_budget_gives_the_dqns_episodes_and_a_bad_one_is_refused(grid_run, tmp_path):
    """``fusion.budget=1``: the fusing methods may take no action the task values less than its greedy one, so they
    act as the DQN; the grid's wish has no score floor, so a failed episode is worth 0."""
    config, _ = grid_run
    child = apply_overrides(
        config,
        [
            f"run.dir={tmp_path / 'budget'}",
            f"run.inherit=[{config['run']['dir']}]",
            "evaluate.methods=[dqn,static,dynamic]",
            "fusion.budget=1.0",
        ],
    )
    settings = resolve_fusion_settings(child)
    assert (settings.budget, settings.budget_floor, settings.sources["budget_floor"]) == (1.0, 0.0, "no score floor")
    assert any(type(t).__name__ == "TaskBudgetTracker" for t in FusionTransforms(settings, 8, "state").build())
    results = evaluate(child)["results"]
    assert results["static"] == results["dqn"] and results["dynamic"] == results["dqn"]
    with pytest.raises(ValueError, match=r"fusion.budget must be 'auto', null or a number in \[0, 1\]"):
        apply_overrides(config, ["fusion.budget=1.5"])


@uses_grid_run
def test_static_fusion_needs_no_valid_schedule_and_a_zero_static_temperature_is_an_error(grid_run):
    # Before: static fusion still built a DynamicTemperature(t_min, t_max), so t_min > t_max failed a static-only run;
    # and fusion.static_temperature=0 silently became T_max / 2.
    config, _ = grid_run
    static_only = apply_overrides(
        config,
        [
            "fusion.t_min=5.0",
            "fusion.t_max=1.0",
            "evaluate.methods=[dqn,static]",
            "evaluate.seeds=1",
            "fusion.static_temperature=0.3",
        ],
    )
    table = evaluate(static_only)["results"]
    assert set(table) == {"dqn", "static"}
    assert resolve_fusion_settings(static_only).static_temperature == 0.3
    paper = apply_overrides(config, ["fusion.static_temperature=null", "fusion.t_max=0.8"])
    assert resolve_fusion_settings(paper).static_temperature == 0.4
    with pytest.raises(ValueError, match="fusion.static_temperature must be > 0, got 0"):
        apply_overrides(config, ["fusion.static_temperature=0"])


@pytest.mark.slow
@uses_grid_run
@pytest.mark.parametrize("num_workers", [1, 2])
def test_evaluation_keeps_a_fixed_quota_of_complete_episodes_per_sub_env(grid_run, num_workers):
    """6 episodes over 4 sub-envs: 2, 2, 1, 1 complete episodes from each, the same on every run — with a
    MultiSyncCollector too, whose workers' timing must not decide which episodes are kept."""
    from torchrl_fusion.pipeline.factories import greedy_episodes

    config, _ = grid_run
    from torchrl_fusion.pipeline.calibration import resolve_fusion

    config, _ = resolve_fusion(apply_overrides(config, [f"env.num_workers={num_workers}", "evaluate.num_envs=4"]))
    task_actor, intent = load_task_actor(config), load_intent_model(config)
    settings = FusionSettings.from_config(config)
    runs = []
    for _ in range(2):
        actor = build_actor(settings, "dynamic", task_actor, intent)
        fusion = FusionTransforms.for_actor(settings, intent)
        episodes = greedy_episodes(config, actor, episodes=6, seed=3, num_envs=4, fusion=fusion)
        assert len(episodes) == 6
        for episode in episodes:
            done = episode["next", "done"].reshape(-1)
            assert done[-1] and not done[:-1].any()
        runs.append(episodes)
    for first, second in zip(*runs):
        assert (first["action"] == second["action"]).all()
        assert (first["observation"] == second["observation"]).all()


@pytest.mark.slow
@uses_grid_run
def test_a_hydra_multirun_sweeps_fusion_settings_over_inherited_models(grid_run, tmp_path):
    """`-m` with one run.dir per point, the trained models inherited: one evaluation per point, nothing retrained."""
    import subprocess
    import sys

    config, _ = grid_run
    recipe = Path(__file__).resolve().parents[1] / "recipes" / "evaluate.py"
    out = subprocess.run(
        [
            sys.executable,
            str(recipe),
            "--config-name",
            "quickstart",
            "-m",
            "fusion.t_max=0.25,1.0",
            f"run.dir={tmp_path}/t_max_${{fusion.t_max}}",
            f"run.inherit=[{config['run']['dir']}]",
            *TINY_GRID,
            "evaluate.methods=[dynamic]",
            "evaluate.seeds=1",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    for t_max in ("0.25", "1.0"):
        saved = json.loads((tmp_path / f"t_max_{t_max}" / "evaluation" / "results.json").read_text())
        assert saved["fusion"]["t_max"] == float(t_max)
        assert not (tmp_path / f"t_max_{t_max}" / "checkpoints" / "intent.pt").exists()


@pytest.mark.slow
def test_finished_stages_are_not_run_again_and_missing_trajectories_are_named(tmp_path):
    """Before: a finished train_intent retrained all its updates when run again, and train_task retrained over a
    complete checkpoint whose trajectories were gone (storing other episodes than those it was trained on)."""
    import shutil

    config = load_config("quickstart", [f"run.dir={tmp_path}", *TINY_GRID])
    train_task(config)
    first = train_intent(config)
    again = train_intent(config)
    assert again["resumed"] and again["intent_loss"] == first["intent_loss"]
    morl = train_morl(config)
    assert train_morl(config) == {**morl, "resumed": True, "from": str(tmp_path)}
    assert "resumed" not in train_intent(apply_overrides(config, ["intent.updates=41"]))  # another config: it trains
    shutil.rmtree(tmp_path / "trajectories")
    with pytest.raises(FileNotFoundError, match="complete task checkpoint but its trajectory storage .* is missing"):
        train_task(config)


def test_ctrl_c_masked_by_a_librarys_cleanup_still_stops_with_130(tmp_path, capsys, monkeypatch):
    """A Ctrl-C that lands inside a context manager whose exit raises another error (tensordict's ``to_module`` did,
    in CI) is still an interruption: exit 130 and the one line, not a traceback."""
    from omegaconf import OmegaConf

    from torchrl_fusion.pipeline import cli

    def interrupted_in_cleanup(config):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise RuntimeError("Converting a tensordict to boolean value is not permitted")  # noqa: B904

    config = load_config("quickstart", [f"run.dir={tmp_path}"])
    with pytest.raises(SystemExit) as exit_:
        cli.run_stage(cli.Stage("train_task", interrupted_in_cleanup), OmegaConf.create(config))
    assert exit_.value.code == 130
    assert "interrupted: train_task stopped" in capsys.readouterr().err
    buggy = cli.Stage("train_task", lambda config: (_ for _ in ()).throw(RuntimeError("a bug")))
    with pytest.raises(RuntimeError, match="a bug"):  # a bug keeps its traceback
        cli.run_stage(buggy, OmegaConf.create(config))
