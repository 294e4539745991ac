"""Frozen parameter sets built once from a scenario; nothing writes to them.

Units are SI inside the program: angles in radians, thruster speeds in r/min (the paper's
tables use r/min, and the thrust law is written for r/s internally in `model.py`). The
scenario file spells degrees as ``*_deg``; `fleet.config.scenario` converts them on loading.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class VesselModel:
    """Hull, propulsion and actuator parameters of one vessel (eq. 1-3, docs/paper-notes.md "The hull")."""

    length: float = 7.02
    m11: float = 2530.0
    m22: float = 2990.0
    m33: float = 10626.0
    d11: float = 598.4
    d22: float = 8000.0
    d33: float = 40000.0
    rho: float = 1025.0
    propeller_diameter: float = 0.30
    k_t: float = 0.20
    thrust_deduction: float = 0.10
    steering_zeta: float = 0.8
    steering_omega: float = 2.0
    steering_gain: float = 1.0
    max_delta: float = 0.5235987755982988  # rad (30 deg)
    max_rpm: float = 4000.0
    # r/min: the most astern thrust (n < 0) the thruster gives, used only to back out of a
    # wedge (`vessel_agent.escape`; not in the paper, whose n >= 0); 0: ahead only
    astern_rpm: float = 1500.0
    rpm_rate: float = 400.0  # r/min per s
    delta_rate: float = 0.08726646259971647  # rad/s (5 deg/s)
    yaw_sign: float = 1.0  # +1: the paper's tau_r = +T sin(d_r) L/2 (a bow pod); -1 a stern pod
    # Windage (not in the paper; the plant only, `fleet.core.disturbance`): a 7 m open USV
    # with a low console, about 1.4 m of freeboard and superstructure over 7 m.
    frontal_area: float = 3.0  # m^2, A_F
    lateral_area: float = 10.0  # m^2, A_L
    wind_cx: float = 0.6  # surge coefficient c_x (Fossen's range 0.5-0.9)
    wind_cy: float = 0.8  # sway coefficient c_y (0.7-0.95)
    wind_cn: float = 0.1  # yaw coefficient c_n (0.05-0.2), moment arm L


@dataclass(frozen=True)
class PD:
    """Sub-target PD regulator (eq. 14); off when the hazard B is below `hazard_gate`."""

    kp: float = 1.0
    kd: float = 0.3
    max_correction: float = 60.0
    hazard_gate: float = 0.9
    # with `formation = "track"` (`vessel_agent.subtarget`): the PD goes on again only at
    # hazard_gate + gate_band; B rises at most hazard_release per s; the sub-target moves at
    # most target_slew m/s beyond the leader's own motion
    gate_band: float = 0.05
    hazard_release: float = 1.0
    target_slew: float = 10.0


@dataclass(frozen=True)
class Weights:
    """Weight of each cost term in J (eq. 11), by the term's name. Table 1 of the paper gives
    (1, 2, 1, 0.5); every shipped scenario uses (1, 2, 0.3, 2): docs/paper-notes.md says why."""

    attainability: float = 1.0  # f1, towards the target
    safety: float = 2.0  # f2, clearance from obstacles and peers
    stability: float = 0.3  # f3, small rudder
    rapidity: float = 2.0  # f4, keep speed
    tracking: float = 6.0  # f5 (not in the paper): a follower stays on its slot's predicted track
    colregs: float = 0.0  # f6 (not in the paper): the COLREGs rules 13-17 against target ships; 0 = off


@dataclass(frozen=True)
class Colregs:
    """Settings of the COLREGs term f6 (`vessel_agent.colregs`); its weight is `Weights.colregs`.

    A moving obstacle is a target ship when its CPA from the present states is nearer than
    `cpa_distance` (hull to edge) within `cpa_time`; the risk rises linearly to 1 as either
    shrinks to 0. Each vessel keeps the situation, its own course and its speed from when it
    first detected a target ship, and judges its candidates against those: a give-way or
    head-on vessel owes a course change to starboard of `alter` (or, giving way, a slow-down
    by `slow`); a stand-on vessel keeps course and speed until the target is within
    `act_range` (centres) or `act_time` of the CPA (rule 17 (b): the target here never gives
    way), then acts, never to port.
    """

    cpa_distance: float = 200.0  # m
    cpa_time: float = 120.0  # s
    act_range: float = 140.0  # m, centre distance
    act_time: float = 6.0  # s
    alter: float = 0.3490658503988659  # rad (20 deg): a clear course change (rule 8 (b))
    slow: float = 0.3  # a clear slow-down, as a share of the speed at detection
    turn_scale: float = 0.5235987755982988  # rad (30 deg): a turn to port this large violates fully
    pass_distance: float = 50.0  # m: overtaking, closer than this at the CPA pays


@dataclass(frozen=True)
class Controller:
    """FCS-MPC and formation settings shared by every vessel (Table 1)."""

    horizon: float = 15.0
    prediction_step: float = 0.5
    detection_range: float = 500.0
    safety_range: float = 200.0
    delta_step: float = 0.017453292519943295  # rad (1 deg)
    rpm_step: float = 100.0
    weights: Weights = field(default_factory=Weights)
    rpm_margin: float = 500.0
    pd: PD = field(default_factory=PD)
    goal_radius: float = 30.0
    deform_spacing: float = 20.0  # d_i of eq. 18, m
    peer_margin: float = 10.0  # extra radius around a peer's hull in the safety term, m
    steering: str = "hold"  # how a candidate's steering evolves over the horizon: "hold" | "ramp"
    lag_tolerance: float = 8.0  # m astern of its slot before a follower holds the leader back
    follow_trail: bool = True  # a follower whose sub-target is behind land sails in the leader's wake
    detour: bool = True  # whoever leads off a route aims f1 past a circle that blocks the line to its goal
    detour_margin: float = 20.0  # m added to a circle (and the hull) when aiming past it
    peer_range: float = 60.0  # m: a peer nearer than this counts in the safety term (scaled to d_r)
    report_timeout: float = 5.0  # s: a peer report older than this is stale
    command_timeout: float = 3.0  # s: the plant winds the thruster down after this
    # "track": followers score their slot's predicted track (f5) and may slow down; "paper":
    # the paper's end-point attainability only, held thrust within one interval's rate
    formation: str = "track"
    tracking_scale: float = 30.0  # m: f5 = scale / (scale + mean distance to the slot's track)
    speed_levels: int = 3  # extra held thrust levels below the grid for followers ("track")
    wait_span: float = 100.0  # m of lag past lag_tolerance at which the leader is slowest ("track")
    wait_floor: float = 0.5  # the least share of its own speed the leader slows to ("track")
    change_rate: float = 3.0  # m/s a slot may move during a formation change ("track")
    change_stagger: float = 40.0  # m apart mid-change that slots of successive priority ranks pass ("track")
    change_ahead: float = 1.0  # m/s a changing slot may move forward relative to the leader ("track")
    # rad: in a decision that can afford it, a follower's candidates end heading within this of
    # its slot's course ("track"; pi: off; `vessel_agent.cost.heading_window`)
    heading_window: float = 1.5707963267948966  # (90 deg)
    # rad the window widens by past the least offset any candidate can end at, for a follower
    # turned away already (it turns back the short way)
    window_slack: float = 0.5235987755982988  # (30 deg)
    # m: the window gives way to a safer candidate outside it only when its own best f2 is below this
    window_clear: float = 50.0
    # rad a follower's heading may turn one way against its leader's course before its decision
    # also weighs ramped rudder candidates (2 pi: off; `vessel_agent.turning`)
    unwind_after: float = 3.141592653589793  # (180 deg)
    # rad: rudder angles a follower ("track") may also ease to at the rate limit and then hold
    # (`vessel_agent.control_set.easing`); empty: off
    steer_to: tuple[float, ...] = (0.0,)
    wait_timeout: float = 60.0  # s: a follower whose lag has not shrunk this long stops counting
    wait_budget: float = 30.0  # s of its arrival the leader gives up to wait, at most, in a run ("track")
    # a follower closing on its slot at this share or more of what it could, in open water, holds
    # the leader back free of wait_budget ("track"; `vessel_agent.lead.waiting_limit`; higher is stricter)
    wait_closing: float = 0.3
    # whoever leads ("track") keeps only candidates along which no follower's slot moves faster than
    # this share of that follower's top speed, unless that costs safety (0: off; `vessel_agent.cost.formation_window`)
    slot_speed: float = 1.0
    slot_slack: float = 0.5  # m/s past the least excess the formation window also keeps
    route: bool = True  # whoever leads steers along a route planned round the circles it knows
    route_lookahead: float = 150.0  # m along the route ahead of the leader that its f1 aims at
    colregs: Colregs = field(default_factory=Colregs)
    estimate_current: bool = False  # each vessel estimates its drift from its own motion and adds it to its rollouts
    estimate_time: float = 20.0  # s: the time constant of that estimate's low-pass filter
    escape: bool = True  # a vessel wedged against land backs out astern (`vessel_agent.escape`; needs astern_rpm > 0)


DEFAULT_FORMATION = "fleet"  # the one formation of a scenario whose vessels name none


@dataclass(frozen=True)
class Slot:
    """A follower's place in the formation: distance d, angle beta, priority k (eq. 12, 17)."""

    distance: float
    angle: float  # rad
    priority: int


