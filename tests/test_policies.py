import math

import pytest
import torch

from torchrl_fusion.modules import SigmoidTemperatureSchedule, boltzmann_log_prob, normalized_entropy, policy_entropy


class TestBoltzmann:
    def test_matches_softmax(self):
        q = torch.randn(5, 4)
        torch.testing.assert_close(boltzmann_log_prob(q, 0.7).exp(), torch.softmax(q / 0.7, -1))

    def test_per_row_temperature(self):
        q = torch.randn(3, 4)
        t = torch.tensor([0.5, 1.0, 2.0])
        expected = torch.stack([torch.log_softmax(q[i] / t[i], -1) for i in range(3)])
        torch.testing.assert_close(boltzmann_log_prob(q, t), expected)
        torch.testing.assert_close(boltzmann_log_prob(q, t.unsqueeze(-1)), expected)

    def test_mask_gives_zero_probability(self):
        q = torch.tensor([[5.0, 1.0, 0.0], [0.0, 0.0, 9.0]])
        mask = torch.tensor([[False, True, True], [True, True, False]])
        p = boltzmann_log_prob(q, 1.0, mask).exp()
        assert (p[~mask] == 0).all()
        torch.testing.assert_close(p.sum(-1), torch.ones(2))

    @pytest.mark.parametrize("scale", [1e3, 1e6])
    def test_finite_for_large_ratios(self, scale):
        q = torch.tensor([[1.0, -1.0, 0.5]]) * scale
        log_p = boltzmann_log_prob(q, 1.0)
        assert torch.isfinite(log_p).all()
        assert log_p[0, 0] == 0.0  # the argmax takes all the mass
        log_p = boltzmann_log_prob(q, 1e-6 * scale)  # |Q/T| up to 1e6 with a tiny temperature
        assert torch.isfinite(log_p).all()

    @pytest.mark.parametrize("temperature", [0.0, -1.0, float("nan"), float("inf")])
    def test_bad_float_temperature(self, temperature):
        with pytest.raises(ValueError, match="temperature"):
            boltzmann_log_prob(torch.zeros(2, 3), temperature)

    def test_bad_tensor_temperature_names_the_value(self):
        with pytest.raises(ValueError, match=r"-0\.5"):
            boltzmann_log_prob(torch.zeros(2, 3), torch.tensor([1.0, -0.5]))

    @pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
    def test_non_finite_values(self, bad):
        q = torch.zeros(2, 3)
        q[1, 2] = bad
        with pytest.raises(ValueError, match=r"non-finite value .* index \(1, 2\)"):
            boltzmann_log_prob(q, 1.0)

    def test_empty_mask_row(self):
        mask = torch.tensor([[True, False], [False, False]])
        with pytest.raises(ValueError, match=r"no legal action in row \(1,\)"):
            boltzmann_log_prob(torch.zeros(2, 2), 1.0, mask)

    def test_mask_width_mismatch(self):
        with pytest.raises(ValueError, match="3 actions"):
            boltzmann_log_prob(torch.zeros(2, 3), 1.0, torch.ones(2, 4, dtype=torch.bool))

    def test_temperature_shape_mismatch(self):
        with pytest.raises(ValueError, match="does not broadcast"):
            boltzmann_log_prob(torch.zeros(2, 3), torch.ones(5))


class TestEntropy:
    def test_uniform_and_masked(self):
        log_p = boltzmann_log_prob(torch.zeros(1, 4), 1.0, torch.tensor([[True, True, False, True]]))
        torch.testing.assert_close(policy_entropy(log_p), torch.tensor([math.log(3)]))
        torch.testing.assert_close(normalized_entropy(log_p), torch.tensor([1.0]))

    def test_single_legal_action_has_zero_entropy(self):
        log_p = boltzmann_log_prob(torch.zeros(1, 3), 1.0, torch.tensor([[False, True, False]]))
        assert policy_entropy(log_p).item() == 0.0
        assert normalized_entropy(log_p).item() == 0.0


class TestSigmoidSchedule:
    def test_value_at_threshold(self):
        for t_min, t_max, eta in [(1.0, 10.0, 0.0), (0.3, 5.0, 2.0), (4.0, 5.0, -1.0)]:
            schedule = SigmoidTemperatureSchedule(t_min, t_max, eta=eta)
            assert schedule(torch.tensor(eta)).item() == pytest.approx(max(t_min, t_max / 2))

    def test_formula_and_initial(self):
        schedule = SigmoidTemperatureSchedule(0.3, 5.0, slope=2.0, eta=1.0)
        g = torch.linspace(-5, 5, 11)
        expected = torch.clamp(5.0 / (1 + torch.exp(-2.0 * (g - 1.0))), min=0.3)
        torch.testing.assert_close(schedule(g), expected)
        # Algorithm 1 initialises T_ψ = max(T_min, T_max / (1 + exp(m·η))).
        assert schedule.initial == pytest.approx(max(0.3, 5.0 / (1 + math.exp(2.0 * 1.0))))

    def test_monotone_with_floor_and_ceiling(self):
        schedule = SigmoidTemperatureSchedule(1.0, 10.0)
        t = schedule(torch.linspace(-50, 50, 1001))
        assert (t[1:] >= t[:-1]).all()
        assert t.min().item() == 1.0
        assert t.max().item() <= 10.0
        assert (t[:100] == 1.0).all()  # the T_min floor

    @pytest.mark.parametrize(
        "kwargs, match",
        [
            ({"t_min": 0.0, "t_max": 1.0}, "t_min"),
            ({"t_min": 1.0, "t_max": -2.0}, "t_max"),
            ({"t_min": 2.0, "t_max": 1.0}, r"t_min=2.0 > t_max=1.0"),
            ({"t_min": 1.0, "t_max": 2.0, "slope": 0.0}, "slope"),
            ({"t_min": 1.0, "t_max": 2.0, "eta": float("nan")}, "eta"),
        ],
    )
    def test_bad_settings(self, kwargs, match):
        with pytest.raises(ValueError, match=match):
            SigmoidTemperatureSchedule(**kwargs)
