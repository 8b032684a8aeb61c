"""`tcidm demo xylophone`: hit the yellow bar, or play a melody file, from a rendered plan video."""

from __future__ import annotations

import argparse
from pathlib import Path

from tcidm_core.cli_args import parse_size
from tcidm_core.collision.lines import collision_lines
from tcidm_core.demos.melody import Note, load_melody
from tcidm_core.demos.xylophone_chain import TARGETS, run_xylophone_from_video, xylophone_of
from tcidm_core.outdir import staged_output
from tcidm_core.registry import Registry

DEFAULT_EMBODIMENT = "ur5_dual_mallets"
YELLOW_KEY = (Note(1.2, "E5", "left_mallet"),)
"""E5 is the yellow bar; the left mallet (low notes side) strikes it 1.2 s into the clip."""


def cmd_xylophone(args: argparse.Namespace, registry: Registry, embodiment_name: str) -> int:
    overrides = list(args.set or [])
    embodiment = registry.create(
        embodiment_name, Path(args.config) if args.config else None, overrides
    )
    seen = registry.create(args.plan_embodiment) if args.plan_embodiment else None
    xylo = xylophone_of(embodiment)
    if args.melody:
        melody = load_melody(Path(args.melody), xylo.notes)
        notes = melody.notes
        what = f"melody {args.melody} ({len(notes)} notes, {melody.tempo_bpm:g} bpm)"
    else:
        notes = YELLOW_KEY
        what = "hit the yellow bar (E5)"
    if seen is not None:
        # Cross-embodiment: the plan robot's one tool is played by the tool of the same name.
        tools = list(seen.config.tools)
        notes = tuple(Note(n.time_s, n.note, tools[0]) for n in notes)
    width, height = parse_size(args.size)
    out = Path(args.out if args.out != "tcidm_out/demo" else "tcidm_out/xylophone")
    with staged_output(out) as stage:  # a collision with `collision.fail`: nothing written
        outcome = run_xylophone_from_video(
            embodiment,
            notes,
            stage,
            width=width,
            height=height,
            seed=args.seed,
            video=not args.no_video,
            plan_embodiment=seen,
            instruction=what,
        )
    r = outcome.report()
    s = r["score"]
    print(f"tcidm demo xylophone: {what} on {embodiment.name}")
    if seen is not None:
        print(f"  plan video robot {seen.name} -> executed on {embodiment.name}")
    p = r["perception"]
    errs = ", ".join(
        f"{t} {e['mean']:.1f} mm mean / {e['max']:.1f} max"
        for t, e in p["error_vs_render_mm"].items()
    )
    print(
        f"  perception  {p['frames']} frames, {p['ms_per_frame']:.1f} ms/frame; TCP error vs render: {errs}"
    )
    print(
        f"  IK          {r['ik']['waypoints']} waypoints, unreachable {len(r['ik']['unreachable'])}"
    )
    print(
        f"  onsets      F1 {s['f1']:.3f} (target >= {TARGETS['f1_min']}), precision "
        f"{s['precision']:.3f}, recall {s['recall']:.3f}, median |error| "
        f"{s['median_abs_onset_error_ms']:.1f} ms (target <= {TARGETS['median_onset_error_ms_max']:g})"
    )
    print(f"  wrong bars  {s['wrong_bar_hits']} {[w['note'] for w in s['wrong_bars']]}")
    c = r["contacts"]
    print(
        f"  contacts    arm-arm {c['arm_arm_steps']} steps, mallet-mallet {c['mallet_mallet_steps']}, "
        f"robot-frame {c['robot_frame_steps']}"
    )
    v = r["limit_violations"]
    print(
        f"  limits      position {v['position']}, velocity {v['velocity']}, acceleration "
        f"{v.get('acceleration', 0)} violations"
    )
    for line in collision_lines(r["collisions"], indent="  "):
        print(line)
    print(f"  played      {[(round(o['time_s'], 3), o['note']) for o in r['played']]}")
    print(f"  result {'SUCCESS' if outcome.success else 'FAILURE'}; outputs in {out.resolve()}")
    return 0 if outcome.success else 1
