"""Pictures: the meshcat Viewer (``viewer``: load once, display, play) and its static pages, the one-call
``scene.build_scene``/``scene.show``, matplotlib figures, the HTML calibration report, static sketches.
"""
