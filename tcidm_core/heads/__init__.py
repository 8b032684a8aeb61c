"""Effector heads: per-frame effector state from the plan video (the paper's state branch).

`config` (the `[effector]` table), `crop` (aligned tool crops), `encoders` (frozen features),
`gripper_head` (the learned MLP), `dataset` and `train` (fitting it on rendered bundles),
`aperture` (the head chosen by config, run on a perceived trajectory), `metrics` (MAE, events).
Importing this package pulls in no torch; `gripper_head` and `train` do.
"""
