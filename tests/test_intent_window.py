"""IntentWindow: the intent model restarts every ``window`` steps at run time, as on its training snippets."""

import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import Compose, InitTracker, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import set_recurrent_mode

from torchrl_fusion.calibration import stored_action_values
from torchrl_fusion.modules import FusedActor, IntentLSTM
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.config import ConfigError
from torchrl_fusion.pipeline.fusion_settings import intent_window
from torchrl_fusion.testing import LineWorldEnv, linear_q_module
from torchrl_fusion.transforms import DynamicTemperature, IntentWindow

WINDOW = 3
STEPS = 14


def make_model():
    torch.manual_seed(0)
    return IntentLSTM(6, 3, hidden_size=16)


def make_env(model, window=WINDOW, **kwargs):
    transforms = [InitTracker(), DynamicTemperature(0.2, 3.0), model.make_tensordict_primer()]
    if window:
        transforms.append(IntentWindow(window))
    return TransformedEnv(LineWorldEnv(length=6, **kwargs), Compose(*transforms))


def make_actor(model):
    return FusedActor(linear_q_module(6, 3, "action_value", seed=0), model, task_temperature=0.5)


def rollout(model, window=WINDOW, **kwargs):
    with torch.no_grad():
        return make_env(model, window, **kwargs).rollout(STEPS, make_actor(model), break_when_any_done=False)


def test_specs_and_the_position_in_the_window():
    model = make_model()
    check_env_specs(make_env(model, batch_size=[2], start=[0, 3], max_steps=[5, 8]))
    data = rollout(model, start=0, max_steps=8)
    position = data["intent_window_step"].squeeze(-1)
    # 0, 1, 2, 0, … from each episode start (episodes of 8 steps here), whatever the window's phase at the reset.
    expected = torch.tensor([t % 8 % WINDOW for t in range(STEPS)])
    assert torch.equal(position, expected)


def test_the_state_restarts_at_each_window_and_g_runs_on():
    model = make_model()
    data = rollout(model, start=0, max_steps=20)
    starts = data["intent_window_step"].squeeze(-1) == 0
    assert starts.sum() == 5  # steps 0, 3, 6, 9, 12
    assert (data["intent_state"][starts] == 0).all() and (data["last_intent_value"][starts] == 0).all()
    assert (data["intent_state"][~starts] != 0).any(-1).all()
    # At a window start the redistributed reward restarts from Q'_{-1} = 0, as at an episode start.
    torch.testing.assert_close(data["redistributed_reward"][starts], data["intent_action_value"][starts])
    # g is not reset: it carries on from the previous step at every window start.
    g_root, g_next = (
        data["accumulated_intent_reward"].squeeze(-1),
        data["next", "accumulated_intent_reward"].squeeze(-1),
    )
    torch.testing.assert_close(g_root[1:], g_next[:-1])
    assert (g_root[starts][1:] != 0).all()


def test_step_mode_equals_sequence_mode_on_each_window():
    """What the fused actor sees step by step equals the model run in sequence mode on each window from a zero
    state: the model is used on stretches like the snippets it was trained on."""
    model = make_model()
    data = rollout(model, start=0, max_steps=20)
    taken = data["intent_action_value"].gather(-1, data["action"].unsqueeze(-1)).squeeze(-1)
    for start in range(0, STEPS, WINDOW):
        chunk = data[start : start + WINDOW].select("observation", "action").unsqueeze(0)
        with set_recurrent_mode(True):
            sequence = model(chunk.clone())["intent_value"][0, :, 0]
        torch.testing.assert_close(taken[start : start + WINDOW], sequence, atol=1e-5, rtol=0)
    # Without the window the model runs on: after the first window its values differ.
    plain = rollout(make_model(), window=None, start=0, max_steps=20)
    assert not torch.allclose(plain["intent_action_value"][WINDOW:], data["intent_action_value"][WINDOW:])


def test_partial_resets_in_a_batched_env_match_each_env_run_alone():
    model = make_model()
    batched = rollout(model, batch_size=[2], start=[0, 3], max_steps=[5, 8])
    assert not torch.equal(batched["next", "done"][0], batched["next", "done"][1])
    for i, (start, max_steps) in enumerate([(0, 5), (3, 8)]):
        solo = rollout(model, start=start, max_steps=max_steps)
        for key in ["action", "intent_action_value", "intent_window_step", ("next", "accumulated_intent_reward")]:
            torch.testing.assert_close(batched[key][i], solo[key], msg=lambda m, key=key: f"{key}: {m}")


def test_calibration_replays_the_windows_the_actor_sees():
    """stored_action_values(window=W) on a stored episode gives the Q' the fused actor computed along it."""
    model = make_model()
    data = rollout(model, start=0, max_steps=20)
    episode = data.unsqueeze(0)
    episode.set("mask", torch.ones(1, STEPS, dtype=torch.bool))
    task = TensorDictModule(lambda x: torch.zeros(*x.shape[:-1], 3), ["observation"], ["action_value"])
    _, q_intent, _, _ = stored_action_values(episode, task, model, window=WINDOW)
    torch.testing.assert_close(q_intent[0], data["intent_action_value"], atol=1e-5, rtol=0)
    _, q_whole, _, _ = stored_action_values(episode, task, model)
    assert not torch.allclose(q_whole[0, WINDOW:], data["intent_action_value"][WINDOW:])
    with pytest.raises(ValueError, match="window must be a whole number"):
        stored_action_values(episode, task, model, window=0)


@pytest.mark.parametrize("window", [0, -2, 2.5, True, "50"])
def test_bad_windows(window):
    with pytest.raises(ValueError, match="IntentWindow needs a whole number of steps window >= 1"):
        IntentWindow(window)


def test_the_config_default_is_the_training_snippet_length():
    assert intent_window(load_config("config", ["env=pong"])) == 50  # env/pong.yaml trains on 50-step snippets
    assert intent_window(load_config("config", ["env=pong", "fusion.intent_window=null"])) is None
    assert intent_window(load_config("config", ["env=pong", "fusion.intent_window=20"])) == 20
    assert intent_window(load_config("config", ["env=highway"])) is None  # trained on whole episodes
    with pytest.raises(ConfigError, match="fusion.intent_window must be 'snippet', null or a whole number"):
        load_config("config", ["fusion.intent_window=-1"])
