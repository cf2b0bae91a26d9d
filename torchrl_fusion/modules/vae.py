"""The VAE that compresses 40×40 grayscale frames for the intent model (paper appendix C)."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["VAE", "VAEMeanEncoder"]

# (in, out, kernel, stride, padding) from the paper's encoder and decoder tables.
ENCODER_LAYERS = [(1, 16, 3, 2, 0), (16, 32, 3, 2, 0), (32, 64, 3, 1, 0), (64, 128, 3, 1, 0), (128, 256, 3, 1, 1)]
DECODER_LAYERS = [(256, 128, 3, 1, 1), (128, 64, 3, 1, 0), (64, 32, 3, 2, 0), (32, 16, 5, 1, 0), (16, 1, 4, 2, 0)]
FRAME_SIZE = 40
ENCODED_SHAPE = (256, 5, 5)  # what the five convolutions make of a 1×40×40 frame


class VAE(nn.Module):
    """Convolutional VAE for ``1×40×40`` frames in ``[0, 1]``.

    Encoder: five convolutions (16/32/64/128/256 channels, kernel 3, strides 2/2/1/1/1, padding
    0/0/0/0/1, ReLU) to ``256×5×5``, a linear layer to 512 (ReLU), and two linear heads to the
    latent mean and log-variance (16). Decoder: linear 16 → 512 → 6400 (ReLU), reshaped to
    ``256×5×5``, then five transposed convolutions (128/64/32/16/1 channels, kernels 3/3/3/5/4,
    strides 1/1/2/1/2, padding 1/0/0/0/0; ReLU between, sigmoid at the end) back to ``1×40×40``.

    Args:
        latent_dim (int, optional): latent size. Defaults to 16.
        hidden_dim (int, optional): the fully connected layer. Defaults to 512.

    Examples:
        >>> vae = VAE()
        >>> reconstruction, mean, log_var = vae(torch.rand(8, 1, 40, 40))
        >>> reconstruction.shape, mean.shape
        (torch.Size([8, 1, 40, 40]), torch.Size([8, 16]))
    """

    def __init__(self, latent_dim: int = 16, hidden_dim: int = 512) -> None:
        super().__init__()
        self.latent_dim = int(latent_dim)
        encoder: list[nn.Module] = []
        for c_in, c_out, k, s, p in ENCODER_LAYERS:
            encoder += [nn.Conv2d(c_in, c_out, k, s, p), nn.ReLU()]
        flat = ENCODED_SHAPE[0] * ENCODED_SHAPE[1] * ENCODED_SHAPE[2]
        self.encoder = nn.Sequential(*encoder, nn.Flatten(), nn.Linear(flat, hidden_dim), nn.ReLU())
        self.to_mean = nn.Linear(hidden_dim, latent_dim)
        self.to_log_var = nn.Linear(hidden_dim, latent_dim)
        decoder: list[nn.Module] = [
            nn.Linear(latent_dim, hidden_dim),
            nn.ReLU(),
            nn.Linear(hidden_dim, flat),
            nn.ReLU(),
        ]
        decoder.append(nn.Unflatten(-1, ENCODED_SHAPE))
        for i, (c_in, c_out, k, s, p) in enumerate(DECODER_LAYERS):
            decoder.append(nn.ConvTranspose2d(c_in, c_out, k, s, p))
            decoder.append(nn.ReLU() if i < len(DECODER_LAYERS) - 1 else nn.Sigmoid())
        self.decoder = nn.Sequential(*decoder)

    @staticmethod
    def _check_frames(frames: torch.Tensor) -> None:
        if frames.ndim != 4 or tuple(frames.shape[1:]) != (1, FRAME_SIZE, FRAME_SIZE):
            raise ValueError(f"the VAE expects frames of shape [N, 1, 40, 40], got {tuple(frames.shape)}.")

    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Latent mean and log-variance of ``[N, 1, 40, 40]`` frames."""
        self._check_frames(frames)
        hidden = self.encoder(frames)
        return self.to_mean(hidden), self.to_log_var(hidden)

    def decode(self, latent: torch.Tensor) -> torch.Tensor:
        return self.decoder(latent)

    def forward(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(reconstruction, mean, log_var)``, sampling the latent by reparameterisation."""
        mean, log_var = self.encode(frames)
        latent = mean + torch.randn_like(mean) * torch.exp(0.5 * log_var)
        return self.decode(latent), mean, log_var

    def mean_encoder(self, freeze: bool = True) -> VAEMeanEncoder:
        """The encoder's latent mean as a state featuriser (e.g. ``IntentLSTM(feature_extractor=...)``)."""
        return VAEMeanEncoder(self, freeze=freeze)


class VAEMeanEncoder(nn.Module):
    """Maps ``[N, 1, 40, 40]`` frames to the VAE's latent mean ``[N, latent_dim]``.

    With ``freeze=True`` (default) the VAE's parameters are not trained further by whoever uses
    this featuriser, as in the paper where the VAE is pretrained.
    """

    def __init__(self, vae: VAE, freeze: bool = True) -> None:
        super().__init__()
        self.vae = vae
        self.freeze = freeze
        if freeze:
            for parameter in vae.parameters():
                parameter.requires_grad_(False)

    @property
    def out_features(self) -> int:
        return self.vae.latent_dim

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        if self.freeze:
            with torch.no_grad():
                return self.vae.encode(frames)[0]
        return self.vae.encode(frames)[0]
