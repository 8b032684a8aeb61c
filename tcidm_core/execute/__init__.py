"""Executors: what runs a JointPlan on a robot (a real controller, or MuJoCo at 1 kHz).

`base.py` has the interface (`Executor`, `Refusal`, `Execution`), `limits.py` the limit checks a
controller makes on the commands it receives, `mujoco.py` the in-tree dry-run executor, and
`plugin.py` registers it through the `tcidm_register_executors` hook like any plugin's.
"""
