"""Dexterous hands: robot-hand descriptions, an authored human-hand model, and retargeters.

Data flow: human-hand keypoints (21 x 3, wrist frame, metres; `effector.HandState`) ->
retargeter (`optimisation` through mink, or `learned`, a small MLP trained on the former) ->
the robot hand's 6 actuator commands. Knows no specific robot: plugins pass a `RobotHandSpec`.
"""
