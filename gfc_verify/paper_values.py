"""The numbers the paper prints for its own scenarios, so reports can set ours beside them.

Section 4.1 (Figs. 2-4, Table 2) and Section 4.2 (Figs. 7-8).  Keyed by the
preset that reproduces each scenario; a preset modified by ``--set`` or
``--drop`` is no longer the paper's scenario, and reports say so.

Units: seconds for settling times, metres for distances.
"""

from __future__ import annotations

import math

__all__ = ["PAPER_VALUES", "TABLE2", "paper_values_for"]

#: Table 2: seconds to enter the 21 m formation band (47) and the 7 m
#: tracking band (48) on the Section 4.1 scenario, per law as the paper names it.
TABLE2 = {
    "APF [10]": {"t_formation": 7.4, "t_tracking": 7.2},
    "Consensus [15]": {"t_formation": 6.8, "t_tracking": 7.7},
    "DMPC (proposed)": {"t_formation": 6.4, "t_tracking": 6.7},
}

_SECTION_41 = {
    "source": "Section 4.1, Fig. 3 and Table 2",
    "t_formation": 6.4,
    "t_tracking": 6.7,
    "d_ij_min": 2.0 * math.sqrt(2.0),
    "d_obs_min": 3.5,
}
_SECTION_42 = {
    "source": "Section 4.2, Figs. 7-8",
    "d_ij_min": 1.28,
    "d_obs_min": 2.5,
}

#: Per preset: the paper's values of the report's metrics (absent: not printed).
PAPER_VALUES = {
    "paper-4.1": _SECTION_41,
    "paper-4.1-leader": _SECTION_41,
    "paper-4.2-member": _SECTION_42,
    "paper-4.2-group": _SECTION_42,
}


def paper_values_for(name: str) -> dict | None:
    """The paper's values for the scenario named ``name``, or None if it prints none."""
    return PAPER_VALUES.get(name)
