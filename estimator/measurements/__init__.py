"""One measurement model per module: ``predict(x)``, ``jacobian(x, n)`` and ``noise(params)``.

Each is the math only; when to fuse, gating and timeouts are the caller's policy.
"""
