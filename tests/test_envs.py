import functools

import pytest
import torch
from torchrl.envs import ParallelEnv
from torchrl.envs.utils import check_env_specs

from torchrl_fusion.envs import CellRectangle, GridNavigationEnv, PongEnv, make_highway_env

UP, DOWN, LEFT, RIGHT = range(4)


def act(env, td, actions):
    td["action"] = torch.as_tensor(actions).reshape(env.batch_size)
    return env.step(td)["next"]


class TestGridNavigation:
    @pytest.mark.parametrize(
        "kwargs", [{}, {"batch_size": [3], "start": None, "target": None, "seed": 0}, {"pixels": False}]
    )
    def test_specs(self, kwargs):
        check_env_specs(GridNavigationEnv(**kwargs))

    def test_image(self):
        td = GridNavigationEnv().reset()
        image = td["pixels"][0]
        assert image.shape == (40, 40)
        assert (image[0:4, 0:4] == 1.0).all()  # agent at (0, 0)
        assert (image[36:40, 0:4] == 0.5).all()  # target at (0, 9): row 9
        assert image.sum() == 16 * 1.0 + 16 * 0.5

    def test_illegal_moves_are_masked_and_keep_the_agent_in_place(self):
        env = GridNavigationEnv()
        td = env.reset()
        assert td["action_mask"].tolist() == [False, True, False, True]  # at (0, 0): no up, no left
        td = act(env, td, UP)
        assert td["position"].tolist() == [0, 0]
        td = act(env, td, RIGHT)
        assert td["position"].tolist() == [1, 0]
        assert td["action_mask"].tolist() == [False, True, True, True]

    def test_terminates_at_the_target_and_truncates_at_20_steps(self):
        env = GridNavigationEnv()
        rollout = env.rollout(30, lambda td: td.set("action", torch.tensor(DOWN)), break_when_any_done=True)
        assert rollout.shape == (9,)  # (0, 0) → (0, 9)
        assert rollout["next", "terminated"][-1] and rollout["next", "reward"][-1] == 1.0
        assert rollout["next", "reward"][:-1].sum() == 0
        rollout = env.rollout(30, lambda td: td.set("action", torch.tensor(RIGHT)), break_when_any_done=True)
        assert rollout.shape == (20,)
        assert rollout["next", "truncated"][-1] and not rollout["next", "terminated"].any()

    def test_region_signals(self):
        env = GridNavigationEnv()
        td = env.reset()
        for action in [RIGHT, DOWN, DOWN, DOWN]:  # (1, 3) is desired
            td = act(env, td, action)
        assert td["in_desired"].item() and not td["in_undesired"].item()

    def test_batched_partial_resets(self):
        env = GridNavigationEnv(batch_size=[2], start=(0, 7))
        td = env.reset()
        td = act(env, td, [DOWN, RIGHT])
        td = act(env, td, [DOWN, RIGHT])  # env 0 reaches (0, 9)
        assert td["done"].squeeze(-1).tolist() == [True, False]
        td["_reset"] = td["done"].clone()
        td = env.reset(td)
        assert td["position"].tolist() == [[0, 7], [2, 7]]

    def test_seeded_random_layouts(self):
        layouts = [
            GridNavigationEnv(batch_size=[8], start=None, target=None, seed=3).reset()["observation"] for _ in range(2)
        ]
        assert torch.equal(*layouts)
        other = GridNavigationEnv(batch_size=[8], start=None, target=None, seed=4).reset()["observation"]
        assert not torch.equal(layouts[0], other)
        td = GridNavigationEnv(batch_size=[256], start=None, target=None, seed=0).reset()
        assert not (td["observation"][:, :2] == td["observation"][:, 2:]).all(-1).any()  # start != target

    def test_bad_input(self):
        with pytest.raises(ValueError, match="desired region .* outside the 10×10 grid"):
            GridNavigationEnv(desired=[CellRectangle(8, 10, 0, 1)])
        with pytest.raises(ValueError, match="start must be an"):
            GridNavigationEnv(start=(10, 0))
        with pytest.raises(ValueError, match="must differ"):
            GridNavigationEnv(start=(0, 9))
        with pytest.raises(ValueError, match="empty region"):
            CellRectangle(3, 2, 0, 0)


