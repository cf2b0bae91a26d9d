import io

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs import Compose, InitTracker, TransformedEnv
from torchrl.modules import set_recurrent_mode

from torchrl_fusion.modules import (
    VAE,
    FiLM,
    FusedActor,
    IntentKeys,
    IntentLSTM,
    RewardRedistribution,
    RUDDERCell,
    action_encoding_size,
    redistribute_rewards,
    repeated_one_hot,
)
from torchrl_fusion.modules.intent import rudder_scan
from torchrl_fusion.objectives import (
    RUDDER_AUTHORS_CODE,
    RUDDER_PAPER,
    VAE_PAPER,
    RUDDERLoss,
    make_optimizer,
    optimisation_step,
)
from torchrl_fusion.testing import LineWorldEnv, linear_q_module, marker_episodes
from torchrl_fusion.transforms import DynamicTemperature


def sequence_outputs(model, episodes):
    with set_recurrent_mode(True):
        return model(episodes.clone())


def run_step_mode(model, episodes):
    """Feeds each episode step by step, carrying the state with the update module; returns Q'(s_t, ·)."""
    update = model.update_module()
    state = None
    values = []
    for t in range(episodes.shape[1]):
        td = episodes[:, t].select(*model.keys.state_entries, "intent_features", "action", strict=False).clone()
        if state is not None:
            td["intent_state"] = state
        else:
            td["is_init"] = torch.ones(td.shape[0], 1, dtype=torch.bool)
        model(td)
        values.append(td["intent_action_value"])
        state = update(td)["next", "intent_state"]
    return torch.stack(values, 1)


class TestEncoding:
    def test_encoding_size_matches_the_paper(self):
        assert action_encoding_size(26, 5) == 25  # Highway: 26 features, 5 actions → 25
        assert action_encoding_size(16, 4) == 16  # grid, VAE latent 16
        assert action_encoding_size(2, 4) == 4  # fewer features than actions: one repetition

    def test_repeated_one_hot_blocks(self):
        encoded = repeated_one_hot(torch.tensor([0, 4]), num_actions=5, num_features=26)
        assert encoded.shape == (2, 25)
        assert encoded[0, :5].eq(1).all() and encoded[0, 5:].eq(0).all()
        assert encoded[1, 20:].eq(1).all() and encoded[1, :20].eq(0).all()

    def test_film_all_actions_equals_each_action(self):
        film = FiLM(6, 3)
        features = torch.randn(4, 6)
        every = film.all_actions(features)
        for action in range(3):
            torch.testing.assert_close(every[:, action], film(features, torch.full((4,), action)))


class TestRUDDERCell:
    def test_scan_gradients_match_autograd_through_the_loop(self):
        torch.manual_seed(0)
        cell = RUDDERCell(5, 8).double()
        cell_input = torch.randn(3, 6, 8, dtype=torch.double, requires_grad=True)
        initial = torch.randn(3, 8, dtype=torch.double, requires_grad=True)
        assert torch.autograd.gradcheck(rudder_scan, (cell_input, initial, cell.recurrent_weight, cell.recurrent_bias))
        states, c = [], initial
        for t in range(6):
            c = cell.step(cell_input[:, t], c)
            states.append(c)
        torch.testing.assert_close(cell.scan(cell_input, initial), torch.stack(states, 1))

    def test_gates_forget_and_output_fixed_to_one(self):
        cell = RUDDERCell(3, 4)
        state = torch.randn(2, 4)
        # No input: the state is kept exactly (forget gate 1); h = c (output gate 1, identity activation).
        torch.testing.assert_close(cell.step(torch.zeros(2, 4), state), state)
        gate = cell.input_gate(state)
        torch.testing.assert_close(cell.step(torch.ones(2, 4), state), state + gate)

    def test_initialisation(self):
        torch.manual_seed(0)
        cell = RUDDERCell(64, 256)
        assert cell.recurrent_bias.mean().item() == pytest.approx(-5.0, abs=0.2)
        assert cell.input_bias.std().item() == pytest.approx(1.0, abs=0.15)
        assert cell.input_weight.std().item() == pytest.approx(0.1, abs=0.01)
        assert cell.recurrent_weight.std().item() == pytest.approx(0.1, abs=0.01)


