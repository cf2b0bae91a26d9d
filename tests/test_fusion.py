import pytest
import torch

from torchrl_fusion.modules import (
    FUSION_OPERATORS,
    FusionOperator,
    boltzmann_log_prob,
    make_fusion_operator,
    register_fusion_operator,
)

ALL_OPERATORS = ["geometric", "product", "mixture", "entropy_threshold", "entropy_weighted", "task", "intent"]


def kl(log_p, log_q):
    """KL(p || q) over the last dimension, ignoring zero-probability actions of p."""
    p = log_p.exp()
    terms = torch.where(p > 0, p * (log_p - log_q), torch.zeros_like(p))
    return terms.sum(-1)


def random_mask(batch, num_actions, generator):
    mask = torch.rand(batch, num_actions, generator=generator) > 0.4
    mask[torch.arange(batch), torch.randint(num_actions, (batch,), generator=generator)] = True
    return mask


def test_each_registered_name_builds_its_own_operator():
    """Every name builds an operator of its registered class, and no two names fuse alike (a name wired to another
    operator's class, or an operator that ignores one input, fails here)."""
    g = torch.Generator().manual_seed(0)
    mask = random_mask(256, 5, g)
    task = boltzmann_log_prob(torch.randn(256, 5, generator=g) * 2, 0.5, mask)
    intent = boltzmann_log_prob(torch.randn(256, 5, generator=g) * 2, 0.5, mask)
    fused = {}
    for name in ALL_OPERATORS:
        operator = make_fusion_operator(name)
        assert type(operator) is FUSION_OPERATORS[name]
        fused[name] = operator(task, intent, mask)
        torch.testing.assert_close(fused[name].exp().sum(-1), torch.ones(256))
    for i, a in enumerate(ALL_OPERATORS):
        for b in ALL_OPERATORS[i + 1 :]:
            assert not torch.allclose(fused[a], fused[b]), f"{a} and {b} fuse identically"
    torch.testing.assert_close(fused["task"], task)
    torch.testing.assert_close(fused["intent"], intent)


@pytest.mark.parametrize("masked", [False, True])
def test_lemma1_geometric_fusion_of_identical_policies_is_the_policy(masked):
    g = torch.Generator().manual_seed(0)
    q = torch.randn(512, 5, generator=g) * 3
    temperature = torch.rand(512, generator=g) * 2 + 0.05
    mask = random_mask(512, 5, g) if masked else None
    log_p = boltzmann_log_prob(q, temperature, mask)
    fused = make_fusion_operator("geometric")(log_p, log_p, mask)
    divergence = kl(log_p, fused)
    assert divergence.abs().max() < 1e-6
    torch.testing.assert_close(fused.exp(), log_p.exp())


@pytest.mark.parametrize("masked", [False, True])
def test_lemma2_product_of_identical_non_uniform_policies_differs(masked):
    g = torch.Generator().manual_seed(1)
    q = torch.randn(512, 5, generator=g, dtype=torch.float64)
    mask = random_mask(512, 5, g) if masked else None
    if mask is not None:
        mask[:, :2] = True  # at least two legal actions, so the masked policy is not a point mass
    log_p = boltzmann_log_prob(q, 1.0, mask)
    fused = make_fusion_operator("product")(log_p, log_p, mask)
    assert (kl(log_p, fused) > 1e-8).all()
    # ... and a uniform policy is the one exception (Jensen's equality case).
    uniform = boltzmann_log_prob(torch.zeros(4, 5), 1.0)
    assert kl(uniform, make_fusion_operator("product")(uniform, uniform)).abs().max() < 1e-6


def theorem1_bound(q, q_prime, t_phi, t_psi, q_star):
    """The right-hand side of Theorem 1, with ε and δ the tightest admissible values."""
    eps = (q - q_prime).abs().amax(-1)
    delta = (t_psi - t_phi).abs()
    pi_phi = boltzmann_log_prob(q, t_phi)
    pi_psi = boltzmann_log_prob(q_prime, t_psi)
    log_z = torch.logsumexp(0.5 * (pi_phi + pi_psi), -1)  # π_f = sqrt(π_φ π_ψ) / Z
    log_zeta = torch.logsumexp(q_prime / t_psi.unsqueeze(-1), -1) - torch.logsumexp(q / t_phi.unsqueeze(-1), -1)
    return log_z + 0.5 * (q_star * delta + eps * t_phi) / (t_phi * t_psi) + 0.5 * log_zeta


