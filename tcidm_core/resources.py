"""Files shipped inside a package (its TOML, MJCF, weights), found through `importlib.resources`.

Plugins and the core locate their data by package name, never by walking up from a source file,
so that the same code works from a source checkout, an editable install and a wheel
(`docs/design.md §5`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from tcidm_core.errors import MissingFileError


def package_path(package: str, name: str) -> Path:
    """The file-system path of `name` ('/'-separated) inside the importable `package`; the file
    need not exist (optional data such as trained weights).

    MuJoCo, TOML and safetensors readers need a real file: a package imported from a zip archive
    is rejected with `MissingFileError`.
    """
    try:
        resource = resources.files(package).joinpath(*name.split("/"))
    except ModuleNotFoundError:
        raise MissingFileError(
            f"package {package!r} is not importable (looking for {name})"
        ) from None
    if not isinstance(resource, Path):
        raise MissingFileError(
            f"{package}/{name} is not on the file system ({type(resource).__name__}); "
            "install the package unzipped"
        )
    return resource


def package_file(package: str, name: str) -> Path:
    """`package_path`, checked to be an existing file (else `MissingFileError`)."""
    resource = package_path(package, name)
    if not resource.is_file():
        raise MissingFileError(
            f"package {package!r} holds no file {name!r} (looked at {resource}); "
            "is its package data installed?"
        )
    return resource