class TestIntentLSTM:
    def test_step_mode_equals_sequence_mode(self):
        torch.manual_seed(0)
        model = IntentLSTM(8, 4)
        episodes = marker_episodes(5, generator=torch.Generator().manual_seed(1))
        sequence = sequence_outputs(model, episodes)["intent_value"].squeeze(-1)
        with torch.no_grad():
            step_values = run_step_mode(model, episodes)
        taken = step_values.gather(-1, episodes["action"].unsqueeze(-1)).squeeze(-1)
        mask = episodes["mask"]
        torch.testing.assert_close(taken[mask], sequence[mask].detach(), atol=1e-5, rtol=0)

    def test_padding_changes_no_output_and_no_loss(self):
        torch.manual_seed(0)
        model = IntentLSTM(8, 4)
        loss = RUDDERLoss(model)
        short = marker_episodes(6, max_length=30, min_length=10, generator=torch.Generator().manual_seed(2))
        padded = torch.cat([short, short[:, :15].clone()], 1)  # 15 more steps of garbage ...
        padded["mask"][:, 30:] = False
        padded["observation"][:, 30:] = 1e3
        padded["action"][:, 30:] = 77  # ... even with out-of-range actions
        out_short, out_padded = sequence_outputs(model, short), sequence_outputs(model, padded)
        for key in ["intent_value", "intent_value_lookahead"]:
            torch.testing.assert_close(out_padded[key][:, :30], out_short[key])
            assert (out_padded[key][:, 30:] == 0).all()
        for key, value in loss(short).items():
            torch.testing.assert_close(loss(padded)[key], value)
        # The gradients too: the loss cuts the trailing padding and the per-step layers skip padded steps.
        grads = []
        for batch in (short, padded):
            model.zero_grad()
            sum(v for k, v in loss(batch).items() if k.startswith("loss_")).backward()
            grads.append([p.grad.clone() for p in model.parameters()])
        for a, b in zip(*grads):
            torch.testing.assert_close(a, b)

    def test_state_dict_round_trip(self):
        torch.manual_seed(0)
        model = IntentLSTM(8, 4)
        episodes = marker_episodes(3, generator=torch.Generator().manual_seed(3))
        buffer = io.BytesIO()
        torch.save(model.state_dict(), buffer)
        buffer.seek(0)
        restored = IntentLSTM(8, 4)
        restored.load_state_dict(torch.load(buffer))
        for key in ["intent_value", "intent_value_lookahead"]:
            assert torch.equal(sequence_outputs(restored, episodes)[key], sequence_outputs(model, episodes)[key])

    def test_sub_environments_reset_independently_in_a_fused_actor(self):
        torch.manual_seed(0)
        model = IntentLSTM(6, 3, hidden_size=16)

        def make_env(**kwargs):
            env = TransformedEnv(LineWorldEnv(length=6, **kwargs), Compose(InitTracker(), DynamicTemperature(0.2, 3.0)))
            return env.append_transform(model.make_tensordict_primer())

        def actor():
            table_task = linear_q_module(6, 3, "action_value", seed=0)
            return FusedActor(table_task, model, task_temperature=0.5)

        steps = 12
        with torch.no_grad():
            batched = make_env(batch_size=[2], start=[0, 3], max_steps=[5, 8]).rollout(
                steps, actor(), break_when_any_done=False
            )
            solos = [
                make_env(start=0, max_steps=5).rollout(steps, actor(), break_when_any_done=False),
                make_env(start=3, max_steps=8).rollout(steps, actor(), break_when_any_done=False),
            ]
        assert not torch.equal(batched["next", "done"][0], batched["next", "done"][1])
        for i, solo in enumerate(solos):
            for key in ["action", "intent_action_value", "intent_state", ("next", "intent_state")]:
                torch.testing.assert_close(batched[key][i], solo[key])
        assert "intent_state_candidates" not in batched.keys()
        # The state restarts from zero at each episode's first step.
        assert (batched["intent_state"][batched["is_init"].squeeze(-1)] == 0).all()
        # Step mode equals sequence mode on the episodes the actor produced.
        episode = solos[0][:5]
        sequence = sequence_outputs(model, episode.unsqueeze(0))["intent_value"][0, :, 0]
        taken = episode["intent_action_value"].gather(-1, episode["action"].unsqueeze(-1)).squeeze(-1)
        torch.testing.assert_close(taken, sequence, atol=1e-5, rtol=0)

    def test_vae_featuriser_in_both_modes(self):
        torch.manual_seed(0)
        vae = VAE()
        model = IntentLSTM(16, 4, feature_extractor=vae.mean_encoder())
        frames = torch.rand(2, 5, 1, 40, 40)
        episodes = TensorDict(
            observation=frames,
            action=torch.randint(4, (2, 5)),
            mask=torch.ones(2, 5, dtype=torch.bool),
            batch_size=[2, 5],
        )
        sequence = sequence_outputs(model, episodes)["intent_value"].squeeze(-1)
        with torch.no_grad():
            taken = run_step_mode(model, episodes).gather(-1, episodes["action"].unsqueeze(-1)).squeeze(-1)
        torch.testing.assert_close(taken, sequence.detach(), atol=1e-5, rtol=0)
        assert not any(p.requires_grad for p in vae.parameters())  # frozen, pretrained featuriser

    def test_cached_features_of_a_frozen_featuriser_give_the_same_values_in_both_modes(self):
        """Training runs a frozen VAE encoder once (``cache_features``), not at every update: the cached features
        must give what the featuriser gives, in sequence and step mode, and the loss trains on them alone."""
        torch.manual_seed(0)
        model = IntentLSTM(16, 4, feature_extractor=VAE().mean_encoder())
        episodes = TensorDict(
            observation=torch.rand(3, 5, 1, 40, 40),
            action=torch.randint(4, (3, 5)),
            mask=torch.ones(3, 5, dtype=torch.bool),
            score=torch.rand(3, 1).expand(3, 5).clone(),
            batch_size=[3, 5],
        )
        live = sequence_outputs(model, episodes.clone())["intent_value"]
        cached = model.cache_features(episodes.clone(), chunk_size=4).exclude("observation")
        assert cached["intent_features"].shape == (3, 5, 16)
        torch.testing.assert_close(sequence_outputs(model, cached)["intent_value"], live, atol=1e-5, rtol=0)
        with torch.no_grad():
            taken = run_step_mode(model, cached).gather(-1, episodes["action"].unsqueeze(-1))
        torch.testing.assert_close(taken, live.detach(), atol=1e-5, rtol=0)
        out = RUDDERLoss(model)(cached)
        loss = out["loss_main"] + out["loss_continuous"] + out["loss_lookahead"]
        loss.backward()
        assert model.film.scale.weight.grad is not None and torch.isfinite(loss)
        with pytest.raises(ValueError, match="cached features 'intent_features' have shape"):
            sequence_outputs(model, cached.set("intent_features", torch.zeros(3, 5, 8)))
        with pytest.raises(ValueError, match="needs a frozen featuriser"):
            IntentLSTM(8, 4).cache_features(marker_episodes(3, generator=torch.Generator().manual_seed(4)))

    def test_extra_observations_are_part_of_the_state_in_both_modes(self):
        """A value the observation lacks (Highway's ego speed) joins the state through ``extra_observations``: the
        model then equals one on the concatenated observation, in sequence and step mode, and reads the entry."""
        torch.manual_seed(0)
        episodes = marker_episodes(4, generator=torch.Generator().manual_seed(2))
        episodes["speed"] = torch.randn(episodes.shape)
        joined = episodes.clone().set(
            "observation", torch.cat([episodes["observation"], episodes["speed"][..., None]], -1)
        )
        model = IntentLSTM(9, 4, keys=IntentKeys(extra_observations=("speed",)))
        reference = IntentLSTM(9, 4)
        reference.load_state_dict(model.state_dict())
        mask = episodes["mask"]
        values = sequence_outputs(model, episodes)["intent_value"].squeeze(-1)
        expected = sequence_outputs(reference, joined)["intent_value"].squeeze(-1)
        torch.testing.assert_close(values[mask], expected[mask], atol=1e-6, rtol=0)
        with torch.no_grad():
            taken = run_step_mode(model, episodes).gather(-1, episodes["action"].unsqueeze(-1)).squeeze(-1)
        torch.testing.assert_close(taken[mask], values[mask].detach(), atol=1e-5, rtol=0)
        moved = sequence_outputs(model, episodes.clone().set("speed", episodes["speed"] + 1.0))["intent_value"]
        assert not torch.allclose(moved.squeeze(-1)[mask], values[mask])
        assert model.in_keys[:2] == ["observation", "speed"]
        assert "speed" in RewardRedistribution(model).in_keys
        with pytest.raises(KeyError, match="speed"):
            sequence_outputs(model, episodes.exclude("speed"))
        images = TensorDict(observation=torch.rand(2, 3, 1, 4, 4), speed=torch.rand(2, 3), batch_size=[2, 3])
        with pytest.raises(ValueError, match="state entry 'observation' has shape"):
            model.observation(images)

    def test_bad_input(self):
        model = IntentLSTM(8, 4)
        episodes = marker_episodes(3, generator=torch.Generator().manual_seed(4))
        with pytest.raises(ValueError, match="expects 8 features per step"):
            sequence_outputs(model, episodes.clone().set("observation", torch.randn(3, 50, 5)))
        bad = episodes.clone()
        bad["action"][1, 2] = 4
        with pytest.raises(ValueError, match="index 4 is out of range for 4 actions"):
            sequence_outputs(model, bad)
        with pytest.raises(ValueError, match="empty batch"):
            sequence_outputs(model, episodes[:0])
        step = episodes[:, 0].select("observation", "action").clone().set("is_init", torch.ones(3, 1, dtype=torch.bool))
        for bad_index in (4, -1):  # the step update leaves the range check to gather, then names the index
            candidates = model(step.clone())
            candidates["action"] = torch.full((3,), bad_index)
            with pytest.raises(ValueError, match=f"index {bad_index} is out of range for 4 actions"):
                model.update_module()(candidates)
        bad = episodes.clone()
        bad["mask"][2, 5] = False
        with pytest.raises(ValueError, match="hole in row 2: step 5 is padding but step 6 is valid"):
            sequence_outputs(model, bad)
        with pytest.raises(ValueError, match="expects 8 features per step"):
            model(TensorDict(observation=torch.randn(2, 3), batch_size=[2]))
        with pytest.raises(ValueError, match="observation 'observation' holds NaN or Inf"):
            model(
                TensorDict(
                    observation=torch.full((2, 8), float("nan")),
                    is_init=torch.ones(2, 1, dtype=torch.bool),
                    batch_size=[2],
                )
            )
        with pytest.raises(KeyError, match="add intent.make_tensordict_primer"):
            model(TensorDict(observation=torch.randn(2, 8), batch_size=[2]))  # no state, not a first step

    def test_rows_holding_several_episodes_are_split_on_is_init(self):
        """A raw collector batch (episodes back to back in a row, delimited by is_init) gives, step for step, the
        outputs of the same episodes one per row."""
        torch.manual_seed(0)
        model = IntentLSTM(8, 4)
        episodes = marker_episodes(4, max_length=12, min_length=5, generator=torch.Generator().manual_seed(3))
        lengths = episodes["mask"].sum(-1).tolist()
        reference = sequence_outputs(model, episodes)
        # Row 0: episodes 0 and 1 back to back; row 1: the tail of episode 2 then episode 3, then padding.
        tail = 2
        rows = [
            torch.cat([episodes[0, : lengths[0]], episodes[1, : lengths[1]]]),
            torch.cat([episodes[2, tail : lengths[2]], episodes[3, : lengths[3]]]),
        ]
        width = max(len(r) for r in rows)
        raw = torch.stack([torch.cat([r, r[:1].expand(width - len(r)).clone()]) if len(r) < width else r for r in rows])
        raw["mask"] = torch.arange(width).expand(2, width) < torch.tensor([[len(r)] for r in rows])
        raw["is_init"] = torch.zeros(2, width, 1, dtype=torch.bool)
        raw["is_init"][0, lengths[0]] = True
        raw["is_init"][1, lengths[2] - tail] = True
        out = sequence_outputs(model, raw.exclude("score"))
        tail_alone = sequence_outputs(model, episodes[2:3, tail:].clone())["intent_value"][0]
        expected = [
            torch.cat([reference["intent_value"][0, : lengths[0]], reference["intent_value"][1, : lengths[1]]]),
            torch.cat([tail_alone[: lengths[2] - tail], reference["intent_value"][3, : lengths[3]]]),
        ]
        for row in range(2):
            n = len(expected[row])
            torch.testing.assert_close(out["intent_value"][row, :n], expected[row], atol=1e-5, rtol=0)
            assert (out["intent_value"][row, n:] == 0).all()


