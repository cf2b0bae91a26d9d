"""The configs' trust boundary: a ``_target_`` is resolved and checked before anything is called, in every plug-in
slot and at any depth (a config truncating a file or running a pickle during the preflight is refused)."""

import pickle

import pytest
import torch

from torchrl_fusion.feedback import EpisodeScoreWish
from torchrl_fusion.pipeline import ConfigError, load_config
from torchrl_fusion.pipeline.cli import preflight
from torchrl_fusion.pipeline.factories import make_intent_loss, make_intent_model, make_q_network, registration


class _Payload:
    """Unpickling this writes a marker file: proof that a pickle ran."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def _victim(tmp_path):
    victim = tmp_path / "precious.txt"
    victim.write_text("do not truncate me")
    return victim


@pytest.mark.parametrize(
    "slot",
    ["intent.wish", "task.shaping", "fusion.operator", "intent.loss", "env.registration", "task.network"],
)
def test_builtins_open_is_refused_in_every_slot_before_it_runs(tmp_path, slot):
    """As a config file would name it (a YAML a colleague sent): each slot's builder refuses it, nothing is opened."""
    victim = _victim(tmp_path)
    config = load_config("quickstart", [f"run.dir={tmp_path / 'run'}"])
    section, key = slot.split(".")
    config[section][key] = {"_target_": "builtins.open", "file": str(victim), "mode": "w"}
    with pytest.raises(ConfigError, match="builtins.open' is not allowed here"):
        if slot == "intent.loss":
            make_intent_loss(config, make_intent_model(config))
        elif slot == "task.network":
            make_q_network(config)
        else:
            preflight(config)
    assert victim.read_text() == "do not truncate me"


def test_torch_load_of_a_pickle_is_refused(tmp_path):
    marker = tmp_path / "ran"
    payload = tmp_path / "payload.pkl"
    payload.write_bytes(pickle.dumps(_Payload(marker)))
    node = f"{{_target_: torch.load, f: {payload}, weights_only: false}}"
    with pytest.raises(ConfigError, match="torch.load' is not allowed here"):
        preflight(load_config("quickstart", [f"run.dir={tmp_path / 'run'}", f"intent.wish={node}"]))
    assert not marker.exists()


def test_a_nested_target_is_checked_too(tmp_path):
    victim = _victim(tmp_path)
    nested = (
        "intent.wish={_target_: torchrl_fusion.feedback.EpisodeScoreWish, "
        f"score_fn: {{_target_: builtins.open, file: {victim}, mode: w}}}}"
    )
    with pytest.raises(ConfigError, match=r"intent.wish.score_fn: 'builtins.open' is not allowed"):
        preflight(load_config("quickstart", [f"run.dir={tmp_path / 'run'}", nested]))
    assert victim.read_text() == "do not truncate me"
    # A subprocess class builds nothing a slot takes either.
    with pytest.raises(ConfigError, match="subprocess.Popen' is not allowed"):
        preflight(load_config("quickstart", ["intent.wish={_target_: subprocess.Popen, args: [touch, x]}"]))


def test_a_scoring_function_by_path_must_be_annotated_to_return_a_tensor():
    with pytest.raises(ValueError, match=r"annotated to return a tensor: def system\(episodes, valid\)"):
        EpisodeScoreWish("os.system")
    assert EpisodeScoreWish("test_config_trust.left_steps").score_fn is left_steps


def left_steps(episodes, valid) -> torch.Tensor:
    return valid.float().sum(-1)


def test_the_built_in_and_annotated_targets_still_build():
    config = load_config("quickstart", [])
    assert registration(config).name == "grid"
    preflight(
        load_config(
            "quickstart",
            [
                "task.shaping={_target_: torchrl_fusion.transforms.RewardShaping, "
                "term: {_target_: torchrl_fusion.envs.pong.paddle_return_bonus, "
                "_partial_: true}, scale: 0.1}"
            ],
        )
    )


@pytest.mark.parametrize(
    "override, message",
    [
        ("run.logger=tensorboard", "needs the 'tensorboard' package"),
        ("run.inherit=[/nonexistent/run]", "run.inherit names /nonexistent/run, which is not a directory"),
        ("intent.score_file=/nonexistent/scores.json", "intent.score_file names /nonexistent/scores.json"),
        ("intent.updates=5", "train_intent reads the episodes train_task stored"),
        # Found by benchmarks/probe_faults.py: the env's own checks of its arguments reached the user as tracebacks,
        # and a slot only a later stage builds was not checked.
        ("env.registration.grid_size=0", "env.registration: need grid_size >= 2"),
        ("env.registration.target=[20,20]", "env.registration: target must be an (x, y) cell inside the 10×10 grid"),
        ("intent.features={_target_: builtins.open, file: x}", "intent.features: 'builtins.open' is not allowed"),
    ],
)
def test_a_stage_refuses_missing_inputs_in_one_line_before_writing(tmp_path, capsys, override, message):
    """Each was a traceback (and left checkpoints/ and logs/ behind) before."""
    from omegaconf import OmegaConf

    from torchrl_fusion.pipeline import load_config
    from torchrl_fusion.pipeline.cli import run_stage
    from torchrl_fusion.pipeline.stages import TRAIN_INTENT

    if override.startswith("run.logger") and __import__("importlib").util.find_spec("tensorboard") is not None:
        pytest.skip("tensorboard is installed here")
    config = load_config("quickstart", [f"run.dir={tmp_path / 'run'}", override])
    with pytest.raises(SystemExit) as exit_:
        run_stage(TRAIN_INTENT, OmegaConf.create(config))
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and message in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert not (tmp_path / "run").exists()


