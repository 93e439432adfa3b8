"""The comparison laws of Table 2: APF [10] and consensus + APF [15].

Each is one module with a law class and its documented gains, registered with
:func:`gfc_verify.dmpc.register_law` on import, so ``simulate(scenario,
law="apf")`` runs it on the same model (3), bounds and scenario as the paper's
laws and records it in the same Trace (``law`` = ``"apf"`` or ``"consensus"``).
The laws are explicit (one velocity command per step, no optimisation), so the
trace's plans are one step long and its status is ``"explicit"``.
"""

from gfc_verify.baselines.apf import APF_GRID, APFGains, APFLaw, register_apf
from gfc_verify.baselines.common import BaselineLaw, RepulsionGains, repulsion
from gfc_verify.baselines.consensus import (
    CONSENSUS_GRID,
    ConsensusGains,
    ConsensusLaw,
    register_consensus,
)

__all__ = [
    "APF_GRID",
    "APFGains",
    "APFLaw",
    "BaselineLaw",
    "CONSENSUS_GRID",
    "ConsensusGains",
    "ConsensusLaw",
    "RepulsionGains",
    "register_apf",
    "register_consensus",
    "repulsion",
]
