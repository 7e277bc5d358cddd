"""Support: the error types every layer raises, the package version, BLAS threads, progress bars and
native stderr capture. Imports nothing of the package.
"""
