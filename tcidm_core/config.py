"""Embodiment configs (each plugin's `<name>.toml`, package data): declarative choices validated with specific errors.

Tables: `[embodiment]` (name, plugin-specific keys), `[tools]` (ToolPlan tool -> arm), `[ik]`
(`IKSettings`), `[limits]` (joint accelerations and jerks per arm, `ik/rate_limits.py`),
`[effector]` (head and its options), `[sim]`, `[collision]` (`CollisionSettings`), and
plugin-specific tables such as `[mount]` (`EmbodimentEntry.tables`). Overrides
`--set ik.backend=placo` apply dotted keys on top of the file.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tcidm_core.errors import ConfigError, MissingFileError
from tcidm_core.ik.base import IKSettings
from tcidm_core.validate import finite_number

if TYPE_CHECKING:
    from tcidm_core.collision.settings import CollisionSettings
    from tcidm_core.heads.config import GripperHeadConfig
    from tcidm_core.registry import Registry

TABLES = (
    "embodiment",
    "tools",
    "ik",
    "limits",
    "effector",
    "sim",
    "mount",
    "model",
    "perception",
    "collision",
)
EFFECTOR_HEADS = ("gripper", "none", "hand")
PLUGIN_TABLES = ("mount", "model")
"""Tables whose schema the plugin declares (`EmbodimentEntry.tables`); the others are the core's.
`EmbodimentEntry.tables["effector"]` declares the plugin's own keys of `[effector]`."""
CORE_EFFECTOR_KEYS = {
    "gripper": ("head", "source", "encoder", "weights", "checkpoint", "rest_align_s", "held_check"),
    "hand": ("head",),
    "none": ("head",),
}
CODE_KEYS = ("plugin", "plugins", "module", "modules", "entry_point", "entry_points", "import")
"""Keys that would name code to import: refused, plugins load only through entry points."""


@dataclass(frozen=True)
class SimSettings:
    """MuJoCo replay settings: physics step (s), video size (px), settle time before replay (s)."""

    timestep_s: float = 0.002
    settle_s: float = 0.3
    hold_s: float = 1.0
    video_width: int = 640
    video_height: int = 480

    @classmethod
    def from_dict(cls, table: dict[str, Any]) -> SimSettings:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(table) - known)
        if unknown:
            raise ConfigError(f"[sim]: unknown key(s) {unknown}; valid keys are {sorted(known)}")
        for key, value in table.items():
            if not finite_number(value) or value <= 0:
                raise ConfigError(f"[sim].{key}: expected a positive number, got {value!r}")
        for key in ("video_width", "video_height"):
            size = table.get(key, 1)
            if not isinstance(size, int) or size > 16384:
                raise ConfigError(
                    f"[sim].{key}: expected pixels, an integer in [1, 16384], got {size!r}"
                )
        settings = cls(**table)
        if settings.timestep_s > 0.002:
            raise ConfigError(
                f"[sim].timestep_s: {settings.timestep_s} s is too coarse; physics must run at "
                ">= 500 Hz (timestep_s <= 0.002)"
            )
        return settings


@dataclass(frozen=True)
class EmbodimentConfig:
    name: str
    path: Path | None
    tools: dict[str, str]
    ik: IKSettings
    effector: dict[str, Any]
    sim: SimSettings
    raw: dict[str, Any] = field(repr=False)
    aperture_source: Callable[..., Any] | None = field(default=None, repr=False, compare=False)
    """A plugin's aperture source (`tcidm_register_effector_heads`) when `[effector].source`
    names one; resolved by `Registry.create`. None: a built-in source."""
    registry: Registry | None = field(default=None, repr=False, compare=False)
    """The registry that created the embodiment (`Registry.create`), where it looks up its IK
    backend and other components by name; None: the installed plugins'."""

    @property
    def effector_head(self) -> str:
        return str(self.effector.get("head", "none"))

    @property
    def gripper_head(self) -> GripperHeadConfig:
        """The aperture head of a gripper (`[effector]` source, encoder, weights)."""
        from tcidm_core.heads.config import GripperHeadConfig

        return GripperHeadConfig.from_table(self.effector)

    @property
    def collision(self) -> CollisionSettings:
        """The collision check of emitted plans (`[collision]`)."""
        from tcidm_core.collision.settings import CollisionSettings

        return CollisionSettings.from_table(self.table("collision"))

    def table(self, name: str) -> dict[str, Any]:
        """A plugin-specific table (e.g. `mount`), empty when absent."""
        value = self.raw.get(name, {})
        if not isinstance(value, dict):
            raise ConfigError(f"[{name}] must be a table")
        return value


def parse_override(item: str) -> tuple[list[str], Any]:
    """`"ik.backend=placo"` -> (["ik", "backend"], "placo"); values are TOML, else strings."""
    key, sep, value = item.partition("=")
    keys = [k.strip() for k in key.split(".")]
    if not sep or not all(keys):
        raise ConfigError(
            f"--set {item!r}: expected KEY=VALUE with a dotted key, e.g. ik.backend=placo"
        )
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        parsed = value.strip()
    return keys, parsed


