"""Pure-numpy Extended Kalman Filter: no I/O, no clock, no pymavlink.

Conventions are stated once in :mod:`mavnav.estimator.conventions`.
"""