class TestPong:
    @pytest.mark.parametrize("batch_size", [[], [4]])
    def test_specs(self, batch_size):
        check_env_specs(PongEnv(batch_size=batch_size, seed=0))

    def test_seeded(self):
        def rollout(seed):
            env = PongEnv(batch_size=[4], seed=seed)
            torch.manual_seed(0)  # the random actions
            return env.rollout(200, break_when_any_done=False)["next", "observation"]

        torch.testing.assert_close(rollout(5), rollout(5))
        assert not torch.equal(rollout(5), rollout(6))

    def test_paddle_velocity_decay_and_clamp(self):
        env = PongEnv(seed=0)
        td = env.reset()
        td = act(env, td, 1)  # down from the centre
        assert env.state["player_v"].item() == pytest.approx(24 / 30 * 0.9)
        assert env.state["player_y"].item() == pytest.approx(24 + 24 / 30 * 0.9)
        v = env.state["player_v"].item()
        td = act(env, td, 2)  # no-op: only the decay
        assert env.state["player_v"].item() == pytest.approx(v * 0.9)
        for _ in range(30):
            td = act(env, td, 1)
        assert env.state["player_y"].item() == 44.5 and env.state["player_v"].item() == 0.0
        for _ in range(40):
            td = act(env, td, 0)
        assert env.state["player_y"].item() == 3.5 and env.state["player_v"].item() == 0.0

    def test_wall_bounce(self):
        env = PongEnv(seed=0)
        td = env.reset()
        env.state.update(
            {
                "ball_x": torch.tensor(32.0),
                "ball_y": torch.tensor(1.5),
                "ball_vx": torch.tensor(30.0),
                "ball_vy": torch.tensor(-30.0),
            }
        )
        act(env, td, 2)
        assert env.state["ball_vy"].item() == pytest.approx(0.99 * 30.0)
        assert env.state["ball_y"].item() == pytest.approx(1.5 - 1.0 + 1.0)  # moved 1 px up, nudged 1 px back in

    def test_agent_paddle_hit(self):
        env = PongEnv(seed=0)
        td = env.reset()
        env.state.update(
            {
                "ball_x": torch.tensor(6.0),
                "ball_y": torch.tensor(24.0),
                "ball_vx": torch.tensor(-36.0),
                "ball_vy": torch.tensor(3.0),
            }
        )
        act(env, td, 2)
        assert env.state["ball_vx"].item() == pytest.approx(36.0 - 0.05 * 36.0)
        assert env.state["ball_vy"].item() == pytest.approx(3.0, abs=0.0005)  # player_v = 0, plus tiny noise

    def test_serve_distribution(self):
        env = PongEnv(batch_size=[4000], seed=0)
        obs = env.reset()["observation"]
        assert (obs[:, 3] == 32).all() and (obs[:, 4] == 24).all()
        assert set(obs[:, 5].unique().tolist()) == {-36.0, 36.0}
        assert 0.45 < (obs[:, 5] > 0).float().mean() < 0.55
        assert obs[:, 6].min() >= -18 and obs[:, 6].max() < 18 and obs[:, 6].std() > 9.5

    def test_scoring_and_reward_remap(self):
        env = PongEnv(batch_size=[3], seed=0, max_steps=5)
        td = env.reset()
        env.state["ball_x"] = torch.tensor([0.5, 63.5, 32.0])
        env.state["ball_vx"] = torch.tensor([-36.0, 36.0, 0.0])
        env.state["ball_y"] = torch.tensor([40.0, 40.0, 24.0])  # far from the paddles
        env.state["cpu_y"] = torch.tensor([5.0, 5.0, 24.0])
        td = act(env, td, [2, 2, 2])
        assert td["terminated"].squeeze(-1).tolist() == [True, True, False]
        assert td["reward"].squeeze(-1).tolist() == [0.0, 1.0, 0.0]  # loss 0, win +1
        for _ in range(4):
            out = act(env, td.clone(), [2, 2, 2])
        assert out["truncated"][2].item() and out["reward"][2].item() == 0.5

    def test_region_signals(self):
        env = PongEnv(seed=0)
        td = env.reset()
        assert td["in_desired"].item() and not td["in_undesired"].item()  # centre, y = 24
        for _ in range(30):
            td = act(env, td, 0)
        assert td["in_undesired"].item() and not td["in_desired"].item()


