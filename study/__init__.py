"""The study of Peng, Wang and Han (2019): closed loop, analyses, harness, report, command line.

It uses :mod:`solvers` for the governor problem; :mod:`solvers` never imports it.

>>> from study import load_scenario, simulate
>>> run = simulate(load_scenario("paper", {"simulation.duration": 2.0}), "eso")
>>> run.loop, len(run.log)
('compiled', 201)
"""

from solvers import __version__
from study.control.controllers import Controller, ControllerSetup, ControlOutput, Measurement
from study.model.scenario import Scenario, ScenarioError, load_scenario
from study.registry import (
    register_controller,
    register_guidance,
    register_path,
    register_vehicle,
)
from study.sim.interconnect import build_loop
from study.sim.simulate import Run, simulate

__all__ = [
    "ControlOutput",
    "Controller",
    "ControllerSetup",
    "Measurement",
    "Run",
    "Scenario",
    "ScenarioError",
    "__version__",
    "build_loop",
    "load_scenario",
    "register_controller",
    "register_guidance",
    "register_path",
    "register_vehicle",
    "simulate",
]
