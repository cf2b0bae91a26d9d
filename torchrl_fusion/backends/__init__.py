"""Where units of work run: :class:`LocalBackend` (this process) or :class:`RayBackend` (Ray tasks, local or a cluster).

A stage that has many independent pieces (an evaluation: one per method and seed; a reproduction: the training
stages of every run, then the evaluations) describes them as :class:`WorkUnit` s and hands them to a backend; the
driver alone writes what the units return, so both backends leave the same files.
"""

from torchrl_fusion.backends.base import LocalBackend, UnitFailed, WorkUnit, call_unit, check_units
from torchrl_fusion.backends.ray_backend import RayBackend

__all__ = ["LocalBackend", "RayBackend", "UnitFailed", "WorkUnit", "call_unit", "check_units", "make_backend"]


def make_backend(section: dict | None = None, log=print):
    """The backend a config's ``backend`` section names (``None``: local).

    Examples:
        >>> make_backend({"name": "local"}).describe()
        'local (this process)'
    """
    section = dict(section or {})
    name = section.pop("name", "local")
    if name == "local":
        return LocalBackend()
    if name == "ray":
        return RayBackend(
            address=section.get("address"),
            num_cpus=section.get("num_cpus"),
            max_retries=section.get("max_retries", 3),
            threads=section.get("threads"),
            log=log,
        )
    raise ValueError(f"backend.name = {name!r}: choose local or ray.")
