"""The model layer: scenarios, the hidden vehicle, kinematics, disturbances, paths.

Imports nothing of :mod:`study.control`, :mod:`study.sim`, :mod:`study.experiments` or
:mod:`study.report`.
"""
