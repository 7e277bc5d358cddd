"""Design: leg templates for any R/P joint string, configurations generated from them, their evaluation
and the enumeration of a design space (on Dask when asked); generating a robot description with its
home.
"""
