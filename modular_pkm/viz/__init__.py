"""Pictures: meshcat scenes and static pages, matplotlib figures, the HTML calibration report, static
sketches.
"""
