import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import QValueActor

from torchrl_fusion.modules import FusedActor, PolicyFusion
from torchrl_fusion.testing import LineWorldEnv, linear_q_module
from torchrl_fusion.transforms import DynamicTemperature


def random_inputs(batch=64, num_actions=4, seed=0, with_mask=True):
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand(batch, num_actions, generator=g) > 0.5
    mask[torch.arange(batch), torch.randint(num_actions, (batch,), generator=g)] = True
    data = {
        "action_value": torch.randn(batch, num_actions, generator=g),
        "intent_action_value": torch.randn(batch, num_actions, generator=g) * 3,
        "intent_temperature": torch.rand(batch, 1, generator=g) + 0.1,
    }
    if with_mask:
        data["action_mask"] = mask
    return TensorDict(data, batch_size=[batch])


class TestPolicyFusion:
    def test_outputs_match_the_paper_worked_by_hand(self):
        """Eqs. 2, 3 and 5 computed from scratch with Python floats (no library helper) on two states, one with an
        illegal action: a wrong temperature, fusion rule, mask or normalisation changes these numbers."""
        import math

        q_task = [[1.0, 2.0, 3.0], [0.5, 0.0, -1.0]]
        q_intent = [[3.0, 2.0, 1.0], [0.0, 2.0, 1.0]]
        legal = [[True, True, True], [True, False, True]]
        t_task, t_intent = 0.5, [2.0, 0.25]

        def softmax(values, temperature, allowed):
            weights = [math.exp(v / temperature) if ok else 0.0 for v, ok in zip(values, allowed)]
            return [w / sum(weights) for w in weights]

        expected_task, expected_intent, expected_fused = [], [], []
        for row in range(2):
            pi_task = softmax(q_task[row], t_task, legal[row])
            pi_intent = softmax(q_intent[row], t_intent[row], legal[row])
            geometric = [math.sqrt(a * b) for a, b in zip(pi_task, pi_intent)]
            expected_task.append(pi_task)
            expected_intent.append(pi_intent)
            expected_fused.append([v / sum(geometric) for v in geometric])
        td = TensorDict(
            {
                "action_value": torch.tensor(q_task),
                "intent_action_value": torch.tensor(q_intent),
                "intent_temperature": torch.tensor(t_intent).unsqueeze(-1),
                "action_mask": torch.tensor(legal),
            },
            [2],
        )
        PolicyFusion(t_task)(td)
        torch.testing.assert_close(td["task_log_prob"].exp(), torch.tensor(expected_task))
        torch.testing.assert_close(td["intent_log_prob"].exp(), torch.tensor(expected_intent))
        torch.testing.assert_close(td["fused_log_prob"].exp(), torch.tensor(expected_fused))
        # Row 0: the task prefers action 2, the intent action 0 and the fused policy the compromise, action 2
        # (π_φ is sharper at T_φ = 0.5 than π_ψ at T_ψ = 2); row 1: action 1 is illegal, so never chosen.
        assert td["action"].tolist() == [2, 2] and expected_fused[1][1] == 0.0
        # No carried Q'_{t-1}: the redistributed reward is Q'_t itself (Q'_{-1} = 0).
        torch.testing.assert_close(td["redistributed_reward"], td["intent_action_value"])

    def test_redistributed_reward_uses_the_carried_value(self):
        td = random_inputs()
        td["last_intent_value"] = torch.full((64, 1), 0.25)
        PolicyFusion(1.0)(td)
        torch.testing.assert_close(td["redistributed_reward"], td["intent_action_value"] - 0.25)

    @pytest.mark.parametrize(
        "fusion", ["geometric", "product", "mixture", "entropy_threshold", "entropy_weighted", "task", "intent"]
    )
    @pytest.mark.parametrize("exploration", [ExplorationType.DETERMINISTIC, ExplorationType.RANDOM])
    def test_never_chooses_an_illegal_action(self, fusion, exploration):
        torch.manual_seed(0)
        module = PolicyFusion(0.1, fusion=fusion)
        for seed in range(5):
            td = random_inputs(batch=512, seed=seed)
            with set_exploration_type(exploration):
                module(td)
            assert td["action_mask"].gather(-1, td["action"].unsqueeze(-1)).all()

    def test_sampling_follows_the_fused_policy(self):
        td = random_inputs(batch=1, with_mask=False).expand(20000).clone()
        torch.manual_seed(0)
        with set_exploration_type(ExplorationType.RANDOM):
            PolicyFusion(1.0)(td)
        frequencies = torch.bincount(td["action"], minlength=4).float() / 20000
        torch.testing.assert_close(frequencies, td["fused_log_prob"][0].exp(), atol=0.015, rtol=0)

    def test_greedy_is_the_default(self):
        td = random_inputs(batch=256)
        PolicyFusion(1.0)(td)
        torch.testing.assert_close(td["action"], td["fused_log_prob"].argmax(-1))

    def test_configurations_of_the_same_actor(self):
        td = random_inputs(batch=256)
        mask = td["action_mask"]
        neg_inf = torch.tensor(-float("inf"))
        PolicyFusion(0.4, fusion="task")(td)
        torch.testing.assert_close(td["action"], td["action_value"].where(mask, neg_inf).argmax(-1))
        PolicyFusion(0.4, fusion="intent")(td)
        torch.testing.assert_close(td["action"], td["intent_action_value"].where(mask, neg_inf).argmax(-1))
        # Static fusion ignores the carried temperature.
        static = td.clone()
        static["intent_temperature"] = torch.full((256, 1), 123.0)
        PolicyFusion(0.4, intent_temperature=2.5)(static)
        dynamic = td.clone()
        dynamic["intent_temperature"] = torch.full((256, 1), 2.5)
        PolicyFusion(0.4)(dynamic)
        torch.testing.assert_close(static["fused_log_prob"], dynamic["fused_log_prob"])

    def test_one_hot_action_space(self):
        env = LineWorldEnv(length=4)
        from torchrl.data import OneHot

        td = random_inputs(batch=8, num_actions=3)
        PolicyFusion(1.0, action_space=OneHot(3))(td)
        assert td["action"].shape == (8, 3)
        torch.testing.assert_close(td["action"].float().argmax(-1), td["fused_log_prob"].argmax(-1))
        assert PolicyFusion(1.0, action_space=env.action_spec).action_space == "categorical"

    def test_bad_input(self):
        td = random_inputs()
        with pytest.raises(ValueError, match="task_temperature"):
            PolicyFusion(0.0)
        with pytest.raises(ValueError, match="intent_temperature"):
            PolicyFusion(1.0, intent_temperature=-1.0)
        with pytest.raises(ValueError, match="action_space"):
            PolicyFusion(1.0, action_space="multi_discrete")
        bad = td.clone()
        bad["intent_action_value"] = torch.zeros(64, 5)
        with pytest.raises(ValueError, match=r"shape \(64, 4\).*shape \(64, 5\)"):
            PolicyFusion(1.0)(bad)
        for key in ["action_value", "intent_action_value"]:
            for value in [float("nan"), float("inf")]:
                bad = td.clone()
                bad[key][3, 1] = value
                with pytest.raises(
                    ValueError, match=rf"'{key}' contains a non-finite value \({value}\) at index \(3, 1\)"
                ):
                    PolicyFusion(1.0)(bad)
            bad = td.clone()
            bad[key] = bad[key] > 0  # a boolean tensor is no action value (it used to be fused as 0 / 1)
            with pytest.raises(TypeError, match=rf"'{key}' must hold real numbers, got a torch.bool tensor"):
                PolicyFusion(1.0)(bad)
        bad = td.clone()
        bad["action_mask"][7] = False
        with pytest.raises(ValueError, match=r"no legal action in row \(7,\)"):
            PolicyFusion(1.0)(bad)
        for temperature in [0.0, -0.5, float("inf"), float("nan")]:  # each reaches the one reduction's check
            bad = td.clone()
            bad["intent_temperature"][2] = temperature
            with pytest.raises(ValueError, match="temperature must be finite and > 0"):
                PolicyFusion(1.0)(bad)
        bad = td.clone()
        bad["action_value"][4, 0] = float("nan")  # behind the mask: still bad input
        bad["action_mask"][4, 0] = False
        with pytest.raises(ValueError, match="contains a non-finite value"):
            PolicyFusion(1.0)(bad)
        with pytest.raises(KeyError, match="DynamicTemperature"):
            PolicyFusion(1.0)(td.exclude("intent_temperature"))