@dataclass(frozen=True)
class Vessel:
    """One vessel of the fleet with its own model (scenario defaults plus overrides)."""

    id: str
    role: str  # "leader" | "follower"
    start: tuple[float, float]
    heading: float  # rad
    model: VesselModel
    goal: tuple[float, float] | None = None
    max_rpm: float | None = None  # the leader's own limit n_Lm
    slot: Slot | None = None
    formation: str = DEFAULT_FORMATION  # the formation it sails in (`fleet.core.groups`)


@dataclass(frozen=True)
class Circle:
    """A fixed circular obstacle."""

    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class Mover:
    """A dynamic obstacle moving on a straight line at constant speed."""

    id: str
    start: tuple[float, float]
    heading: float  # rad
    speed: float
    radius: float


@dataclass(frozen=True)
class RandomField:
    """Seeded random circles (Test one)."""

    count: int
    radius: tuple[float, float]
    x: tuple[float, float]
    y: tuple[float, float]
    clearance: float = 60.0


@dataclass(frozen=True)
class Task:
    """A formation transformation (eq. 21) from `at` over `duration` to new slots."""

    at: float
    duration: float
    slots: dict[str, Slot]


@dataclass(frozen=True)
class Burst:
    """Gilbert-Elliott burst loss: P(good->bad), P(bad->good), loss while bad."""

    enter: float = 0.0
    leave: float = 1.0
    loss_in_burst: float = 1.0


