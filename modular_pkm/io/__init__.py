"""File formats: URDF text (read, splice new joint origins), measurement CSVs, the sidecar
robot.yaml, the calibration YAML, safe YAML; the checked, non-blocking input reader and the
all-or-nothing output writer. No robot model, no Pinocchio model.
"""
