"""File formats: URDF text (read, splice, write), measurement CSVs, the sidecar robot.yaml, the
calibration YAML, safe YAML, and the all-or-nothing output writer. No robot model, no Pinocchio
model.
"""
