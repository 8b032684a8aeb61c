"""Plugin isolation: a broken plugin is reported, never fatal, unless strict mode asks for it.

Each broken plugin is a throwaway distribution in tmp_path (a `.dist-info` with `entry_points.txt`
and METADATA, beside its module) put on the PYTHONPATH of a `tcidm` subprocess. One fails to
import; the other imports fine, registers an embodiment and then raises inside its hook.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

IMPORT_FAILS = """
from pathlib import Path

Path(__file__ + ".imported").touch()
raise ImportError("needs the frobnicator package, which is not installed")
"""

HOOK_FAILS = """
from pathlib import Path

from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import EmbodimentEntry

Path(__file__ + ".imported").touch()


@hookimpl
def tcidm_register_embodiments(register):
    register(EmbodimentEntry("ghost", factory=lambda config: None, config_path=Path("ghost.toml")))
    raise RuntimeError("calibration table missing")
"""


@dataclass(frozen=True)
class BadPlugin:
    name: str
    distribution: str
    site: Path
    module_file: Path
    error: str  # what its one-line error must contain


@pytest.fixture(params=["import_error", "hook_error"])
def bad_plugin(request: pytest.FixtureRequest, tmp_path: Path) -> BadPlugin:
    """A distribution `bad-<kind>` 0.0.1 whose entry point `bad_<kind>` fails."""
    kind = request.param
    name, module = f"bad_{kind}", f"bad_{kind}_plugin"
    source, error = {
        "import_error": (IMPORT_FAILS, "ImportError: needs the frobnicator package"),
        "hook_error": (HOOK_FAILS, "RuntimeError: calibration table missing"),
    }[kind]
    site = tmp_path / "site"
    info = site / f"bad_{kind}-0.0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: bad-{kind}\nVersion: 0.0.1\n")
    (info / "entry_points.txt").write_text(f"[tcidm]\n{name} = {module}\n")
    module_file = site / f"{module}.py"
    module_file.write_text(source)
    return BadPlugin(name, f"bad-{kind}", site, module_file, error)


def _python(plugin: BadPlugin, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    """This project's python with `plugin` on PYTHONPATH and only the given TCIDM_* variables."""
    base = {k: v for k, v in os.environ.items() if not k.startswith("TCIDM_")}
    base.update(PYTHONPATH=str(plugin.site), **env)
    return subprocess.run(
        [sys.executable, *args],
        cwd=plugin.site.parent,
        env=base,
        capture_output=True,
        text=True,
        timeout=120,
    )


def _tcidm(plugin: BadPlugin, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return _python(plugin, "-m", "tcidm_core.cli", *args, **env)


def _records(proc: subprocess.CompletedProcess[str]) -> dict[str, dict]:
    assert proc.returncode == 0, proc.stderr
    return {p["name"]: p for p in json.loads(proc.stdout)["plugins"]}


def test_broken_plugin_is_reported_and_the_others_still_load(bad_plugin: BadPlugin) -> None:
    records = _records(_tcidm(bad_plugin, "plugins", "--json"))
    bad = records[bad_plugin.name]
    assert bad_plugin.error in bad["error"]
    assert bad["registered"] == []  # what it registered before failing is rolled back
    assert (bad["distribution"], bad["version"]) == (bad_plugin.distribution, "0.0.1")
    assert records["franka_2f85"]["error"] is None
    assert records["franka_2f85"]["registered"] == ["embodiment:franka_2f85"]

    table = _tcidm(bad_plugin, "plugins")
    assert table.returncode == 0
    assert any(
        line.startswith(bad_plugin.name) and "ERROR" in line for line in table.stdout.splitlines()
    )


def test_broken_plugin_leaves_no_embodiment_behind(bad_plugin: BadPlugin) -> None:
    probe = _python(
        bad_plugin,
        "-c",
        "from tcidm_core.registry import load_registry; "
        "print(','.join(sorted(load_registry().embodiments)))",
    )
    assert probe.returncode == 0, probe.stderr
    names = probe.stdout.strip().split(",")
    assert "franka_2f85" in names and "ghost" not in names  # ghost registered before the raise


@pytest.mark.parametrize("how", ["--strict", "TCIDM_STRICT_PLUGINS=1"])
def test_strict_mode_exits_2_with_one_line_naming_the_plugin(
    bad_plugin: BadPlugin, how: str
) -> None:
    if how == "--strict":
        proc = _tcidm(bad_plugin, "--strict", "plugins")
    else:
        proc = _tcidm(bad_plugin, "plugins", TCIDM_STRICT_PLUGINS="1")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("tcidm: error: ")
    assert repr(bad_plugin.name) in lines[0] and bad_plugin.error in lines[0]
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_plugin_filter_skips_the_broken_plugin_without_importing_it(
    bad_plugin: BadPlugin,
) -> None:
    proc = _tcidm(
        bad_plugin, "plugins", "--json", TCIDM_PLUGINS="franka_2f85", TCIDM_STRICT_PLUGINS="1"
    )
    assert list(_records(proc)) == ["franka_2f85"]
    assert not Path(str(bad_plugin.module_file) + ".imported").exists()


def test_asking_for_a_robot_names_the_plugins_that_failed_to_load(bad_plugin: BadPlugin) -> None:
    proc = _python(
        bad_plugin,
        "-c",
        "from tcidm_core.registry import load_registry; load_registry().create('ghost')",
    )
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert "unknown embodiment 'ghost'" in last and "plugins that failed to load" in last
    assert repr(bad_plugin.name) in last and bad_plugin.error in last
