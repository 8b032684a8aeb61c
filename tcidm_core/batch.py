"""`tcidm batch BUNDLE... --embodiment NAME --out DIR`: `tcidm run` on many bundles as Ray tasks.

Each bundle's outputs go to `DIR/<bundle name>/` exactly as `tcidm run` writes them; `DIR/batch.json`
holds one summary row per bundle (in input order). A failed bundle is reported, the others run.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tcidm_core.errors import BundleError, ConfigError, MissingFileError
from tcidm_core.parallel import TaskResult, map_tasks

SUMMARY = "batch.json"


@dataclass(frozen=True)
class BatchJob:
    """One `tcidm run` of `bundle` (absolute path) into `out` on `embodiment`."""

    bundle: Path
    out: Path
    embodiment: str
    config: Path | None = None
    overrides: tuple[str, ...] = ()
    strict: bool = False

    def argv(self) -> list[str]:
        argv = ["--strict"] if self.strict else []
        argv += ["run", str(self.bundle), "--embodiment", self.embodiment, "--out", str(self.out)]
        if self.config is not None:
            argv += ["--config", str(self.config)]
        for override in self.overrides:
            argv += ["--set", override]
        return argv


def run_job(job: BatchJob, command: Callable[[list[str]], Any]) -> dict[str, Any]:
    """`command(argv)` (the CLI's `tcidm run`, given by the caller) on one bundle, its printout
    discarded; frames and ms per frame from its report.

    Raises what `tcidm run` raises (a `TcidmError` on bad input); its output folder is then empty.
    """
    with contextlib.redirect_stdout(io.StringIO()):
        command(job.argv())
    report = json.loads((job.out / "report.json").read_text())
    perception = report["perception"]
    return {
        "frames": int(perception["frames"]),
        "ms_per_frame": float(perception["ms_per_frame"]),
        "ik_pos_err_mm_max": float(report["ik_pos_err_mm"]["max"]),
        "unreachable_waypoints": len(report["unreachable_waypoints"]),
        "warnings": len(perception.get("warnings", [])),
    }


def find_bundles(paths: list[str]) -> list[Path]:
    """Each path is a plan bundle (a folder with meta.json) or a folder of bundles (sorted)."""
    if not paths:
        raise ConfigError("tcidm batch: no bundles given; expected one or more bundle folders")
    found: list[Path] = []
    for path in map(Path, paths):
        if not path.is_dir():
            raise MissingFileError(f"bundle {path}: no such folder")
        if (path / "meta.json").is_file():
            found.append(path.resolve())
            continue
        inner = sorted(d.resolve() for d in path.iterdir() if (d / "meta.json").is_file())
        if not inner:
            raise BundleError(
                f"{path}: neither a plan bundle (no meta.json) nor a folder of plan bundles"
            )
        found += inner
    names = [p.name for p in found]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(
            f"tcidm batch: bundle names {twice} occur twice; each writes DIR/<bundle name>/, "
            "so names must be unique"
        )
    return found


def summary_row(job: BatchJob, result: TaskResult[dict[str, Any]]) -> dict[str, Any]:
    row: dict[str, Any] = {
        "name": job.bundle.name,
        "bundle": str(job.bundle),
        "out": str(job.out),
        "ok": result.ok,
        "seconds": result.seconds,
    }
    if result.error is not None:
        row["error"] = result.error.one_line()
        row["bad_input"] = result.error.bad_input
    else:
        row.update(result.value or {})
    return row


def format_table(rows: list[dict[str, Any]]) -> str:
    header = ("bundle", "frames", "status", "ms/frame", "wall s")
    cells = [
        (
            r["name"],
            str(r.get("frames", "-")),
            "ok" if r["ok"] else "FAILED",
            f"{r['ms_per_frame']:.1f}" if "ms_per_frame" in r else "-",
            f"{r['seconds']:.1f}",
        )
        for r in rows
    ]
    widths = [max(len(row[i]) for row in [header, *cells]) for i in range(len(header))]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in [header, *cells]
    ]
    lines += [f"  {r['name']}: {r['error']}" for r in rows if not r["ok"]]
    return "\n".join(lines)


def run_batch(
    jobs: list[BatchJob],
    out: Path,
    command: Callable[[list[str]], Any],
    *,
    workers: int | None = None,
    address: str | None = None,
    serial: bool = False,
) -> tuple[list[dict[str, Any]], str]:
    """Run every job through `command` (a picklable top-level function taking a `tcidm`
    argv), write `out/batch.json`; the summary rows and the printed table."""
    start = time.perf_counter()
    results = map_tasks(
        functools.partial(run_job, command=command),
        jobs,
        labels=[j.bundle.name for j in jobs],
        workers=workers,
        address=address,
        progress="bundles",
        serial=serial,
    )
    wall_s = time.perf_counter() - start
    rows = [summary_row(j, r) for j, r in zip(jobs, results)]
    failed = sum(not r["ok"] for r in rows)
    mode = "serial" if serial else f"ray ({workers or 'all'} workers)"
    summary = {
        "mode": mode,
        "embodiment": jobs[0].embodiment if jobs else None,
        "wall_s": wall_s,
        "ok": len(rows) - failed,
        "failed": failed,
        "bundles": rows,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / SUMMARY).write_text(json.dumps(summary, indent=2) + "\n")
    head = (
        f"tcidm batch: {len(rows)} bundles, {mode}, {wall_s:.1f} s: "
        f"{len(rows) - failed} ok, {failed} failed"
    )
    return rows, f"{head}\n{format_table(rows)}\nsummary written to {out / SUMMARY}"


def exit_code(rows: list[dict[str, Any]]) -> int:
    """0: all succeeded; 2: some failed, all on bad input (TcidmError); 1: some failed otherwise."""
    failed = [r for r in rows if not r["ok"]]
    if not failed:
        return 0
    return 2 if all(r["bad_input"] for r in failed) else 1
