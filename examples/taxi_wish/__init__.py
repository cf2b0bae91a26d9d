"""Taxi with a wish the DQN does not satisfy: keep out of the middle row, the map's one road without walls."""

from taxi_wish.registration import taxi

__all__ = ["taxi"]
