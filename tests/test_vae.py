import pytest
import torch
from tensordict import TensorDict

from torchrl_fusion.modules import VAE
from torchrl_fusion.objectives import VAE_PAPER, VAELoss, make_optimizer, optimisation_step


def squares(n, generator):
    """40×40 frames with two 4×4 squares (an agent and a target) on a black background."""
    frames = torch.zeros(n, 1, 40, 40)
    corners = torch.randint(0, 10, (n, 4), generator=generator) * 4
    for i, (ay, ax, ty, tx) in enumerate(corners.tolist()):
        frames[i, 0, ay : ay + 4, ax : ax + 4] = 1.0
        frames[i, 0, ty : ty + 4, tx : tx + 4] = 0.5
    return frames


def test_architecture_shapes():
    vae = VAE()
    convs = [m for m in vae.encoder if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size[0], c.stride[0], c.padding[0]) for c in convs] == [
        (1, 16, 3, 2, 0),
        (16, 32, 3, 2, 0),
        (32, 64, 3, 1, 0),
        (64, 128, 3, 1, 0),
        (128, 256, 3, 1, 1),
    ]
    x = torch.rand(2, 1, 40, 40)
    assert vae.encoder[: 2 * len(convs)](x).shape == (2, 256, 5, 5)
    reconstruction, mean, log_var = vae(x)
    assert reconstruction.shape == x.shape and mean.shape == log_var.shape == (2, 16)
    assert vae.mean_encoder(freeze=False)(x).shape == (2, 16)


@pytest.mark.slow
def test_reconstruction_error_falls_tenfold():
    torch.manual_seed(0)
    generator = torch.Generator().manual_seed(0)
    vae = VAE()
    loss = VAELoss(vae)
    held_out = TensorDict(pixels=squares(64, generator), batch_size=[64])
    with torch.no_grad():
        initial = loss(held_out)["mse"].item()
    optimizer = make_optimizer(vae.parameters(), VAE_PAPER)
    for _ in range(40):
        optimisation_step(loss, TensorDict(pixels=squares(64, generator), batch_size=[64]), optimizer, VAE_PAPER)
    with torch.no_grad():
        final = loss(held_out)["mse"].item()
    assert final <= initial / 10


def test_bad_input():
    with pytest.raises(ValueError, match=r"\[N, 1, 40, 40\], got \(2, 1, 32, 32\)"):
        VAE().encode(torch.rand(2, 1, 32, 32))
    with pytest.raises(ValueError, match="reconstruction"):
        VAELoss(VAE(), reconstruction="l1")
