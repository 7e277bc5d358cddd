"""Export to other tools: MuJoCo MJCF of the closed-loop robot.
"""
