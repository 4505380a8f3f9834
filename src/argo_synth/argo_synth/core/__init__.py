"""ROS-free core of argo_synth (no rclpy, no *_msgs imports).

``synthesize(scenario, out_dir, seed)`` renders a scenario into an AV1 tracking log; scenarios
come from ``load_av2_scenario`` (AV2 annotated log), ``load_av1_csv_scenario`` (AV1 forecasting
CSV on a map) or ``procedural_scenario`` (the built-in town; ``write_procedural_log`` does all).
"""

from argo_synth.core.builtin_scene import write_procedural_log
from argo_synth.core.errors import MapInputError, OutputError, ScenarioError, SynthError
from argo_synth.core.procedural import procedural_scenario
from argo_synth.core.scenarios.av1_csv import load_av1_csv_scenario
from argo_synth.core.scenarios.av2 import load_av2_scenario
from argo_synth.core.scene import Frame, Scenario
from argo_synth.core.sensor import SensorConfig
from argo_synth.core.synth import SynthConfig, SynthSummary, synthesize

__all__ = [
    "Frame",
    "MapInputError",
    "OutputError",
    "Scenario",
    "ScenarioError",
    "SensorConfig",
    "SynthConfig",
    "SynthError",
    "SynthSummary",
    "load_av1_csv_scenario",
    "load_av2_scenario",
    "procedural_scenario",
    "synthesize",
    "write_procedural_log",
]