class TestFusedActor:
    def test_task_only_equals_the_qvalue_actor(self):
        env = LineWorldEnv(length=6, batch_size=[4], start=[0, 1, 2, 3])
        net = torch.nn.Linear(6, 3)
        qvalue_actor = QValueActor(
            net, in_keys=["observation"], spec=env.action_spec_unbatched, action_mask_key="action_mask"
        )
        intent = linear_q_module(6, 3, "intent_action_value", seed=1)
        actor = FusedActor(qvalue_actor.module[0], intent, task_temperature=1.0, intent_temperature=1.0, fusion="task")
        expected = env.rollout(15, qvalue_actor, break_when_any_done=False)
        got = env.rollout(15, actor, break_when_any_done=False)
        torch.testing.assert_close(got["action"], expected["action"])

    def test_in_a_transformed_env_rollout(self):
        env = TransformedEnv(LineWorldEnv(length=6, batch_size=[3], start=[0, 2, 4]), DynamicTemperature(0.1, 2.0))
        actor = FusedActor(
            linear_q_module(6, 3, "action_value", seed=0),
            linear_q_module(6, 3, "intent_action_value", seed=1),
            task_temperature=0.5,
        )
        rollout = env.rollout(12, actor, break_when_any_done=False)
        assert rollout["action_mask"].gather(-1, rollout["action"].unsqueeze(-1)).all()
        for key in ["task_log_prob", "intent_log_prob", "fused_log_prob", "redistributed_reward"]:
            assert rollout[key].shape == (3, 12, 3)
        assert rollout["next", "intent_temperature"].shape == (3, 12, 1)
        assert not rollout["next", "accumulated_intent_reward"].requires_grad

    def test_intent_update_module_runs_after_the_action(self):
        seen = []

        def record(action):
            seen.append(action.clone())
            return action + 0

        update = TensorDictModule(record, in_keys=["action"], out_keys=["advanced_with"])
        actor = FusedActor(
            linear_q_module(6, 3, "action_value"),
            linear_q_module(6, 3, "intent_action_value", seed=1),
            task_temperature=1.0,
            intent_temperature=1.0,
            intent_update_module=update,
        )
        td = actor(LineWorldEnv(length=6, batch_size=[2]).reset())
        torch.testing.assert_close(td["advanced_with"], td["action"])
        assert len(seen) == 1
        assert isinstance(actor.policy_fusion, PolicyFusion)


