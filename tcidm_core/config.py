"""Embodiment configs (`embodiments/*.toml`): declarative choices validated with specific errors.

Tables: `[embodiment]` (name, plugin-specific keys), `[tools]` (ToolPlan tool -> arm), `[ik]`
(`IKSettings`), `[limits]` (joint accelerations and jerks per arm, `ik/rate_limits.py`),
`[effector]` (head and its options), `[sim]`, and plugin-specific tables such as
`[mount]`. Overrides `--set ik.backend=placo` apply dotted keys on top of the file.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tcidm_core.errors import ConfigError, MissingFileError
from tcidm_core.ik.base import IKSettings

if TYPE_CHECKING:
    from tcidm_core.heads.config import GripperHeadConfig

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
)
EFFECTOR_HEADS = ("gripper", "none", "hand")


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
            if not isinstance(value, (int, float)) or value <= 0:
                raise ConfigError(f"[sim].{key}: expected a positive number, got {value!r}")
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

    @property
    def effector_head(self) -> str:
        return str(self.effector.get("head", "none"))

    @property
    def gripper_head(self) -> GripperHeadConfig:
        """The aperture head of a gripper (`[effector]` source, encoder, weights)."""
        from tcidm_core.heads.config import GripperHeadConfig

        return GripperHeadConfig.from_table(self.effector)

    def table(self, name: str) -> dict[str, Any]:
        """A plugin-specific table (e.g. `mount`), empty when absent."""
        value = self.raw.get(name, {})
        if not isinstance(value, dict):
            raise ConfigError(f"[{name}] must be a table")
        return value


def parse_override(item: str) -> tuple[list[str], Any]:
    """`"ik.backend=placo"` -> (["ik", "backend"], "placo"); values are TOML, else strings."""
    key, sep, value = item.partition("=")
    if not sep or not key.strip():
        raise ConfigError(
            f"--set {item!r}: expected KEY=VALUE with a dotted key, e.g. ik.backend=placo"
        )
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return [k.strip() for k in key.split(".")], parsed


def load_config(path: Path, overrides: list[str] | None = None) -> EmbodimentConfig:
    """Read and validate an embodiment TOML, applying `--set` overrides."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"embodiment config not found: {path}")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML ({exc})") from None
    return config_from_dict(raw, path, overrides)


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
    for name in TABLES:
        if name in raw and not isinstance(raw[name], dict):
            raise ConfigError(f"[{name}] must be a table, got {raw[name]!r}")
    emb = raw.get("embodiment", {})
    name = emb.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError("[embodiment].name: required, the registered embodiment name")
    tools = raw.get("tools", {})
    if not tools or not all(isinstance(v, str) for v in tools.values()):
        raise ConfigError(
            "[tools]: map each ToolPlan tool name to an arm name, e.g. gripper = 'arm'"
        )
    effector = dict(raw.get("effector", {"head": "none"}))
    head = effector.get("head", "none")
    if head not in EFFECTOR_HEADS:
        raise ConfigError(
            f"[effector].head: {head!r} is not an effector head; valid: {list(EFFECTOR_HEADS)}"
        )
    if head == "gripper":
        from tcidm_core.heads.config import GripperHeadConfig

        GripperHeadConfig.from_table(effector)
    return EmbodimentConfig(
        name=name,
        path=path,
        tools=dict(tools),
        ik=IKSettings.from_dict(raw.get("ik", {})),
        effector=effector,
        sim=SimSettings.from_dict(raw.get("sim", {})),
        raw=raw,
    )
