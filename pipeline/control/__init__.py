"""The switched-control numerics: closed loops, switching laws and their exact simulation.

Knows nothing of the thesis, of files or of plotting; every function takes and returns
arrays (or the small result objects defined here).

- :mod:`~pipeline.control.model` — :class:`Model`, one linearized plant ``dx/dt = A x + B u``
- :mod:`~pipeline.control.design` — LQR and its weighting rules, multistage LQR, ``place``,
  the Kalman gain and the LQG loop
- :mod:`~pipeline.control.switching` — Algorithm II's S (a Lyapunov equation), Santarelli's
  F1/F2 (Algorithm I)
- :mod:`~pipeline.control.simulate` — the exact switched simulator (modes by ``expm``,
  Filippov sliding, J by Van Loan), compiled by :mod:`~pipeline.control.simulate_kernel`
- :mod:`~pipeline.control.stochastic` — exactly sampled noisy runs
- :mod:`~pipeline.control.metrics` — Mp, Ts, J
- :mod:`~pipeline.control.optimality` — how far from optimal: the certified lower bound on J
  over every switching signal (an SDP, cvxpy), min-switching and Lyapunov–Metzler laws
"""
