"""
Default parameters of the package: the ``config/*.yaml`` parameter files.

The nodes load these files with ``--ros-args --params-file``; ``smnac sim`` reads the same files
through :func:`load_params`, so the offline loop and the ROS graph use one set of defaults.
"""

from __future__ import annotations

from pathlib import Path
import sys
from typing import Any

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.core.smnac.config import settings
import yaml

__all__ = ['config_dir', 'config_file', 'load_params', 'smnac_config']

PACKAGE = 'smnac_ros'


def config_dir() -> Path:
    """Return the folder of the installed ``config/*.yaml`` (source tree, pip or colcon)."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'config',                     # source checkout
                  Path(sys.prefix) / 'share' / PACKAGE / 'config']  # pip install
    try:  # colcon workspace or apt install: the ament index
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(PACKAGE)) / 'config')
    except Exception:  # noqa: BLE001 - no ament index, or the package is not registered
        pass
    for c in candidates:
        if (c / 'smnac_controller.yaml').is_file():
            return c
    raise ConfigError(
        'cannot find the smnac_ros config files (looked in '
        + ', '.join(str(c) for c in candidates) + '); is the package installed?')


def config_file(node: str) -> Path:
    """Return the path of ``config/<node>.yaml``."""
    return config_dir() / f'{node}.yaml'


def load_params(node: str, path: str | Path | None = None) -> dict[str, Any]:
    """
    Return the ``ros__parameters`` of ``node`` in a ROS 2 parameter file.

    ``path`` defaults to the package's ``config/<node>.yaml``; wildcard sections (``/**``)
    apply too, the node's own section overrides them.
    """
    path = Path(path) if path else config_file(node)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f'{path}: no such parameter file') from None
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f'{path}: not a readable YAML parameter file ({exc})') from None
    if not isinstance(doc, dict):
        raise ConfigError(f'{path}: a parameter file maps node names to ros__parameters')
    params: dict[str, Any] = {}
    for key in ('/**', '**', node, '/' + node):
        section = doc.get(key)
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            params.update(section['ros__parameters'])
    return params


def smnac_config(params: dict[str, Any]) -> SmnacConfig:
    """Build a :class:`SmnacConfig` from ``smnac_controller`` parameters (others ignored)."""
    known = set(settings()) | {m.name for m in settings().values()}
    return SmnacConfig.from_dict({k: v for k, v in params.items() if k in known})