def load_config(path: Path, overrides: list[str] | None = None) -> EmbodimentConfig:
    """Read and validate an embodiment TOML, applying `--set` overrides."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"embodiment config not found: {path}")
    try:
        raw = tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}); expected TOML") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML ({' '.join(str(exc).split())})") from None
    except RecursionError:
        raise ConfigError(f"{path}: TOML nested too deeply") from None
    return config_from_dict(raw, path, overrides)


def _refuse_code(table: dict[str, Any], where: str) -> None:
    """A `ConfigError` for any key (at any depth) that names code to import."""
    for key, value in table.items():
        name = f"{where}.{key}" if where else f"[{key}]"
        if key in CODE_KEYS:
            raise ConfigError(
                f"{name} = {value!r}: a config cannot name code to import; plugins load only "
                "through the 'tcidm' entry-point group (install the package, then name its "
                "embodiment in [embodiment].name)"
            )
        if isinstance(value, dict):
            _refuse_code(value, name)


def config_from_dict(
    raw: dict[str, Any], path: Path | None = None, overrides: list[str] | None = None
) -> EmbodimentConfig:
    raw = copy.deepcopy(raw)
    for item in overrides or []:
        keys, value = parse_override(item)
        node = raw
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {item!r}: {k!r} is not a table")
        node[keys[-1]] = value
    unknown = sorted(set(raw) - set(TABLES))
    if unknown:
        raise ConfigError(f"unknown table(s) {unknown}; valid tables are {list(TABLES)}")
    _refuse_code(raw, "")
    for name in TABLES:
        if name in raw and not isinstance(raw[name], dict):
            raise ConfigError(f"[{name}] must be a table, got {raw[name]!r}")
    emb = raw.get("embodiment", {})
    if sorted(emb) != ["name"]:
        unknown = sorted(set(emb) - {"name"})
        raise ConfigError(f"[embodiment]: unknown key(s) {unknown}; valid keys: ['name']")
    name = emb.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(
            f"[embodiment].name: expected the registered embodiment name, got {name!r}"
        )
    tools = raw.get("tools", {})
    if not tools:
        raise ConfigError(
            "[tools]: map each ToolPlan tool name to an arm name, e.g. gripper = 'arm'"
        )
    for tool, arm in tools.items():
        if not isinstance(arm, str) or not arm:
            raise ConfigError(f"[tools].{tool}: expected the name of an arm, got {arm!r}")
    effector = dict(raw.get("effector", {"head": "none"}))
    head = effector.get("head", "none")
    if head not in EFFECTOR_HEADS:
        raise ConfigError(
            f"[effector].head: {head!r} is not an effector head; valid: {list(EFFECTOR_HEADS)}"
        )
    if head == "gripper":
        from tcidm_core.heads.config import GripperHeadConfig

        GripperHeadConfig.from_table(effector)
    from tcidm_core.perception.settings import perception_settings

    perception_settings(raw.get("perception", {}))  # checked now, not when first perceived
    from tcidm_core.collision.settings import CollisionSettings

    CollisionSettings.from_table(raw.get("collision", {}))
    return EmbodimentConfig(
        name=name,
        path=path,
        tools=dict(tools),
        ik=IKSettings.from_dict(raw.get("ik", {})),
        effector=effector,
        sim=SimSettings.from_dict(raw.get("sim", {})),
        raw=raw,
    )


def check_plugin_tables(config: EmbodimentConfig, tables: Mapping[str, type]) -> None:
    """Validate the plugin-owned tables of `config` (and its own `[effector]` keys) against the
    schemas its plugin declares; a table the plugin does not declare must be absent."""
    from tcidm_core.schema import parse_table, valid_keys

    for name in PLUGIN_TABLES:
        table = config.raw.get(name)
        if table is None:
            continue
        if name not in tables:
            declared = [f"[{t}]" for t in PLUGIN_TABLES if t in tables] or ["none"]
            raise ConfigError(
                f"[{name}]: {config.name} takes no [{name}] table; its own tables: "
                f"{', '.join(declared)}"
            )
        parse_table(tables[name], table, f"[{name}]")
    core = CORE_EFFECTOR_KEYS[config.effector_head]
    extras = tables.get("effector")
    own = valid_keys(extras) if extras is not None else []
    unknown = sorted(set(config.effector) - set(core) - set(own))
    if unknown:
        raise ConfigError(
            f"[effector]: unknown key(s) {unknown} for head {config.effector_head!r}; valid "
            f"keys: {sorted({*core, *own})}"
        )
    if extras is not None:
        parse_table(extras, {k: v for k, v in config.effector.items() if k in own}, "[effector]")