class StubModel(TensorDictModule):
    """Writes fixed predictions, to check the loss formulas by hand."""

    def __init__(self, value, lookahead):
        super().__init__(
            lambda obs: (value, lookahead), in_keys=["observation"], out_keys=["intent_value", "intent_value_lookahead"]
        )


class TestRUDDERLoss:
    def test_hand_worked(self):
        # One episode of 5 valid steps (H = 4) and 1 padded step, score 2, δ = 3.
        value = torch.tensor([[0.0, 1.0, 1.0, 2.0, 3.0, 9.0]]).unsqueeze(-1)
        lookahead = torch.tensor([[1.0, 2.0, 0.0, 0.0, 0.0, 0.0]]).unsqueeze(-1)
        batch = TensorDict(
            observation=torch.zeros(1, 6, 1),
            mask=torch.tensor([[True] * 5 + [False]]),
            score=torch.full((1, 6), 2.0),
            batch_size=[1, 6],
        )
        loss = RUDDERLoss(StubModel(value, lookahead), delta=3)
        out = loss(batch)
        l_m = (2 - 3) ** 2  # the last valid step is t = 4
        l_c = ((2 - 0) ** 2 + (2 - 1) ** 2 + (2 - 1) ** 2 + 0 + (2 - 3) ** 2) / 5
        l_e = ((2 - 1) ** 2 + (3 - 2) ** 2) / 2  # t = 0, 1: (Q̃_{t+3} − β_t)²
        assert out["loss_main"].item() == pytest.approx(l_m)
        assert out["loss_continuous"].item() == pytest.approx(0.1 * l_c)
        assert out["loss_lookahead"].item() == pytest.approx(0.1 * l_e)
        assert out["final_prediction_mae"].item() == pytest.approx(1.0)
        weighted = RUDDERLoss(
            StubModel(value, lookahead), main_weight=2.0, continuous_weight=0.5, lookahead_weight=0.0
        )(batch)
        total = sum(v for k, v in weighted.items() if k.startswith("loss_"))
        assert total.item() == pytest.approx(2 * l_m + 0.5 * l_c)

    def test_set_keys(self):
        value = torch.ones(2, 4, 1)
        batch = TensorDict(observation=torch.zeros(2, 4, 1), label=torch.full((2, 4), 3.0), batch_size=[2, 4])
        loss = RUDDERLoss(StubModel(value, value))
        loss.set_keys(score="label")
        assert loss(batch)["loss_main"].item() == pytest.approx(4.0)
        with pytest.raises(ValueError, match="not an accepted tensordict key"):
            loss.set_keys(nope="x")

    def test_bad_input(self):
        model = IntentLSTM(8, 4)
        with pytest.raises(ValueError, match="delta"):
            RUDDERLoss(model, delta=0)
        episodes = marker_episodes(3, generator=torch.Generator().manual_seed(5))
        episodes["score"][1, 4] += 1
        with pytest.raises(ValueError, match="changes within batch row 1"):
            RUDDERLoss(model)(episodes)
        episodes["episode_id"] = torch.tensor([[7], [59], [8]]).expand(3, episodes.shape[1]).clone()
        with pytest.raises(ValueError, match=r"changes within episode 59 \(batch row 1\)"):
            RUDDERLoss(model)(episodes)
        episodes["score"][1] = float("nan")
        with pytest.raises(ValueError, match=r"is not finite in episode 59 \(batch row 1\)"):
            RUDDERLoss(model)(episodes)


