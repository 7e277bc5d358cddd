"""Support: the error types every layer raises, the package version, the path type, BLAS threads,
progress bars and native stderr capture. Imports nothing of the package.
"""
