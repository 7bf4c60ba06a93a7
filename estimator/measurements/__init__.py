"""One measurement model per module: ``is_linear()``, ``predict(x)``, ``jacobian(x, n)`` and ``noise(params)``.

Each is the math only; when to fuse, gating and timeouts are the caller's policy. A linear model
(``h(x) = H x`` with H constant) has its H computed once by the filter, and when H only selects
states (rows ``±e_k``) the update reads P's rows instead of multiplying (estimator/kalman.py).
A nonlinear scalar model (sonar, magnetometer) also has ``predict_and_jacobian(x, n)``, the filter's
hot path; its ``jacobian`` is read off it, so the formula exists once. Models with extra arguments
(the sonar's tilt correction) take them in every function.
"""
