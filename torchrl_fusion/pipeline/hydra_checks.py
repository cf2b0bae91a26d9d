"""Checking a recipe's command line before ``hydra.main`` runs it: the config composed as Hydra will compose it, and
what Hydra itself would call from its ``hydra`` node (callbacks, logging factories) checked without calling it."""

from __future__ import annotations

from torchrl_fusion.pipeline.config import CONFIG_SEARCH_PATH, ConfigError, PipelineConfig

__all__ = ["check_hydra_command"]


def _checked_values(node):
    """The ``_target_``, ``()`` and ``class`` entries of a composed Hydra node, each resolved, in the node's shape
    (nothing else is resolved: Hydra's own interpolations, ``${hydra:runtime...}``, are only set once it runs)."""
    from omegaconf import DictConfig, ListConfig

    if isinstance(node, ListConfig):
        return [_checked_values(node._get_node(i)) for i in range(len(node))]
    if not isinstance(node, DictConfig) or node._is_none():
        return None
    values = {}
    for key in node.keys():
        if key in ("_target_", "()", "class"):
            try:
                values[key] = node[key]
            except Exception as err:  # an interpolation that does not resolve
                raise ConfigError(f"{node._get_full_key(key)}: cannot be resolved to check it ({err}).") from None
        else:
            values[key] = _checked_values(node._get_node(key))
    return values


def check_hydra_command(
    argv, config_name: str, calling_file: str, config_path: str = CONFIG_SEARCH_PATH, schema: type = PipelineConfig
) -> None:
    """Composes the config as ``hydra.main`` will (its argument parser, config search path, ``--config-dir`` and run
    mode, as ``hydra._internal.utils._run_hydra`` does in hydra-core 1.3) and checks what Hydra would call from its
    ``hydra`` node. A config Hydra cannot compose (an override that does not parse or merge, a missing config) is
    refused here in one line, as :func:`~torchrl_fusion.pipeline.load_config` refuses it (an unknown key with the
    nearest keys of ``schema``, the config's dataclass)."""
    import os

    import yaml
    from hydra._internal.hydra import Hydra
    from hydra._internal.utils import create_automatic_config_search_path, get_args_parser
    from hydra.core.config_search_path import SearchPathQuery
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from hydra.types import RunMode
    from omegaconf.errors import OmegaConfBaseException

    from torchrl_fusion.pipeline.config import composition_error
    from torchrl_fusion.pipeline.targets import check_hydra_node

    try:
        args = get_args_parser().parse_args(argv)
    except SystemExit:  # hydra.main prints its own usage error
        return
    search_path = create_automatic_config_search_path(calling_file, None, args.config_path or config_path)
    if args.config_dir is not None:
        search_path.prepend("command-line", f"file://{os.path.abspath(args.config_dir)}", SearchPathQuery("schema"))
    GlobalHydra.instance().clear()
    try:
        composed = Hydra.create_main_hydra2(task_name="check", config_search_path=search_path).compose_config(
            config_name=args.config_name or config_name,
            overrides=args.overrides,
            run_mode=RunMode.MULTIRUN if args.multirun else RunMode.RUN,
            with_log_configuration=False,
        )
    except (OmegaConfBaseException, HydraException, yaml.YAMLError) as err:  # hydra.main: several lines or a traceback
        raise composition_error(err, schema) from None
    finally:
        GlobalHydra.instance().clear()
    check_hydra_node(
        {
            section: _checked_values(composed.hydra._get_node(section))
            for section in ("callbacks", "job_logging", "hydra_logging")
            if section in composed.hydra
        }
    )
