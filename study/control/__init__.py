"""The control layer: guidance (5)-(9), the ESO (13), the laws (17) and PI, the governor
(20)-(22), the controller protocol and the MPC.

Imports :mod:`study.model` (never :mod:`study.model.vehicle`, the hidden plant) and
:mod:`solvers`; nothing of :mod:`study.sim`, :mod:`study.experiments` or :mod:`study.report`.
"""