class TestRedistribution:
    def test_rewards_sum_to_the_final_prediction(self):
        torch.manual_seed(0)
        model = IntentLSTM(8, 4)
        episodes = marker_episodes(6, generator=torch.Generator().manual_seed(6))
        out = RewardRedistribution(model)(episodes.clone())
        rewards, values, mask = out["next", "intent_reward"], out["intent_value"], episodes["mask"]
        assert rewards.shape == (6, 50, 1)
        lengths = mask.sum(-1)
        final = values.squeeze(-1).gather(-1, (lengths - 1).unsqueeze(-1)).squeeze(-1)
        torch.testing.assert_close(rewards.squeeze(-1).sum(-1), final, atol=1e-5, rtol=1e-5)
        assert (rewards[~mask] == 0).all()

    def test_function(self):
        values = torch.tensor([[1.0, 3.0, 2.0, 5.0]])
        mask = torch.tensor([[True, True, True, False]])
        torch.testing.assert_close(redistribute_rewards(values, mask), torch.tensor([[1.0, 2.0, -1.0, 0.0]]))


def correlation(x, y):
    return torch.corrcoef(torch.stack([x, y.to(x.dtype)]))[0, 1].item()


def train_marker_model(binary, continuous_weight, updates, seed=0):
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    model = IntentLSTM(8, 4)
    loss = RUDDERLoss(model, continuous_weight=continuous_weight)
    config = RUDDER_AUTHORS_CODE
    optimizer = make_optimizer(model.parameters(), config)
    from torchrl_fusion.objectives import optimisation_step

    for _ in range(updates):
        optimisation_step(loss, marker_episodes(64, binary=binary, generator=generator), optimizer, config)
    held_out = marker_episodes(512, binary=binary, generator=torch.Generator().manual_seed(1000 + seed))
    with torch.no_grad():
        out = RewardRedistribution(model)(held_out.clone())
    after_first = held_out["mask"].clone()
    after_first[:, 0] = False  # r_0 = Q̃_0 carries the baseline
    corr = correlation(out["next", "intent_reward"].squeeze(-1)[after_first], held_out["marker"][after_first])
    lengths = held_out["mask"].sum(-1)
    final = out["intent_value"].squeeze(-1).gather(-1, (lengths - 1).unsqueeze(-1)).squeeze(-1)
    return corr, final, held_out["score"][:, 0]


