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
    ],
)
def test_a_stage_refuses_missing_inputs_in_one_line_before_writing(tmp_path, capsys, override, message):
    """Each was a traceback (and left checkpoints/ and logs/ behind) before."""
    from omegaconf import OmegaConf

    from torchrl_fusion.pipeline import load_config
    from torchrl_fusion.pipeline.cli import run_stage

    if override.startswith("run.logger") and __import__("importlib").util.find_spec("tensorboard") is not None:
        pytest.skip("tensorboard is installed here")
    config = load_config("quickstart", [f"run.dir={tmp_path / 'run'}", override])
    with pytest.raises(SystemExit) as exit_:
        run_stage("train_intent", OmegaConf.create(config))
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and message in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert not (tmp_path / "run").exists()
