"""Collision checks of emitted JointPlans in MuJoCo (docs/design.md §3, `report.json` `collisions`).

`check.check_joint_plan` runs after IK: self-collision, the table, a task's known workcell
(`world.Workcell`, e.g. the xylophone) and obstacles seen in frame 0 (`frame0.frame0_scene`, from
the bundle's metric depth and camera calibration); intended contacts are the explicit allow-list
of `allow.py`; the effector posed at the plan's commands by `effector_pose.py`; `[collision]`
settings in `settings.py`; printed lines in `lines.py`; `bundle_scene.py` builds the frame-0
obstacles of a bundle for `tcidm dry-run --bundle`. Modules are imported one by one (the config
imports `settings`).
"""
