"""Experiments on a model: simulated readings of an actual robot (the paper's section 5 protocol) and
validation of a model on held-out readings.
"""
