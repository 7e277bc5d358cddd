"""The robot model: local POE chains, the Pinocchio-free kinematic model with its working mode, the
Pinocchio robot with its loop closures, collision geometry. No algorithms beyond forward kinematics.
"""
