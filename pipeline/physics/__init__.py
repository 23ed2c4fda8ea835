"""Power-system physics: the single machine + UPFC on an infinite bus from machine data.

- :mod:`~pipeline.physics.plant` — the devices (machine, exciter, network, UPFC), their
  equations, the operating point and the linearization (K1…K6, kp/kq/kv)
- :mod:`~pipeline.physics.fit` — fitting plant parameters to a printed linear model
- :mod:`~pipeline.physics.nonlinear` — faults on the nonlinear plant under sampled
  (switched) state feedback, the critical clearing time; compiled by
  :mod:`~pipeline.physics.nonlinear_kernel`
- :mod:`~pipeline.physics.andes_smib` — the same machine in ANDES (cross-check)
"""
