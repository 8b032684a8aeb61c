"""Collision checks of emitted JointPlans in MuJoCo (docs/design.md §3, `report.json` `collisions`).

`check.check_joint_plan` runs after IK: self-collision, the table, a task's known workcell
(`world.Workcell`, e.g. the xylophone) and obstacles seen in frame 0 (`frame0.frame0_scene`, from
the bundle's metric depth and camera calibration); intended contacts are the explicit allow-list
of `allow.py`; `[collision]` settings in `settings.py`; printed lines in `lines.py`. Modules are
imported one by one (the config imports `settings`).
"""
