"""The scenario space: a frozen table of documented ranges, and its TOML file.

A :class:`ScenarioSpace` says how many agents, obstacles and steps, the
horizon N, the model and controller parameters of eq. (1)-(3) and (7)-(8),
the safety radius R, and which obstacle motions, topologies, references and
control laws may occur; every field is checked against its quantum and
bounds on construction (:class:`SpaceError`, naming the field).
:func:`loads_space`/:func:`load_space` read a space file and
:func:`space_toml` writes one.  What is drawn from a space is
:mod:`gfc_verify.strategies.draw`.
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from dataclasses import dataclass, fields

import gfc_verify.claim_names as claim_names
from gfc_verify.guards import TomlNestingError, parse_toml
from gfc_verify.scenario.load import ScenarioError, read_utf8
from gfc_verify.scenario.schema import INITIAL_PLAN_RULES, STRATEGIES

__all__ = [
    "SPACE_VERSION",
    "SUPPORTED_LAWS",
    "FOLLOWER_LAWS",
    "SLOT_PATTERNS",
    "MAX_FOLLOWER_AGENTS",
    "MOTIONS",
    "TOPOLOGIES",
    "REFERENCES",
    "INITIAL_PLANS",
    "NOMINAL",
    "SpaceError",
    "ScenarioSpace",
    "DEFAULT_SPACE",
    "FOLLOWER_SPACE",
    "loads_space",
    "load_space",
    "space_toml",
]


#: Version of the scenario-space file format read by :func:`loads_space`.
SPACE_VERSION = 1


#: Control laws a scenario may be drawn with: ``"leader"`` (every UAV runs
#: Algorithm 1), or follower groups under ``controller.strategy`` ``"member"``
#: (Algorithm 2, Theorem 2) or ``"group"`` (Algorithm 3, Theorem 3); named in
#: gfc_verify/claim_names.py, where ``hunt --help`` reads them without numpy.
SUPPORTED_LAWS = claim_names.SUPPORTED_LAWS


#: The laws that put followers in the scenario: the follower strategies
#: (``controller.strategy``, :data:`gfc_verify.scenario.STRATEGIES`).
FOLLOWER_LAWS = STRATEGIES


#: Formation slots d_irm of a group's followers, in multiples of 2R + spacing as
#: (x, y): a V behind the leader, a column behind it, a row abreast of it.  A group
#: of f followers takes the first f slots.
SLOT_PATTERNS: dict[str, tuple[tuple[int, int], ...]] = {
    "wedge": ((-1, -1), (-1, 1), (-2, -2), (-2, 2)),
    "line": ((-1, 0), (-2, 0), (-3, 0), (-4, 0)),
    "abreast": ((0, -1), (0, 1), (0, -2), (0, 2)),
}


#: Most UAVs in a follower scenario (leaders and followers), to keep it fast.
MAX_FOLLOWER_AGENTS = 6


# Lateral distance between two groups' leaders, in multiples of 2R + spacing:
# every slot pattern spans at most 2 either side of its leader.
_GROUP_PITCH = 5


#: Obstacle motions: a fixed axis, ``x0 + vx*t, y0 + vy*t``, or
#: ``y0 + A*sin(w*t)`` across the flight direction.
MOTIONS = ("static", "linear", "sinusoidal")


#: ``"complete"``: every pair communicates (eps^1 of eq. (44)); ``"random"``:
#: each pair's edge is kept or dropped independently.  Agents that do not
#: communicate cannot avoid each other (Problem 2 only knows its neighbours'
#: plans), so ``"random"`` leaves the hypotheses of Theorem 1's collision
#: avoidance; it is not in the default space.
TOPOLOGIES = ("complete", "random")


#: ``"fixed"``: a fixed point ``distance`` ahead; ``"straight"``: an input
#: reference (eq. (59)) flying at ``reference_speed`` along x; ``"weave"``:
#: the same with a lateral input ``a*sin(w*t)``; ``"spike"``: ``"straight"``
#: with the input raised to ``u_max + spike`` for one sample (outside U_i of
#: eq. (2), the reference admissibility a terminal set needs); ``"cruise"``: a
#: straight reference at exactly ``min(v_max, u_max)``, on the bound of Z_i.
#: The last two are not in the default space.
REFERENCES = ("fixed", "straight", "weave", "spike", "cruise")


#: The k = 0 plan rules (:data:`gfc_verify.scenario.INITIAL_PLAN_RULES`).
INITIAL_PLANS = INITIAL_PLAN_RULES


#: Shrink targets of the continuous parameters: the paper's Section 4.1 values
#: (eq. (49) and the text around it) where it gives one.
NOMINAL: dict[str, float] = {
    "tau_v": 3.0, "Ts": 0.2, "v_max": 15.0, "u_max": 15.0, "alpha": 1.0, "rho": 0.1,
    "p_position": 100.0, "p_velocity": 20.0, "R": 0.5, "spacing": 1.0, "distance": 10.0,
    "altitude": 3.0, "reference_speed": 1.0, "obstacle_radius": 1.0, "obstacle_height": 8.0,
    "beta": 1.0, "gamma": 0.9,
}


#: Shrink target of the follower horizon: Section 4.2's N_f = 3 (clipped into
#: the range); the other counts shrink to their low end.
NOMINAL_N_F = 3


# Frequencies (rad/s) of sinusoidal obstacles and weaving references, and the
# quanta of the derived quantities; fixed so that a space stays a short file.
_FREQUENCY_RANGE = (0.5, 2.0)


_FREQUENCY_QUANTUM = 0.5


_AMPLITUDE_QUANTUM = 0.1


_POSITION_QUANTUM = 0.5


_OBSTACLE_CLEARANCE = 0.5


@dataclass(frozen=True)
class _Spec:
    """How one field of a space is typed, bounded, quantised and documented."""

    kind: str  # "count" (int range), "range" (float range), "bound" (float), "choices"
    limits: tuple[float, float] | tuple[str, ...]
    quantum: float = 1.0
    unit: str = ""


_SPECS: dict[str, _Spec] = {
    "agents": _Spec("count", (1, 9)),
    "horizon": _Spec("count", (1, 20)),
    "steps": _Spec("count", (1, 200)),
    "obstacles": _Spec("count", (0, 6)),
    "vo_steps": _Spec("count", (0, 30)),
    "groups": _Spec("count", (1, 3)),
    "followers": _Spec("count", (1, len(SLOT_PATTERNS["wedge"]))),
    "N_f": _Spec("count", (2, 20)),
    "laws": _Spec("choices", SUPPORTED_LAWS),
    "slots": _Spec("choices", tuple(SLOT_PATTERNS)),
    "motions": _Spec("choices", MOTIONS),
    "topologies": _Spec("choices", TOPOLOGIES),
    "references": _Spec("choices", REFERENCES),
    "initial_plans": _Spec("choices", INITIAL_PLANS),
    "swaps": _Spec("count", (0, 4)),
    "corridor": _Spec("count", (0, 6)),
    "cross_edges": _Spec("count", (0, 4)),
    "spike": _Spec("range", (0.5, 20.0), 0.5, "m/s"),
    "tau_v": _Spec("range", (0.5, 20.0), 0.5, "1/s"),
    "Ts": _Spec("range", (0.05, 1.0), 0.05, "s"),
    "v_max": _Spec("range", (1.0, 50.0), 1.0, "m/s"),
    "u_max": _Spec("range", (1.0, 50.0), 1.0, "m/s"),
    "alpha": _Spec("range", (0.1, 100.0), 0.1),
    "rho": _Spec("range", (0.0, 100.0), 0.05),
    "p_position": _Spec("range", (1.0, 1e4), 1.0),
    "p_velocity": _Spec("range", (1.0, 1e4), 1.0),
    "R": _Spec("range", (0.1, 5.0), 0.1, "m"),
    "spacing": _Spec("range", (0.1, 10.0), 0.1, "m"),
    "distance": _Spec("range", (0.0, 200.0), 1.0, "m"),
    "altitude": _Spec("range", (-10.0, 50.0), 0.5, "m"),
    "reference_speed": _Spec("range", (0.1, 20.0), 0.1, "m/s"),
    "obstacle_radius": _Spec("range", (0.1, 20.0), 0.1, "m"),
    "obstacle_height": _Spec("range", (0.5, 100.0), 0.5, "m"),
    "beta": _Spec("range", (0.0, 10.0), 0.1),
    "gamma": _Spec("range", (0.05, 0.95), 0.05),
    "jitter": _Spec("bound", (0.0, 2.0), 0.05, "m"),
    "initial_speed": _Spec("bound", (0.0, 20.0), 0.1, "m/s"),
    "obstacle_speed": _Spec("bound", (0.1, 10.0), 0.1, "m/s"),
    "obstacle_lateral": _Spec("bound", (0.0, 50.0), 0.5, "m"),
}


class SpaceError(ScenarioError):
    """An invalid scenario space (file or :class:`ScenarioSpace` arguments).

    A subclass of :class:`~gfc_verify.scenario.ScenarioError`, so that the
    command line treats it as bad input (exit status 2); ``str(err)`` is one
    paragraph naming the file and the field.
    """

    def __str__(self) -> str:
        reason = " ".join(self.reason.split())
        if not reason.endswith((".", "?")):
            reason += "."
        if self.field is None:
            return f"scenario space file '{self.file}': {reason}"
        return f"scenario space file '{self.file}', field '{self.field}': {reason}"


def _describe(value: object) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, int | float):
        return f"{type(value).__name__} {value!r}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, list | tuple):
        return f"an array of length {len(value)}"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _grid(lo: float, hi: float, quantum: float) -> tuple[int, int]:
    """Integer range of the multiples of ``quantum`` in ``[lo, hi]``.

    The slack of 1e-9 quanta keeps ``0.3`` a multiple of ``0.1`` despite
    binary rounding.
    """
    return math.ceil(lo / quantum - 1e-9), math.floor(hi / quantum + 1e-9)


def _check_field(name: str, value: object) -> object:
    """Validate and normalise one field; raises ``SpaceError`` with file ``<python>``."""
    spec = _SPECS[name]

    def fail(reason: str) -> SpaceError:
        return SpaceError("<python>", name, reason)

    if spec.kind == "choices":
        if isinstance(value, str) or not isinstance(value, list | tuple):
            raise fail(f"must be an array of strings, got {_describe(value)}")
        allowed = ", ".join(f"'{c}'" for c in spec.limits)
        if not value:
            raise fail(f"must name at least one of {allowed}")
        for item in value:
            if item not in spec.limits:
                raise fail(f"each entry must be one of {allowed}, got {_describe(item)}")
        if len(set(value)) != len(value):
            raise fail(f"lists an option twice: {list(value)}")
        return tuple(value)
    lo_limit, hi_limit = spec.limits
    unit = f" {spec.unit}" if spec.unit else ""
    if spec.kind == "bound":
        if not _is_number(value) or not math.isfinite(value):
            raise fail(f"must be a finite number, got {_describe(value)}")
        if not lo_limit <= value <= hi_limit:
            raise fail(f"must lie in [{lo_limit:g}, {hi_limit:g}]{unit}, got {value!r}")
        return float(value)
    what = "integers" if spec.kind == "count" else "numbers"
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise fail(f"must be an array [low, high] of two {what}, got {_describe(value)}")
    for end in value:
        if spec.kind == "count" and (isinstance(end, bool) or not isinstance(end, int)):
            raise fail(f"must be an array [low, high] of two integers, got {_describe(end)}")
        if not _is_number(end) or not math.isfinite(end):
            raise fail(f"must be an array [low, high] of two finite numbers, got "
                       f"{_describe(end)}")
    lo, hi = value
    if lo > hi:
        raise fail(f"low end {lo!r} exceeds high end {hi!r}")
    if lo < lo_limit or hi > hi_limit:
        raise fail(f"must lie within [{lo_limit:g}, {hi_limit:g}]{unit}, got [{lo!r}, {hi!r}]")
    if spec.kind == "count":
        return (int(lo), int(hi))
    k_lo, k_hi = _grid(lo, hi, spec.quantum)
    if k_lo > k_hi:
        raise fail(f"[{lo!r}, {hi!r}] contains no multiple of its quantum {spec.quantum:g}"
                   f"{unit}; values are drawn on that grid")
    return (float(lo), float(hi))


@dataclass(frozen=True)
class ScenarioSpace:
    """The ranges scenarios are drawn from; every range is inclusive.

    Counts are ``(low, high)`` integer pairs, parameters ``(low, high)``
    float pairs drawn on a grid of round quanta (given in brackets), bounds
    single numbers b meaning ``[-b, b]``, and choices tuples of options
    whose first entry is the shrink target.  Pass keyword arguments to
    restrict the default space, e.g. ``ScenarioSpace(agents=(3, 3))``.

    Attributes
    ----------
    agents : (int, int)
        Number of UAVs (2-4) of a ``"leader"``-law scenario.
    horizon : (int, int)
        Prediction horizon N of Problem 2 (3-5).
    steps : (int, int)
        Simulated sampling periods (10-25).
    obstacles : (int, int)
        Number of cylinders (0-2).
    vo_steps : (int, int)
        Rows of the velocity-obstacle constraint (15) (0-8).
    laws : tuple of str
        Control law of each scenario, from :data:`SUPPORTED_LAWS` (default:
        ``"leader"`` only).
    groups : (int, int)
        Follower scenarios: number of groups, each with one leader (1-2).
    followers : (int, int)
        Follower scenarios: followers per group (1-3), drawn so that the
        scenario has at most :data:`MAX_FOLLOWER_AGENTS` UAVs.
    slots : tuple of str
        Follower scenarios: formation patterns of :data:`SLOT_PATTERNS`.
    N_f : (int, int)
        Follower scenarios: follower horizon N_f (2-4), also the tracking
        delay under ``"group"``.
    motions : tuple of str
        Obstacle motions, from :data:`MOTIONS`.
    topologies : tuple of str
        Communication graphs, from :data:`TOPOLOGIES` (default: complete only).
    references : tuple of str
        Reference kinds, from :data:`REFERENCES`.
    initial_plans : tuple of str
        k = 0 plan rules, from :data:`INITIAL_PLANS`.
    swaps : (int, int)
        Leader-law scenarios: head-on pairs (0-0, at most 4 and at most half
        the agents): two horizontally adjacent agents of the start grid whose
        formation targets p_r(0) + d_ir are each other's start position; every
        other agent's target is its own start.  A space with swaps may not
        name a follower law, and its smallest scenario must hold them all.
    corridor : (int, int)
        Cylinders in each of two static walls (0-0, at most 6), parallel to
        the flight direction x from x = 0 on, one each side of every start
        and desired position, ``jitter + R + r_s + 0.5`` m beyond the
        outermost one laterally: the agents fly between two rows of
        obstacles.  Counted on top of ``obstacles``.
    cross_edges : (int, int)
        Follower-law scenarios: symmetric formation-neighbour edges
        (``topology.neighbours``, also added to the communication graph)
        between followers of different groups (0-0, at most 4), breaking the
        ``within_group`` graph condition of :mod:`gfc_verify.claims.graph`.
        Needs at least two groups and no leader law; the smallest scenario
        (``groups[0]`` groups of ``followers[0]`` followers) must have room
        for ``cross_edges[0]`` such pairs.
    spike : (float, float)
        ``"spike"`` references: how far the one-sample input exceeds u_max
        (0.5-5 m/s [0.5]); the sample is drawn among k = 1 .. steps - 1.
    tau_v, Ts : (float, float)
        Eq. (1)-(3): velocity-loop constant (1-5 1/s [0.5]) and sampling
        period (0.1-0.3 s [0.05]).
    v_max, u_max : (float, float)
        Box bounds of Z_i and U_i, the same on each axis (3-15 m/s [1]).
        Drawn independently: u_max > v_max is allowed.
    alpha, rho : (float, float)
        Stage weights of eq. (8) (0.5-2 [0.1], 0-1 [0.05]).
    p_position, p_velocity : (float, float)
        Diagonal of the terminal weight P on positions (1-200 [1]) and
        velocities (1-50 [1]).
    R : (float, float)
        Safety radius (0.3-1 m [0.1]).
    spacing : (float, float)
        Room beyond 2R between neighbouring agents, at the start and in the
        formation (0.5-3 m [0.1]).
    distance : (float, float)
        How far ahead (x) the fixed reference point lies, and the depth of
        the band obstacles are placed in (5-20 m [1]).
    altitude : (float, float)
        Reference altitude (0-5 m [0.5]); agents start from z = 0 upwards.
    reference_speed : (float, float)
        Speed of the ``"straight"`` and ``"weave"`` references (0.5-3 m/s [0.1]).
    obstacle_radius, obstacle_height : (float, float)
        Threat radius r_s (0.5-2 m [0.1]) and top h_max (2-8 m [0.5]) of each
        cylinder, whose bottom is z = 0.
    beta, gamma : (float, float)
        Follower scenarios: formation weight beta of eq. (28) (0.5-2 [0.1])
        and gamma of (30) (0.5-0.95 [0.05]; at most [0.05, 0.95], strictly
        inside (0, 1)).
    jitter : float
        Bound on each start-position coordinate's offset from its grid cell
        (0.3 m [0.05]).
    initial_speed : float
        Bound on each initial velocity component (2 m/s [0.1]), further
        capped by ``min(v_max, u_max)``.
    obstacle_speed : float
        Bound on each velocity component of a linear obstacle and on the
        peak speed ``A*w`` of a sinusoidal one (1 m/s [0.1]).
    obstacle_lateral : float
        Bound on each obstacle's initial lateral position y0 (3 m [0.5]).
    """

    agents: tuple[int, int] = (2, 4)
    horizon: tuple[int, int] = (3, 5)
    steps: tuple[int, int] = (10, 25)
    obstacles: tuple[int, int] = (0, 2)
    vo_steps: tuple[int, int] = (0, 8)
    laws: tuple[str, ...] = ("leader",)
    groups: tuple[int, int] = (1, 2)
    followers: tuple[int, int] = (1, 3)
    slots: tuple[str, ...] = tuple(SLOT_PATTERNS)
    N_f: tuple[int, int] = (2, 4)
    motions: tuple[str, ...] = MOTIONS
    topologies: tuple[str, ...] = ("complete",)
    references: tuple[str, ...] = ("fixed", "straight", "weave")
    initial_plans: tuple[str, ...] = INITIAL_PLANS
    swaps: tuple[int, int] = (0, 0)
    corridor: tuple[int, int] = (0, 0)
    cross_edges: tuple[int, int] = (0, 0)
    spike: tuple[float, float] = (0.5, 5.0)
    tau_v: tuple[float, float] = (1.0, 5.0)
    Ts: tuple[float, float] = (0.1, 0.3)
    v_max: tuple[float, float] = (3.0, 15.0)
    u_max: tuple[float, float] = (3.0, 15.0)
    alpha: tuple[float, float] = (0.5, 2.0)
    rho: tuple[float, float] = (0.0, 1.0)
    p_position: tuple[float, float] = (1.0, 200.0)
    p_velocity: tuple[float, float] = (1.0, 50.0)
    R: tuple[float, float] = (0.3, 1.0)
    spacing: tuple[float, float] = (0.5, 3.0)
    distance: tuple[float, float] = (5.0, 20.0)
    altitude: tuple[float, float] = (0.0, 5.0)
    reference_speed: tuple[float, float] = (0.5, 3.0)
    obstacle_radius: tuple[float, float] = (0.5, 2.0)
    obstacle_height: tuple[float, float] = (2.0, 8.0)
    beta: tuple[float, float] = (0.5, 2.0)
    gamma: tuple[float, float] = (0.5, 0.95)
    jitter: float = 0.3
    initial_speed: float = 2.0
    obstacle_speed: float = 1.0
    obstacle_lateral: float = 3.0

    def __post_init__(self) -> None:
        for f in fields(self):
            # frozen: normalised values (lists to tuples, ints to floats) are set once here
            object.__setattr__(self, f.name, _check_field(f.name, getattr(self, f.name)))
        if self.groups[1] * (1 + self.followers[0]) > MAX_FOLLOWER_AGENTS:
            raise SpaceError(
                "<python>", "followers",
                f"{self.groups[1]} groups of one leader and at least {self.followers[0]} "
                f"followers exceed the {MAX_FOLLOWER_AGENTS} UAVs of a follower scenario",
            )
        follower_laws = [law for law in self.laws if law in FOLLOWER_LAWS]
        if self.swaps[1] > 0:
            if follower_laws:
                raise SpaceError("<python>", "swaps",
                                 f"head-on swaps are drawn among leader-law agents only; "
                                 f"laws also names {follower_laws[0]!r}")
            if 2 * self.swaps[0] > self.agents[0]:
                raise SpaceError("<python>", "swaps",
                                 f"{self.swaps[0]} head-on pairs need {2 * self.swaps[0]} "
                                 f"agents, but agents starts at {self.agents[0]}")
        if self.cross_edges[1] > 0:
            if "leader" in self.laws:
                raise SpaceError("<python>", "cross_edges",
                                 "cross-group edges join followers: laws may not name "
                                 "'leader'")
            if self.groups[0] < 2:
                raise SpaceError("<python>", "cross_edges",
                                 "cross-group edges need at least two groups; groups starts "
                                 f"at {self.groups[0]}")
            room = self.followers[0] ** 2 * self.groups[0] * (self.groups[0] - 1) // 2
            if self.cross_edges[0] > room:
                raise SpaceError("<python>", "cross_edges",
                                 f"{self.cross_edges[0]} cross-group edges do not fit the "
                                 f"{room} follower pairs of the smallest scenario")


#: The default space: small, fast scenarios (2-4 agents, N 3-5, 10-25 steps,
#: 0-2 obstacles, static or moving).
DEFAULT_SPACE = ScenarioSpace()


#: The default space of follower hunts: both follower laws, 1-2 groups of one
#: leader and 1-3 followers (at most 6 UAVs), 8-20 steps, otherwise the default.
FOLLOWER_SPACE = ScenarioSpace(laws=FOLLOWER_LAWS, steps=(8, 20))


# --- the scenario-space file ------------------------------------------------------


def loads_space(text: str, source_name: str = "<string>") -> ScenarioSpace:
    """Read a scenario space from TOML text.

    The file holds ``version = 1`` and any subset of the fields of
    :class:`ScenarioSpace` as top-level keys (ranges as ``[low, high]``,
    choices as arrays of strings); omitted fields keep their defaults.

    Parameters
    ----------
    text : str
        The TOML document.
    source_name : str, optional
        Name used in error messages.

    Returns
    -------
    ScenarioSpace

    Raises
    ------
    SpaceError
        For a syntax error, a missing or wrong version, an unknown key (with
        the closest valid key suggested) or an invalid value.
    """
    try:
        raw = parse_toml(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpaceError(source_name, None, f"TOML syntax error: {exc}") from None
    except TomlNestingError as exc:
        raise SpaceError(source_name, None, str(exc)) from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise SpaceError(source_name, None, f"TOML value error: {str(exc)[:120]}") from None
    if "version" not in raw:
        raise SpaceError(source_name, "version",
                         f"missing required key; add 'version = {SPACE_VERSION}' at the top")
    version = raw.pop("version")
    if isinstance(version, bool) or version != SPACE_VERSION:
        raise SpaceError(source_name, "version",
                         f"unsupported version {version!r}; this gfc_verify reads version "
                         f"{SPACE_VERSION}")
    valid = [f.name for f in fields(ScenarioSpace)]
    for key in raw:
        if key not in valid:
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"valid keys are {', '.join(valid)}."
            raise SpaceError(source_name, key, f"unknown key '{key}'; {hint}")
    try:
        return ScenarioSpace(**raw)
    except SpaceError as exc:
        raise SpaceError(source_name, exc.field, exc.reason) from None


def load_space(path: str | os.PathLike) -> ScenarioSpace:
    """Read a scenario-space TOML file; see :func:`loads_space`.

    Raises
    ------
    SpaceError
        If the file cannot be read, is not UTF-8, or is invalid.
    """
    name = os.fspath(path)
    text = read_utf8(path, SpaceError)
    return loads_space(text, name)


def space_toml(space: ScenarioSpace) -> str:
    """Render a space as a file that :func:`loads_space` reads back equal."""

    def value(v: object) -> str:
        if isinstance(v, tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, str):
            return f'"{v}"'
        return repr(v)

    lines = ["# gfc_verify scenario space", f"version = {SPACE_VERSION}"]
    lines += [f"{f.name} = {value(getattr(space, f.name))}" for f in fields(space)]
    return "\n".join(lines) + "\n"
