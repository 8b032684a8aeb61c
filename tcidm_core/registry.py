"""Plugin discovery through the `tcidm` entry-point group, with isolation of broken plugins.

Built-in plugins are ordinary entry points of the tcidm distribution: nothing is special-cased.
Environment: `TCIDM_PLUGINS=a,b` loads only those plugins; `TCIDM_STRICT_PLUGINS=1` makes any
plugin failure fatal (as does `strict=True` / `tcidm --strict`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Literal

import pluggy

from tcidm_core import hookspecs
from tcidm_core.errors import ConfigError, PluginLoadError, UnknownEmbodimentError

if TYPE_CHECKING:
    from tcidm_core.config import EmbodimentConfig
    from tcidm_core.embodiment import Embodiment

ENTRY_POINT_GROUP = "tcidm"
ENV_ONLY = "TCIDM_PLUGINS"
ENV_STRICT = "TCIDM_STRICT_PLUGINS"
HOOKS = {
    "tcidm_register_embodiments": "embodiment",
    "tcidm_register_effector_heads": "effector_head",
    "tcidm_register_perception_backends": "perception_backend",
    "tcidm_register_executors": "executor",
    "tcidm_register_ik_backends": "ik_backend",
    "tcidm_register_retargeters": "retargeter",
    "tcidm_register_benchmarks": "benchmark",
}


@dataclass(frozen=True)
class EmbodimentEntry:
    """A robot a plugin offers: `factory(config)` builds it; `config_path` is its default TOML."""

    name: str
    factory: Callable[[EmbodimentConfig], Embodiment]
    config_path: Path
    description: str = ""
    tables: Mapping[str, type] = field(default_factory=dict)
    """Schemas (typed dataclasses, `tcidm_core.schema`) of the plugin's own config tables:
    `mount`, `model`, and `effector` for its own `[effector]` keys; checked at `create()`."""


@dataclass(frozen=True)
class ComponentEntry:
    """An effector head, perception backend, executor, retargeter or benchmark: `factory(...)`
    builds or runs it (the hook's docstring, `tcidm_core.hookspecs`, gives its arguments)."""

    name: str
    factory: Callable[..., Any]
    description: str = ""


@dataclass(frozen=True)
class IKBackendEntry(ComponentEntry):
    """An IK backend: `factory(embodiment)` returns an `IKBackend` solving for one TCP frame per
    arm, named by the arm's MJCF site (`frames="site"`) or its URDF link (`frames="link"`)."""

    frames: Literal["site", "link"] = "site"


@dataclass
class PluginRecord:
    """What `tcidm plugins` reports for one entry point."""

    name: str
    target: str
    distribution: str | None
    version: str | None
    registered: list[str] = field(default_factory=list)
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "module": self.target,
            "distribution": self.distribution,
            "version": self.version,
            "registered": self.registered,
            "error": self.error,
        }


@dataclass
class Registry:
    plugins: list[PluginRecord]
    embodiments: dict[str, EmbodimentEntry]
    effector_heads: dict[str, ComponentEntry]
    perception_backends: dict[str, ComponentEntry]
    executors: dict[str, ComponentEntry] = field(default_factory=dict)
    ik_backends: dict[str, IKBackendEntry] = field(default_factory=dict)
    retargeters: dict[str, ComponentEntry] = field(default_factory=dict)
    benchmarks: dict[str, ComponentEntry] = field(default_factory=dict)

    def create(
        self, name: str, config_path: Path | None = None, overrides: list[str] | None = None
    ) -> Embodiment:
        """Build embodiment `name` from its default TOML (or `config_path`) plus `--set` overrides."""
        from tcidm_core.config import check_plugin_tables, load_config

        entry = self.embodiment(name)
        config = load_config(config_path or entry.config_path, overrides)
        if config.name != name:
            raise ConfigError(
                f"config {config.path} is for embodiment {config.name!r}, not {name!r}"
            )
        check_plugin_tables(config, entry.tables)
        self.ik_backend(config.ik.backend)
        config = dataclasses.replace(self._with_aperture_source(config), registry=self)
        return entry.factory(config)

    def _with_aperture_source(self, config: EmbodimentConfig) -> EmbodimentConfig:
        """`config` with the registered aperture source its `[effector].source` names, if any."""
        from tcidm_core.heads.config import SOURCES

        if config.effector_head != "gripper":
            return config
        source = config.gripper_head.source
        if source in SOURCES:
            return config
        if source not in self.effector_heads:
            valid = [*SOURCES, *sorted(self.effector_heads)]
            raise ConfigError(f"[effector].source: {source!r} is not valid; valid: {valid}")
        return dataclasses.replace(config, aperture_source=self.effector_heads[source].factory())

    def executor(self, name: str) -> ComponentEntry:
        """The executor registered as `name`, else a `ConfigError` listing the valid ones."""
        try:
            return self.executors[name]
        except KeyError:
            valid = sorted(self.executors) or ["(none loaded)"]
            raise ConfigError(f"--executor: {name!r} is not an executor; valid: {valid}") from None

    def ik_backend(self, name: str) -> IKBackendEntry:
        """The IK backend registered as `name` (`[ik] backend`), else a `ConfigError` listing
        the registered ones."""
        return _lookup(self.ik_backends, name, "[ik].backend", "an IK backend")

    def retargeter(self, name: str) -> ComponentEntry:
        """The hand retargeter registered as `name` (`[effector] retargeter`), else a
        `ConfigError` listing the registered ones."""
        return _lookup(self.retargeters, name, "[effector].retargeter", "a retargeter")

    def benchmark(self, name: str) -> ComponentEntry:
        """The benchmark registered as `name` (`tcidm bench NAME`), else a `ConfigError` listing
        the registered ones."""
        return _lookup(self.benchmarks, name, "tcidm bench", "a benchmark")

    def embodiment(self, name: str) -> EmbodimentEntry:
        try:
            return self.embodiments[name]
        except KeyError:
            available = sorted(self.embodiments) or ["(none loaded)"]
            broken = [f"{r.name!r} ({r.error})" for r in self.plugins if r.error is not None]
            hint = f"; plugins that failed to load: {'; '.join(broken)}" if broken else ""
            raise UnknownEmbodimentError(
                f"unknown embodiment {name!r}; available: {', '.join(available)}{hint}"
            ) from None


