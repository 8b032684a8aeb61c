"""Meta-World (metaworld 3.1.1) as a benchmark: its scenes, scripted experts and success checks.

Optional: `metaworld` pins mujoco==3.3.0, so it is installed beside the project's MuJoCo without
its dependencies (`./run` does this; by hand see `INSTALL`). Nothing of Meta-World is copied into
this repository: its MJCF assets are read from the installed package.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

from tcidm_core.errors import MissingDependencyError

INSTALL = 'pip install --no-deps "metaworld==3.1.1" && pip install -e ".[metaworld]"'
"""How to install Meta-World beside this project's MuJoCo (it pins mujoco==3.3.0)."""


def available() -> bool:
    """Whether `metaworld` (and `gymnasium`) can be imported."""
    return all(importlib.util.find_spec(m) is not None for m in ("metaworld", "gymnasium"))


def require() -> ModuleType:
    """The `metaworld` module with the MuJoCo 4 shim installed, or a `MissingDependencyError`."""
    if not available():
        raise MissingDependencyError(f"Meta-World is not installed; install it with: {INSTALL}")
    from tcidm_core.metaworld.compat import install_shim

    install_shim()
    import metaworld

    return metaworld


def assets_dir() -> Path:
    """The installed package's MJCF asset folder (`metaworld/assets`)."""
    spec = importlib.util.find_spec("metaworld")
    if spec is None or not spec.submodule_search_locations:
        raise MissingDependencyError(f"Meta-World is not installed; install it with: {INSTALL}")
    return Path(next(iter(spec.submodule_search_locations))) / "assets"