def test_theorem1_bound_holds_on_random_inputs():
    g = torch.Generator().manual_seed(2)
    n = 4096
    # The proof bounds Σ π_φ Q (T_ψ − T_φ) by Q*·δ, which needs Q ≥ 0 (rewards in [0, 1] as in the paper).
    q = torch.rand(n, 4, generator=g, dtype=torch.float64) * 5
    q_prime = q + (torch.rand(n, 4, generator=g, dtype=torch.float64) - 0.5) * 4
    t_phi = torch.rand(n, generator=g, dtype=torch.float64) * 2 + 0.1
    t_psi = torch.rand(n, generator=g, dtype=torch.float64) * 5 + 0.1
    pi_phi = boltzmann_log_prob(q, t_phi)
    fused = make_fusion_operator("geometric")(pi_phi, boltzmann_log_prob(q_prime, t_psi))
    divergence = kl(pi_phi, fused)
    bound = theorem1_bound(q, q_prime, t_phi, t_psi, q.amax(-1))
    assert (divergence <= bound + 1e-9).all()
    # For Q of either sign the same argument holds with Q* = max_a |Q(s, a)|.
    q_signed = q - 2.5
    q_prime_signed = q_prime - 2.5
    pi_phi = boltzmann_log_prob(q_signed, t_phi)
    fused = make_fusion_operator("geometric")(pi_phi, boltzmann_log_prob(q_prime_signed, t_psi))
    bound = theorem1_bound(q_signed, q_prime_signed, t_phi, t_psi, q_signed.abs().amax(-1))
    assert (kl(pi_phi, fused) <= bound + 1e-9).all()


# A hand-worked example: π_φ = (0.5, 0.3, 0.2), π_ψ = (0.1, 0.6, 0.3).
PI_PHI = torch.tensor([[0.5, 0.3, 0.2]])
PI_PSI = torch.tensor([[0.1, 0.6, 0.3]])
# H(π_φ) = 1.02965 nats, H(π_ψ) = 0.89794 nats; divided by log 3: 0.93723 and 0.81735.
HAND_WORKED = {
    # (0.05, 0.18, 0.06) / 0.29
    "product": [0.172414, 0.620690, 0.206897],
    # (0.6, 0.9, 0.5) / 2
    "mixture": [0.30, 0.45, 0.25],
    # sqrt(0.05, 0.18, 0.06) = (0.223607, 0.424264, 0.244949), / 0.892820
    "geometric": [0.250450, 0.475197, 0.274355],
    # H(π_ψ) = 0.898 < H(π_φ) + 0.05 = 1.080: follow the intent policy.
    "entropy_threshold": [0.1, 0.6, 0.3],
    # H* = 0.81735: 0.81735 · π_φ + 0.18265 · π_ψ
    "entropy_weighted": [0.426940, 0.354794, 0.218265],
}


@pytest.mark.parametrize("name", sorted(HAND_WORKED))
def test_sestini_operators_hand_worked(name):
    fused = make_fusion_operator(name)(PI_PHI.log(), PI_PSI.log()).exp()
    torch.testing.assert_close(fused, torch.tensor([HAND_WORKED[name]]), atol=1e-5, rtol=0)


def test_entropy_threshold_follows_task_when_intent_is_flatter():
    # Swapped: H(π_ψ) = 1.030 ≥ H(π_φ) + ε = 0.948, so the task policy is followed.
    fused = make_fusion_operator("entropy_threshold", epsilon=0.05)(PI_PSI.log(), PI_PHI.log()).exp()
    torch.testing.assert_close(fused, PI_PSI)
    # A large margin flips the decision.
    fused = make_fusion_operator("entropy_threshold", epsilon=0.2)(PI_PSI.log(), PI_PHI.log()).exp()
    torch.testing.assert_close(fused, PI_PHI)


@pytest.mark.parametrize("name", ALL_OPERATORS)
def test_operators_normalise_and_respect_masks(name):
    g = torch.Generator().manual_seed(3)
    mask = random_mask(256, 5, g)
    task = boltzmann_log_prob(torch.randn(256, 5, generator=g), 0.5, mask)
    intent = boltzmann_log_prob(torch.randn(256, 5, generator=g), 2.0, mask)
    fused = make_fusion_operator(name)(task, intent, mask)
    p = fused.exp()
    torch.testing.assert_close(p.sum(-1), torch.ones(256))
    assert (p[~mask] == 0).all()
    assert not torch.isnan(fused).any()
    assert mask.gather(-1, fused.argmax(-1, keepdim=True)).all()


def test_operators_are_batch_first_over_any_batch_shape():
    task = boltzmann_log_prob(torch.randn(2, 3, 4), 1.0)
    intent = boltzmann_log_prob(torch.randn(2, 3, 4), 1.0)
    for name in ALL_OPERATORS:
        assert make_fusion_operator(name)(task, intent).shape == (2, 3, 4)


def test_user_operator_registers_by_name():
    @register_fusion_operator("test_weighted_geometric")
    class WeightedGeometric(FusionOperator):
        def __init__(self, weight=0.5):
            super().__init__()
            self.weight = weight

        def fuse(self, task_log_prob, intent_log_prob):
            return self.weight * task_log_prob + (1 - self.weight) * intent_log_prob

    try:
        op = make_fusion_operator("test_weighted_geometric", weight=1.0)
        fused = op(PI_PHI.log(), PI_PSI.log()).exp()
        torch.testing.assert_close(fused, PI_PHI)
        with pytest.raises(ValueError, match="already registered"):
            register_fusion_operator("geometric")(WeightedGeometric)
    finally:
        FUSION_OPERATORS.pop("test_weighted_geometric")


def test_unknown_operator_lists_the_registered_ones():
    with pytest.raises(ValueError, match=r"unknown fusion operator 'nope'.*geometric"):
        make_fusion_operator("nope")


def test_shape_mismatch():
    with pytest.raises(ValueError, match="same shape"):
        make_fusion_operator("geometric")(torch.zeros(2, 3), torch.zeros(2, 4))
