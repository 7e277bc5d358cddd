"""Robot description: the module catalogue and its xacro macros, a configuration assembled into a xacro
document, the URDF and the sidecar of a description folder (or ROS 2 package). No Pinocchio.
"""
