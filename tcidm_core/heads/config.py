"""The `[effector]` table of a gripper embodiment: which head estimates the aperture.

```toml
[effector]
head = "gripper"
source = "learned"   # learned | geometric | fused | scripted (the bundle's ground truth, tests only)
encoder = "hog"      # hog (embedded) | dinov3 (needs checkpoint = "path/to/dinov3")
weights = ""         # "" = the weights the plugin ships; else a .safetensors path
rest_align_s = 1.0   # move a transition read up to this long after a rest of the tool into
                     # that rest (`tcidm_core.heads.timing`); 0 = the heads' own timing
held_check = false   # correct the aperture where what is between the fingers moved with the
                     # tool (held) or stayed (empty) while it moved (`tcidm_core.heads.held`)
```
Relative paths are taken from the current directory. Other keys of the table belong to the
plugin (e.g. the 2F-85's `command`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from tcidm_core.errors import ConfigError
from tcidm_core.heads.encoders import ENCODERS

SOURCES = ("learned", "geometric", "fused", "scripted")


@dataclass(frozen=True)
class GripperHeadConfig:
    source: str = "learned"
    encoder: str = "hog"
    weights: str = ""
    checkpoint: str = ""
    rest_align_s: float = 1.0
    held_check: bool = False

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> GripperHeadConfig:
        """Validate the head keys of an `[effector]` table (errors name the key and the options)."""
        values: dict[str, str] = {}
        source = table.get("source", "learned")
        if not isinstance(source, str) or not source:
            raise ConfigError(
                f"[effector].source: {source!r} is not valid; valid: {list(SOURCES)} or a "
                "source a plugin registers"
            )
        values["source"] = source  # a plugin's source is checked by `Registry.create`
        encoder = table.get("encoder", "hog")
        if encoder not in ENCODERS:
            raise ConfigError(
                f"[effector].encoder: {encoder!r} is not valid; valid: {list(ENCODERS)}"
            )
        values["encoder"] = str(encoder)
        for key in ("weights", "checkpoint"):
            value = table.get(key, "")
            if not isinstance(value, str):
                raise ConfigError(f"[effector].{key}: expected a path string, got {value!r}")
            values[key] = value
        lag = table.get("rest_align_s", 1.0)
        if isinstance(lag, bool) or not isinstance(lag, int | float) or not 0.0 <= lag <= 5.0:
            raise ConfigError(
                f"[effector].rest_align_s: expected seconds in [0, 5] (0 = off), got {lag!r}"
            )
        held_check = table.get("held_check", False)
        if not isinstance(held_check, bool):
            raise ConfigError(f"[effector].held_check: expected true or false, got {held_check!r}")
        return cls(**values, rest_align_s=float(lag), held_check=held_check)

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"source": self.source}
        if self.source in ("learned", "fused"):
            out["encoder"] = self.encoder
        if self.source != "scripted":
            out["rest_align_s"] = self.rest_align_s
            out["held_check"] = self.held_check
        return out


UNIT = {"min": 0.0, "max": 1.0}


@dataclass(frozen=True)
class BinaryGripTable:
    """A gripper plugin's `[effector]` command keys: close fully below `close_below`
    (normalised aperture), reopen above `open_above` (hysteresis)."""

    close_below: float = field(default=0.7, metadata=UNIT)
    open_above: float = field(default=0.85, metadata=UNIT)


@dataclass(frozen=True)
class GripCommandTable(BinaryGripTable):
    """`BinaryGripTable` plus `command`: `binary`, or `continuous` (the aperture itself)."""

    command: Literal["binary", "continuous"] = "continuous"
