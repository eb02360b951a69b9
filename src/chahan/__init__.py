"""chahan (炒飯): fried rice in a frying pan, a real-time granular model for VR cooking lessons.

    import math, chahan
    sim = chahan.Simulation(chahan.load_config(), model="conventional")
    sim.step(chahan.Control.from_tilt(math.radians(20), 0.0))
    sim.heights, sim.grid.positions, sim.volumes()
"""

__version__ = "0.1.0"

from chahan.config import Config, load_config  # noqa: E402
from chahan.control import Control  # noqa: E402
from chahan.errors import ConfigError, TraceError, UserError  # noqa: E402
from chahan.simulation import MODELS, Simulation  # noqa: E402
from chahan.traces import read_trace, scenario  # noqa: E402

__all__ = ["Config", "ConfigError", "Control", "MODELS", "Simulation", "TraceError", "UserError", "load_config",
           "read_trace", "scenario", "__version__"]