@dataclass(frozen=True)
class Link:
    """A per-link override of the comms defaults (None keeps the default)."""

    src: str
    dst: str
    loss: float | None = None
    latency: float | None = None
    jitter: float | None = None


@dataclass(frozen=True)
class Partition:
    """Vessels that hear nothing and are heard by no one in [start, end)."""

    vessels: tuple[str, ...]
    start: float
    end: float


@dataclass(frozen=True)
class Comms:
    """Fault injection on vessel-to-vessel reports, in simulation time."""

    latency: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    burst: Burst | None = None
    links: tuple[Link, ...] = ()
    partitions: tuple[Partition, ...] = ()


@dataclass(frozen=True)
class Fault:
    """A process fault: kill, pause or restart one vessel's agent."""

    vessel: str
    kind: str
    at: float
    duration: float = 0.0


@dataclass(frozen=True)
class Environment:
    """Disturbances of the plant (`world_sim.plant`); no controller is told of them.

    Directions are where the water and the air move *towards*, in the project frame (from
    +x, counter-clockwise), for both: a wind "from the north" in the meteorological sense has
    direction -90 deg here. The current is `current_speed` along `current_direction` plus a
    first-order Gauss-Markov part, each component with stationary standard deviation
    `current_sigma` and time constant `current_tau`, seeded from `Run.seed`.
    """

    current_speed: float = 0.0  # m/s
    current_direction: float = 0.0  # rad
    current_sigma: float = 0.0  # m/s
    current_tau: float = 300.0  # s
    wind_speed: float = 0.0  # m/s, the true wind at the hull
    wind_direction: float = 0.0  # rad

    @property
    def active(self) -> bool:
        """Whether anything disturbs the plant (else the plant is the paper's, bit for bit)."""
        return self.current_speed > 0.0 or self.current_sigma > 0.0 or self.wind_speed > 0.0


@dataclass(frozen=True)
class Evaluation:
    """How encounters are ranked and judged after a run (``[evaluation]``; fleet/core/encounters.py).

    Distances are edge clearances: the centre distance less each party's size (a vessel's
    half length, an obstacle's radius), so that a clearance below 0 is the simulator's
    collision for vessel pairs (centres nearer than the mean length) and for obstacles (edge
    nearer than half the length) alike.
    """

    encounter: float = 100.0  # m: a pair whose clearance at CPA is below this had an encounter
    near_miss: float = 10.0  # m: ... below this, a near miss
    collision: float = 0.0  # m: ... below this, a collision (0: the simulator's own criterion)
    alter: float = 0.2617993877991494  # rad (15 deg): a course change this large is "readily apparent" (rule 8(b))
    slow: float = 0.25  # a speed drop by this share of the speed at detection is a clear action
    action_range: float = 150.0  # m centre distance: the give-way vessel has acted by now; the stand-on one holds until now


@dataclass(frozen=True)
class Run:
    name: str = "scenario"
    duration: float = 400.0
    seed: int = 7
    control_interval: float = 1.0
    physics_step: float = 0.05


@dataclass(frozen=True)
class Scenario:
    """A whole validated scenario."""

    run: Run
    area: tuple[tuple[float, float], tuple[float, float]]
    vessel_model: VesselModel
    controller: Controller
    vessels: tuple[Vessel, ...]
    random_field: RandomField | None = None
    static: tuple[Circle, ...] = ()
    dynamic: tuple[Mover, ...] = ()
    map_circles: tuple[Circle, ...] = ()  # loaded from [map] and scaled
    tasks: tuple[Task, ...] = ()
    comms: Comms = field(default_factory=Comms)
    faults: tuple[Fault, ...] = ()
    environment: Environment = field(default_factory=Environment)
    evaluation: Evaluation = field(default_factory=Evaluation)
    source: str = ""  # the file it came from
    text: str = ""  # the TOML as run, overrides applied

    @property
    def leader(self) -> Vessel:
        """The first formation's leader: the scenario's leader when it has one formation."""
        return next(v for v in self.vessels if v.role == "leader")

    def vessel(self, vessel_id: str) -> Vessel:
        return next(v for v in self.vessels if v.id == vessel_id)
