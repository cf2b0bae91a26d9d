"""The VAE loss: reconstruction + KL divergence."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from torchrl_fusion._checks import check_finite_float

__all__ = ["VAELoss"]


class VAELoss(LossModule):
    """``loss_reconstruction + loss_kl`` for a :class:`~torchrl_fusion.modules.VAE`.

    - ``loss_reconstruction``: binary cross-entropy (``"bce"``, default) or squared error (``"mse"``)
      summed over the pixels of a frame, averaged over frames;
    - ``loss_kl = kl_weight · KL(q(z|x) ‖ N(0, I))``, summed over latent dimensions, averaged over frames.

    Also reports ``mse`` (the per-pixel squared error, detached) for monitoring.

    Args:
        vae (VAE): the model.

    Keyword Args:
        reconstruction (str, optional): ``"bce"`` or ``"mse"``. Defaults to ``"bce"``.
        kl_weight (float, optional): weight of the KL term. Defaults to 1.

    Examples:
        >>> from torchrl_fusion.modules import VAE
        >>> loss = VAELoss(VAE())
        >>> out = loss(TensorDict({"pixels": torch.rand(4, 1, 40, 40)}, [4]))
        >>> sorted(out.keys())
        ['loss_kl', 'loss_reconstruction', 'mse']
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys.

        Attributes:
            pixels: frames ``[*batch, 1, 40, 40]`` with values in ``[0, 1]``.
        """

        pixels: NestedKey = "pixels"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss_reconstruction", "loss_kl", "mse"]

    def __init__(self, vae, *, reconstruction: str = "bce", kl_weight: float = 1.0) -> None:
        super().__init__()
        if reconstruction not in ("bce", "mse"):
            raise ValueError(f"reconstruction must be 'bce' or 'mse', got {reconstruction!r}.")
        self.vae = vae
        self.reconstruction = reconstruction
        self.kl_weight = check_finite_float(kl_weight, "kl_weight")

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    @property
    def in_keys(self):
        return [self.tensor_keys.pixels]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        frames = tensordict.get(self.tensor_keys.pixels)
        frames = frames.reshape(-1, *frames.shape[-3:]).to(torch.get_default_dtype())
        if frames.shape[0] == 0:
            raise ValueError("VAELoss got an empty batch of frames.")
        reconstruction, mean, log_var = self.vae(frames)
        if self.reconstruction == "bce":
            per_pixel = torch.nn.functional.binary_cross_entropy(reconstruction, frames, reduction="none")
        else:
            per_pixel = (reconstruction - frames).square()
        loss_reconstruction = per_pixel.flatten(1).sum(-1).mean()
        kl = -0.5 * (1 + log_var - mean.square() - log_var.exp()).sum(-1).mean()
        return TensorDict(
            {
                "loss_reconstruction": loss_reconstruction,
                "loss_kl": self.kl_weight * kl,
                "mse": (reconstruction - frames).square().mean().detach(),
            },
            batch_size=[],
        )