def _their_config(tmp_path, hydra_node: str):
    """A YAML someone sent, passed with ``--config-dir``: the quickstart plus a ``hydra`` node of theirs."""
    folder = tmp_path / "theirs"
    folder.mkdir()
    (folder / "run.yaml").write_text(
        f"defaults:\n  - quickstart\n  - _self_\nrun:\n  dir: {tmp_path / 'run'}\nhydra:\n{hydra_node}"
    )
    return ["--config-dir", str(folder), "--config-name", "run"]


@pytest.mark.parametrize(
    "node",
    [
        "  callbacks:\n    x:\n      _target_: builtins.open\n      file: {victim}\n      mode: w\n",
        "  job_logging:\n    version: 1\n    handlers:\n      x:\n        (): builtins.open\n        file: {victim}\n"
        "        mode: w\n    root:\n      handlers: [x]\n",
        "  job_logging:\n    version: 1\n    handlers:\n      x:\n        class: builtins.open\n        file: {victim}\n"
        "    root:\n      handlers: [x]\n",
    ],
    ids=["callback", "logging factory", "logging class"],
)
def test_what_hydra_itself_would_call_is_checked_before_hydra_runs(tmp_path, node):
    """Hydra instantiates ``hydra.callbacks`` and configures logging from ``hydra.job_logging`` before the task
    function (and so before the slots' checks): the stage recipes compose the config as ``hydra.main`` will and refuse
    those first. Overrides on the command line are composed the same way."""
    from torchrl_fusion.pipeline.hydra_checks import check_hydra_command

    victim = _victim(tmp_path)
    with pytest.raises(ConfigError, match="builtins.open' is not allowed here"):
        check_hydra_command(_their_config(tmp_path, node.format(victim=victim)), "config", "recipes/train_task.py")
    with pytest.raises(ConfigError, match=r"hydra.callbacks.x: .builtins.open."):
        check_hydra_command(
            [
                "--config-name",
                "quickstart",
                "+hydra.callbacks.x._target_=builtins.open",
                f"+hydra.callbacks.x.file={victim}",
            ],
            "config",
            "recipes/train_task.py",
        )
    assert victim.read_text() == "do not truncate me"


def test_hydras_own_callbacks_and_logging_still_run(tmp_path):
    """A Hydra ``Callback`` class and Hydra's default logging (logging handler classes) pass; so does a sweep."""
    from torchrl_fusion.pipeline.hydra_checks import check_hydra_command

    for argv in (
        [
            "+hydra.callbacks.log._target_=hydra.experimental.callbacks.LogJobReturnCallback",
            "hydra/job_logging=default",
        ],
        ["--config-name", "quickstart", "-m", "fusion.t_max=0.25,0.5", "run.dir=runs/sweep_${fusion.t_max}"],
        _their_config(tmp_path, "  job_logging:\n    version: 1\n    root: null\n"),
    ):
        check_hydra_command(argv, "config", "recipes/train_task.py")


def test_a_recipe_refuses_their_hydra_callback_in_one_line(tmp_path):
    """End to end: ``recipes/train_task.py --config-dir THEIRS`` exits with status 2 and one ``error:`` line; the file
    their callback would have truncated is untouched and nothing was written."""
    import subprocess
    import sys
    from pathlib import Path

    victim = _victim(tmp_path)
    argv = _their_config(
        tmp_path, f"  callbacks:\n    x:\n      _target_: builtins.open\n      file: {victim}\n      mode: w\n"
    )
    recipe = Path(__file__).resolve().parents[1] / "recipes" / "train_task.py"
    done = subprocess.run([sys.executable, str(recipe), *argv], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.startswith("error: hydra.callbacks.x: "), done.stderr
    assert "Traceback" not in done.stderr and victim.read_text() == "do not truncate me"
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "override, message",
    [
        ("task.total_frames=abc", "Value 'abc' of type 'str' could not be converted to Integer"),
        ("task.total_frame=100", "did you mean task.total_frames?"),
        ("env=nosuchenv", "Could not find 'env/nosuchenv'"),
    ],
)
def test_what_hydra_cannot_compose_is_one_line(override, message):
    """Hydra's own error for an override it cannot merge was several lines ending in a HYDRA_FULL_ERROR hint; the
    stage recipes' composition check (which composes as ``hydra.main`` will) gives it as one ``ConfigError``."""
    from torchrl_fusion.pipeline.hydra_checks import check_hydra_command

    with pytest.raises(ConfigError, match=message) as err:
        check_hydra_command(["--config-name", "quickstart", override], "config", "recipes/train_task.py")
    assert "\n" not in str(err.value)


def test_a_python_tag_in_their_yaml_is_refused_in_one_line(tmp_path):
    """OmegaConf reads YAML safely (a ``!!python`` tag is never constructed); the refusal is one line, not yaml's
    traceback, in the stage recipes' check and in ``load_config``."""
    from torchrl_fusion.pipeline.hydra_checks import check_hydra_command

    marker = tmp_path / "ran"
    folder = tmp_path / "theirs"
    folder.mkdir()
    (folder / "run.yaml").write_text(
        f"defaults:\n  - /quickstart@_here_\ntask:\n  seed: !!python/object/apply:os.system ['touch {marker}']\n"
    )
    with pytest.raises(ConfigError, match="could not determine a constructor for the tag"):
        check_hydra_command(["--config-dir", str(folder), "--config-name", "run"], "config", "recipes/train_task.py")
    with pytest.raises(ConfigError, match="could not determine a constructor for the tag"):
        load_config(folder / "run.yaml")
    assert not marker.exists()
