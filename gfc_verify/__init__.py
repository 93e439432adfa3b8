"""gfc_verify: numerical checks of the stability claims of a synchronous-DMPC UAV-swarm paper.

The data flow is one way: scenario -> problems -> dmpc (simulate) -> trace ->
claims and metrics -> report and plots.
"""

__version__ = "0.1.0"

from gfc_verify.claims import CLAIMS, FOLLOWER_CLAIMS, ClaimResult, check_all, check_theorem1
from gfc_verify.dmpc import simulate
from gfc_verify.scenario import ScenarioError, load_preset, load_scenario, resolve_scenario
from gfc_verify.trace import Trace

__all__ = [
    "__version__",
    "CLAIMS",
    "FOLLOWER_CLAIMS",
    "ClaimResult",
    "ScenarioError",
    "Trace",
    "check_all",
    "check_theorem1",
    "load_preset",
    "load_scenario",
    "resolve_scenario",
    "simulate",
]
