"""The intent temperature schedule of dynamic policy fusion (paper Eq. 6 and Algorithm 1)."""

from __future__ import annotations

import torch

from torchrl_fusion._checks import check_finite_float, check_positive_float

__all__ = ["ConstantTemperatureSchedule", "SigmoidTemperatureSchedule"]


class SigmoidTemperatureSchedule:
    """``T_ψ(g) = max(T_min, T_max / (1 + exp(-m · (g - η))))``.

    ``g`` is the accumulated shifted human-induced reward of the episode so far. The temperature
    grows with ``g``: once the agent has followed the intent policy enough (``g`` above ``η``), the
    intent policy flattens and the task policy dominates the fusion; while ``g`` is low, ``T_ψ``
    falls towards ``T_min`` and the intent policy sharpens. At ``g = η`` it equals
    ``max(T_min, T_max / 2)``; at an episode start (``g = 0``) it equals :meth:`initial`.

    Args:
        t_min (float): the floor ``T_min > 0``.
        t_max (float): the ceiling ``T_max >= T_min``.
        slope (float, optional): the sigmoid's slope ``m > 0``. Defaults to 1 (the paper's value).
        eta (float, optional): the accumulated-reward threshold ``η``. Defaults to 0.

    Examples:
        >>> schedule = SigmoidTemperatureSchedule(t_min=1.0, t_max=10.0)
        >>> schedule(torch.tensor([-10.0, 0.0, 10.0]))
        tensor([1.0000, 5.0000, 9.9995])
        >>> schedule.initial
        5.0
    """

    def __init__(self, t_min: float, t_max: float, slope: float = 1.0, eta: float = 0.0) -> None:
        self.t_min = check_positive_float(t_min, "t_min")
        self.t_max = check_positive_float(t_max, "t_max")
        if self.t_min > self.t_max:
            raise ValueError(f"t_min must not exceed t_max, got t_min={self.t_min} > t_max={self.t_max}.")
        self.slope = check_positive_float(slope, "slope")
        self.eta = check_finite_float(eta, "eta")

    def __call__(self, accumulated_reward: torch.Tensor) -> torch.Tensor:
        sigmoid = torch.sigmoid(self.slope * (accumulated_reward - self.eta))
        return (self.t_max * sigmoid).clamp_min(self.t_min)

    @property
    def initial(self) -> float:
        """The temperature at an episode start, ``g = 0``."""
        return float(self(torch.zeros((), dtype=torch.float64)))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(t_min={self.t_min}, t_max={self.t_max}, slope={self.slope}, eta={self.eta})"


class ConstantTemperatureSchedule:
    """``T_ψ(g) = T`` for every ``g``: static fusion's temperature, for a :class:`DynamicTemperature` that only
    tracks ``g`` (e.g. to plot it under static fusion, whose actor does not read ``T_ψ``).

    Args:
        temperature (float): ``T > 0``.

    Examples:
        >>> ConstantTemperatureSchedule(2.5)(torch.tensor([-1.0, 3.0]))
        tensor([2.5000, 2.5000])
    """

    def __init__(self, temperature: float) -> None:
        self.temperature = check_positive_float(temperature, "temperature")

    def __call__(self, accumulated_reward: torch.Tensor) -> torch.Tensor:
        return torch.full_like(accumulated_reward, self.temperature)

    @property
    def initial(self) -> float:
        return self.temperature

    def __repr__(self) -> str:
        return f"{type(self).__name__}(temperature={self.temperature})"