def test_a_plain_gym_env_with_one_hot_actions():
    """torchrl's GymEnv encodes actions one-hot by default. Before: FusedActor + DynamicTemperature died with
    "IndexError: tuple index out of range"; now the encoding mismatch names what to pass, and passing the env's
    action spec makes the actor, the intent model and the transform agree."""
    from torchrl.envs import Compose, GymEnv, InitTracker

    from torchrl_fusion.modules import IntentLSTM

    def build(action_space):
        base = GymEnv("CartPole-v1")
        intent = IntentLSTM(4, 2, action_space=action_space or "categorical")
        env = TransformedEnv(
            base, Compose(InitTracker(), DynamicTemperature(t_min=0.1, t_max=1.0), intent.make_tensordict_primer())
        )
        task = TensorDictModule(torch.nn.Linear(4, 2), ["observation"], ["action_value"])
        kwargs = {} if action_space is None else {"action_space": action_space}
        return env, FusedActor(task, intent, task_temperature=0.5, **kwargs)

    env, actor = build(None)
    with pytest.raises(
        ValueError, match=r"build the actor \(FusedActor, IntentLSTM\) with action_space=env.action_spec"
    ):
        env.rollout(3, actor)
    env, actor = build(GymEnv("CartPole-v1").action_spec)
    rollout = env.rollout(5, actor)
    assert rollout["action"].shape == (5, 2) and (rollout["action"].sum(-1) == 1).all()
    assert rollout["next", "intent_state"].abs().sum() > 0  # the intent state advanced with the one-hot action


def test_the_policies_are_the_checked_boltzmann_policies_bit_for_bit():
    # PolicyFusion checks every value in one reduction before the softmax; what it computes is boltzmann_log_prob's.
    from torchrl_fusion.modules import boltzmann_log_prob

    torch.manual_seed(0)
    q, qi = torch.randn(6, 4), torch.randn(6, 4)
    mask = torch.rand(6, 4) > 0.3
    mask[:, 0] = True
    temperature = torch.rand(6, 1) + 0.1
    out = PolicyFusion(0.3)(
        TensorDict(
            {"action_value": q, "intent_action_value": qi, "action_mask": mask, "intent_temperature": temperature},
            [6],
        )
    )
    assert torch.equal(out["task_log_prob"], boltzmann_log_prob(q, 0.3, mask))
    assert torch.equal(out["intent_log_prob"], boltzmann_log_prob(qi, temperature, mask))
    for bad, match in ((torch.zeros(6, 1), "temperature"), (torch.full((6, 1), float("nan")), "temperature")):
        with pytest.raises(ValueError, match=match):
            PolicyFusion(0.3)(
                TensorDict({"action_value": q, "intent_action_value": qi, "intent_temperature": bad}, [6])
            )