class TestHighway:
    def test_specs_and_signals(self):
        env = make_highway_env(seed=0)
        check_env_specs(env)
        rollout = env.rollout(4)
        assert rollout["observation"].shape == (4, 26)
        lane = rollout["next", "lane"]
        torch.testing.assert_close(rollout["next", "observation"][:, -1], lane.float())
        assert (rollout["next", "in_desired"] == (lane == 2)).all() and (
            rollout["next", "in_undesired"] == (lane == 0)
        ).all()
        mask = rollout["next", "action_mask"]
        assert (mask[:, 0] == (lane > 0)).all() and (mask[:, 2] == (lane < 3)).all()

    def test_intent_features_with_the_ego_speed(self):
        """The observation clips the ego's vx (1.0 at every speed it drives); ``intent.features=observation_speed``
        adds the stored speed, mapped from the 20–30 m/s target speeds to [−1, 1], in both modes of the model."""
        from torchrl.modules import set_recurrent_mode

        from torchrl_fusion.pipeline.config import load_config
        from torchrl_fusion.pipeline.factories import make_intent_model

        model = make_intent_model(load_config("config", ["env=highway", "intent.features=observation_speed"]))
        assert model.keys.extra_observations == ("speed",) and model.num_features == 27
        rollout = make_highway_env(seed=0).rollout(6, break_when_any_done=False)
        state = model.observation(rollout)
        torch.testing.assert_close(state, torch.cat([rollout["observation"], rollout["speed"][:, None]], -1))
        features = model.features(state, rollout.batch_size)
        torch.testing.assert_close(features[:, -1], (rollout["speed"] - 25.0) / 5.0)
        with set_recurrent_mode(True):
            values = model(rollout.clone().set("mask", torch.ones(6, dtype=torch.bool)))["intent_value"]
        assert values.shape == (6, 1) and torch.isfinite(values).all()
        with pytest.raises(ValueError, match="expects 26 observation values and the speed"):
            model.feature_extractor(torch.zeros(2, 26))

    def test_seeded(self):
        actions = [3, 1, 0, 4, 2]
        observations = []
        for _ in range(2):
            env = make_highway_env(seed=7)
            td = env.reset()
            seen = []
            for a in actions:
                td = act(env, td, a)
                seen.append(td["observation"])
            observations.append(torch.stack(seen))
        torch.testing.assert_close(observations[0], observations[1])

    @pytest.mark.slow
    def test_in_parallel_env(self):
        env = ParallelEnv(
            2,
            [functools.partial(make_highway_env, seed=1), functools.partial(make_highway_env, seed=2)],
            mp_start_method="spawn",
        )
        try:
            rollout = env.rollout(3, break_when_any_done=False)
        finally:
            env.close()
        assert rollout["observation"].shape == (2, 3, 26)
        assert not torch.equal(rollout["observation"][0], rollout["observation"][1])


def test_grid_start_region_draws_starts_inside_it_and_never_on_the_target():
    env = GridNavigationEnv(batch_size=[512], start=CellRectangle(0, 9, 0, 2), target=(0, 0), pixels=False, seed=0)
    position = env.reset()["position"]
    assert (position[:, 1] <= 2).all() and not (position == 0).all(-1).any()
    assert len({tuple(p) for p in position.tolist()}) == 29  # every cell of the band but the target
    check_env_specs(env)
    with pytest.raises(ValueError, match="outside"):
        GridNavigationEnv(start=CellRectangle(0, 10, 0, 2))
    with pytest.raises(ValueError, match="only the target"):
        GridNavigationEnv(start=CellRectangle(0, 0, 9, 9), target=(0, 9))