@pytest.mark.slow
def test_credit_assignment_graded():
    # w_c = 0: with the paper's w_c = 0.1 the continuous loss makes Q̃_t anticipate the final score
    # while the horizon is unknown (lengths 20–50), which adds a time-dependent baseline to r_t
    # (measured: correlation peaks at 0.88, then settles near 0.65 as the final MAE keeps falling).
    corr, final, score = train_marker_model(binary=False, continuous_weight=0.0, updates=2500)
    assert corr >= 0.9
    assert (final - score).abs().mean().item() < 0.5


@pytest.mark.slow
def test_credit_assignment_binary():
    # Binary labels (1 if ≥ 25 % of the steps are marked) with the paper's loss weights.
    corr, final, score = train_marker_model(binary=True, continuous_weight=0.1, updates=2500)
    assert corr >= 0.85
    assert ((final > 0.5).float() == score).float().mean().item() >= 0.9


def test_optimisation_presets_shape_the_update():
    """The presets act in ``optimisation_step``: RUDDER_PAPER clips the gradient norm to 10 and decays the weights by
    1e-8 at lr 1e-4 (the paper's appendix); RUDDER_AUTHORS_CODE does not clip."""
    torch.manual_seed(0)
    episodes = marker_episodes(8)
    episodes["score"] = episodes["score"] * 1e4  # a huge loss: its gradient norm is far above 10
    for preset, clipped in [(RUDDER_PAPER, True), (RUDDER_AUTHORS_CODE, False)]:
        model = IntentLSTM(8, 4)
        optimizer = make_optimizer(model.parameters(), preset)
        out = optimisation_step(RUDDERLoss(model), episodes, optimizer, preset)
        norm = torch.linalg.vector_norm(torch.stack([p.grad.norm() for p in model.parameters() if p.grad is not None]))
        assert ("grad_norm" in out.keys()) == clipped
        if clipped:
            assert out["grad_norm"] > 100 and norm <= 10.0 + 1e-4  # clipped to the preset's 10
        else:
            assert norm > 100
        assert (
            optimizer.param_groups[0]["lr"] == preset.lr
            and optimizer.param_groups[0]["weight_decay"] == preset.weight_decay
        )
    # Weight decay is on: Adam's L2 term (weight_decay · w added to the gradient) moves a weight whose loss gradient is 0.
    weight = torch.nn.Parameter(torch.ones(3))
    optimizer = make_optimizer([weight], VAE_PAPER)
    weight.grad = torch.zeros(3)
    optimizer.step()
    assert torch.all(weight < 1.0)


def test_fused_actor_with_intent_lstm_in_a_collector():
    from torchrl.collectors import Collector
    from torchrl.envs import SerialEnv
    from torchrl.envs.utils import ExplorationType

    torch.manual_seed(0)
    model = IntentLSTM(6, 3, hidden_size=16)
    env_fns = [
        lambda: LineWorldEnv(length=6, start=0, max_steps=5),
        lambda: LineWorldEnv(length=6, start=3, max_steps=8),
    ]

    def make_env():
        return TransformedEnv(
            SerialEnv(2, env_fns), Compose(InitTracker(), DynamicTemperature(0.2, 3.0), model.make_tensordict_primer())
        )

    actor = FusedActor(linear_q_module(6, 3, "action_value"), model, task_temperature=0.5)
    collector = Collector(
        make_env, actor, frames_per_batch=24, total_frames=24, exploration_type=ExplorationType.DETERMINISTIC
    )
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
    with torch.no_grad():
        expected = make_env().rollout(12, actor, break_when_any_done=False)
    for key in ["action", "intent_action_value", ("next", "intent_state"), ("next", "accumulated_intent_reward")]:
        torch.testing.assert_close(data[key], expected[key])