def _lookup(table: Mapping[str, Any], name: str, key: str, what: str) -> Any:
    try:
        return table[name]
    except KeyError:
        valid = sorted(table) or [f"(none loaded; is {ENV_ONLY} leaving out the plugin?)"]
        raise ConfigError(f"{key}: {name!r} is not {what}; valid: {valid}") from None


@functools.cache
def installed_registry() -> Registry:
    """The registry of the installed plugins, loaded once: what an embodiment built without
    `Registry.create` (directly from its config) looks its components up in."""
    return load_registry()


def _strict_from_env() -> bool:
    return os.environ.get(ENV_STRICT, "").strip().lower() in ("1", "true", "yes", "on")


def _only_from_env() -> set[str] | None:
    value = os.environ.get(ENV_ONLY)
    if value is None or not value.strip():
        return None
    return {v.strip() for v in value.split(",") if v.strip()}


def _one_line(exc: BaseException) -> str:
    frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" ({Path(frame.filename).name}:{frame.lineno})" if frame else ""
    return f"{type(exc).__name__}: {exc}{where}"


def load_registry(
    strict: bool | None = None,
    only: Iterable[str] | None = None,
    entry_points: Iterable[metadata.EntryPoint] | None = None,
) -> Registry:
    """Import every `tcidm` entry point, register its hooks and collect what it registers.

    A plugin that fails to import or to register is reported in its `PluginRecord.error` and
    skipped; in strict mode the first failure raises `PluginLoadError`.
    """
    strict = _strict_from_env() if strict is None else strict
    only_set = set(only) if only is not None else _only_from_env()
    eps = list(
        entry_points
        if entry_points is not None
        else metadata.entry_points().select(group=ENTRY_POINT_GROUP)
    )
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    registry = Registry([], {}, {}, {})
    tables: dict[str, dict[str, Any]] = {
        "embodiment": registry.embodiments,
        "effector_head": registry.effector_heads,
        "perception_backend": registry.perception_backends,
        "executor": registry.executors,
        "ik_backend": registry.ik_backends,
        "retargeter": registry.retargeters,
        "benchmark": registry.benchmarks,
    }
    owners: dict[tuple[str, str], str] = {}
    seen: set[str] = set()
    for ep in sorted(eps, key=lambda e: e.name):
        if ep.name in seen or (only_set is not None and ep.name not in only_set):
            continue
        seen.add(ep.name)
        dist = getattr(ep, "dist", None)
        record = PluginRecord(
            name=ep.name,
            target=ep.value,
            distribution=dist.name if dist is not None else None,
            version=dist.version if dist is not None else None,
        )
        registry.plugins.append(record)
        try:
            module = ep.load()
            if not isinstance(module, ModuleType):
                raise PluginLoadError(f"entry point {ep.value!r} must name a module")
            pm.register(module, name=ep.name)
            for hook_name, kind in HOOKS.items():
                for impl in getattr(pm.hook, hook_name).get_hookimpls():
                    if impl.plugin_name != ep.name:
                        continue
                    pending: list[Any] = []
                    impl.function(register=pending.append)
                    for entry in pending:
                        _check_entry(kind, entry, owners)
                        tables[kind][entry.name] = entry
                        owners[(kind, entry.name)] = ep.name
                        record.registered.append(f"{kind}:{entry.name}")
        except Exception as exc:  # isolate any failure inside a plugin
            record.error = _one_line(exc)
            for kind, name in [key for key, owner in owners.items() if owner == ep.name]:
                del tables[kind][name]
                del owners[(kind, name)]
            record.registered.clear()
            if pm.get_plugin(ep.name) is not None:
                pm.unregister(name=ep.name)
    failed = [r for r in registry.plugins if r.error is not None]
    if failed and strict:  # every broken plugin, not only the first
        raise PluginLoadError(
            f"{len(failed)} plugin(s) failed: "
            + "; ".join(f"{r.name!r} ({r.target}): {r.error}" for r in failed)
        )
    only_missing = sorted(only_set - seen) if only_set is not None else []
    if only_missing and strict:
        raise PluginLoadError(f"{ENV_ONLY} names plugins that are not installed: {only_missing}")
    return registry


def _check_entry(kind: str, entry: Any, owners: dict[tuple[str, str], str]) -> None:
    expected: type = {"embodiment": EmbodimentEntry, "ik_backend": IKBackendEntry}.get(
        kind, ComponentEntry
    )
    if not issubclass(type(entry), expected):
        raise PluginLoadError(f"a registered {kind} must be a {expected.__name__}, got {entry!r}")
    if isinstance(entry, IKBackendEntry) and entry.frames not in ("site", "link"):
        raise PluginLoadError(
            f"ik_backend {entry.name!r}: frames must be 'site' or 'link', got {entry.frames!r}"
        )
    if (kind, entry.name) in owners:
        raise PluginLoadError(
            f"{kind} {entry.name!r} is already registered by plugin {owners[(kind, entry.name)]!r}"
        )
