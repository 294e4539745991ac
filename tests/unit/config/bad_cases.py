"""Bad scenarios, one case per rule: (id, scenario text, the key its error names, extra files)."""

from __future__ import annotations

from tests.unit.config.cases import BASE, MOVER, SLOT, edit

Case = tuple[str, str, str, dict[str, bytes]]

BAD: list[Case] = [
    # (id, scenario text, the key named, extra files)
    ("unknown top-level key", "colour = 1\n" + BASE, "colour", {}),
    ("unknown table", BASE + "[wind]\nspeed = 3\n", "wind", {}),
    (
        "unknown vessel key",
        edit("goal = [0.0, 1500.0]", "goal = [0.0, 1500.0]\nheading = 90"),
        "vessels[0].heading",
        {},
    ),
    ("unknown pd key", BASE + "[controller]\npd = { kq = 1.0 }\n", "controller.pd.kq", {}),
    (
        "unknown slot key",
        edit("priority = 1 }", "priority = 1, beta = 3 }"),
        "vessels[1].slot.beta",
        {},
    ),
    ("bool is not a number", BASE + "[run]\nduration = true\n", "run.duration", {}),
    ("string is not a number", BASE + '[controller]\nhorizon = "15"\n', "controller.horizon", {}),
    ("nan is not a number", BASE + "[controller]\nhorizon = nan\n", "controller.horizon", {}),
    ("seed must be an int", BASE + "[run]\nseed = 1.5\n", "run.seed", {}),
    ("name must be a string", BASE + "[run]\nname = 3\n", "run.name", {}),
    (
        "negative static radius",
        BASE + "[[obstacles.static]]\ncenter = [500.0, 500.0]\nradius = -1.0\n",
        "obstacles.static[0].radius",
        {},
    ),
    (
        "zero dynamic radius",
        BASE + "[[obstacles.dynamic]]\n" + MOVER + "radius = 0\n",
        "obstacles.dynamic[0].radius",
        {},
    ),
    (
        "negative slot distance",
        edit("distance = 120.0, angle_deg = 55.0", "distance = -5, angle_deg = 55.0"),
        "vessels[1].slot.distance",
        {},
    ),
    ("zero duration", BASE + "[run]\nduration = 0\n", "run.duration", {}),
    ("zero control interval", BASE + "[run]\ncontrol_interval = 0.0\n", "run.control_interval", {}),
    ("negative physics step", BASE + "[run]\nphysics_step = -0.05\n", "run.physics_step", {}),
    (
        "interval not a multiple",
        BASE + "[run]\ncontrol_interval = 1.0\nphysics_step = 0.3\n",
        "run.control_interval",
        {},
    ),
    ("zero horizon", BASE + "[controller]\nhorizon = 0\n", "controller.horizon", {}),
    (
        "zero prediction step",
        BASE + "[controller]\nprediction_step = 0\n",
        "controller.prediction_step",
        {},
    ),
    (
        "negative detection range",
        BASE + "[controller]\ndetection_range = -500\n",
        "controller.detection_range",
        {},
    ),
    ("zero safety range", BASE + "[controller]\nsafety_range = 0\n", "controller.safety_range", {}),
    (
        "safety beyond detection",
        BASE + "[controller]\nsafety_range = 600\n",
        "controller.safety_range",
        {},
    ),
    (
        "zero delta step",
        BASE + "[controller]\ndelta_step_deg = 0\n",
        "controller.delta_step_deg",
        {},
    ),
    ("zero rpm step", BASE + "[controller]\nrpm_step = 0\n", "controller.rpm_step", {}),
    ("area min above max", BASE + "[area]\nx = [100.0, 0.0]\n", "area.x", {}),
    ("area not a pair", BASE + "[area]\ny = [0.0]\n", "area.y", {}),
    ("loss above one", BASE + "[comms]\nloss = 1.5\n", "comms.loss", {}),
    ("negative jitter", BASE + "[comms]\njitter = -0.1\n", "comms.jitter", {}),
    ("negative latency", BASE + "[comms]\nlatency = -1\n", "comms.latency", {}),
    ("burst enter above one", BASE + "[comms]\nburst = { enter = 2.0 }\n", "comms.burst.enter", {}),
    (
        "burst leave below zero",
        BASE + "[comms]\nburst = { leave = -0.5 }\n",
        "comms.burst.leave",
        {},
    ),
    (
        "burst loss above one",
        BASE + "[comms]\nburst = { loss_in_burst = 1.1 }\n",
        "comms.burst.loss_in_burst",
        {},
    ),
    (
        "link loss above one",
        BASE + '[[comms.links]]\nfrom = "leader"\nto = "follower1"\nloss = 2\n',
        "comms.links[0].loss",
        {},
    ),
    ("no vessels", '[run]\nname = "x"\n', "vessels", {}),
    ("vessels not tables", "vessels = 3\n", "vessels", {}),
    (
        "no leader",
        edit(
            'role = "leader"',
            'role = "follower"\nslot = { distance = 1.0, angle_deg = 0.0, priority = 3 }',
        ).replace("goal = [0.0, 1500.0]\n", ""),
        "vessels",
        {},
    ),
    (
        "two leaders",
        edit('role = "follower"', 'role = "leader"\ngoal = [0.0, 1.0]').replace(
            "slot = { distance = 120.0, angle_deg = 55.0, priority = 1 }\n", ""
        ),
        "vessels",
        {},
    ),
    ("bad role", edit('role = "leader"', 'role = "boss"'), "vessels[0].role", {}),
    # several formations (issue 15): each has exactly one leader, a task changes one of them
    ("bad formation name", edit('id = "follower2"', 'id = "follower2"\nformation = "a b"'), "vessels[2].formation", {}),
    ("formation not a string", edit('id = "follower2"', 'id = "follower2"\nformation = 2'), "vessels[2].formation", {}),
    (
        "formation without a leader",
        edit('id = "follower2"', 'id = "follower2"\nformation = "other"'),
        "vessels[2].formation",
        {},
    ),
    (
        "formation with two leaders",
        BASE.replace('id = "leader"\n', 'id = "leader"\nformation = "a"\n')
        + '\n[[vessels]]\nid = "l2"\nformation = "a"\nrole = "leader"\nstart = [500.0, 0.0]\ngoal = [500.0, 1500.0]\n',
        "vessels[0].formation",
        {},
    ),
    (
        "task across formations",
        BASE
        + '\n[[vessels]]\nid = "l2"\nformation = "b"\nrole = "leader"\nstart = [500.0, 0.0]\ngoal = [500.0, 1500.0]\n'
        + '\n[[vessels]]\nid = "b1"\nformation = "b"\nrole = "follower"\nstart = [500.0, -100.0]\n'
        + "slot = { distance = 100.0, angle_deg = 0.0, priority = 1 }\n"
        + "\n[[tasks]]\nat = 10.0\nduration = 5.0\nslots = { follower1 = "
        + SLOT
        + ", b1 = { distance = 50.0, angle_deg = 0.0, priority = 1 } }\n",
        "tasks[0].slots.b1",
        {},
    ),
    ("duplicate ids", edit('id = "follower2"', 'id = "follower1"'), "vessels[2].id", {}),
    ("bad id characters", edit('id = "follower2"', 'id = "f/2"'), "vessels[2].id", {}),
    ("vessel without start", edit("start = [98.0, -69.0]\n", ""), "vessels[2].start", {}),
    ("leader without goal", edit("goal = [0.0, 1500.0]\n", ""), "vessels[0].goal", {}),
    (
        "follower without slot",
        edit("slot = { distance = 120.0, angle_deg = 55.0, priority = 1 }\n", ""),
        "vessels[1].slot",
        {},
    ),
    (
        "follower with a goal",
        edit('id = "follower1"', 'id = "follower1"\ngoal = [1.0, 2.0]'),
        "vessels[1].goal",
        {},
    ),
    (
        "leader with a slot",
        edit(
            "goal = [0.0, 1500.0]",
            "goal = [0.0, 1500.0]\nslot = " + SLOT,
        ),
        "vessels[0].slot",
        {},
    ),
    (
        "follower with max_rpm",
        edit('id = "follower1"', 'id = "follower1"\nmax_rpm = 3000.0'),
        "vessels[1].max_rpm",
        {},
    ),
    (
        "leader max_rpm above the model's",
        edit("goal = [0.0, 1500.0]", "goal = [0.0, 1500.0]\nmax_rpm = 4500.0"),
        "vessels[0].max_rpm",
        {},
    ),
    (
        "bad vessel model override",
        edit('id = "follower1"', 'id = "follower1"\nlength = -1.0'),
        "vessels[1].length",
        {},
    ),
    ("priority zero", edit("priority = 1 }", "priority = 0 }"), "vessels[1].slot.priority", {}),
    (
        "priority not an int",
        edit("priority = 1 }", "priority = 1.5 }"),
        "vessels[1].slot.priority",
        {},
    ),
    ("slot without angle", edit("angle_deg = 55.0, ", ""), "vessels[1].slot.angle_deg", {}),
    (
        "task for an unknown follower",
        BASE + "[[tasks]]\nat = 10.0\nduration = 5.0\nslots = { follower9 = " + SLOT + " }\n",
        "tasks[0].slots.follower9",
        {},
    ),
    (
        "task for the leader",
        BASE + "[[tasks]]\nat = 10.0\nduration = 5.0\nslots = { leader = " + SLOT + " }\n",
        "tasks[0].slots.leader",
        {},
    ),
    (
        "task with zero duration",
        BASE + "[[tasks]]\nat = 10.0\nduration = 0.0\nslots = { follower1 = " + SLOT + " }\n",
        "tasks[0].duration",
        {},
    ),
    (
        "overlapping tasks",
        BASE
        + "[[tasks]]\nat = 10.0\nduration = 20.0\nslots = { follower1 = "
        + SLOT
        + " }\n"
        + "[[tasks]]\nat = 20.0\nduration = 5.0\nslots = { follower1 = "
        + SLOT
        + " }\n",
        "tasks[1].at",
        {},
    ),
    (
        "link from an unknown vessel",
        BASE + '[[comms.links]]\nfrom = "ghost"\nto = "follower1"\n',
        "comms.links[0].from",
        {},
    ),
    (
        "link to itself",
        BASE + '[[comms.links]]\nfrom = "leader"\nto = "leader"\n',
        "comms.links[0].to",
        {},
    ),
    (
        "partition of an unknown vessel",
        BASE + '[[comms.partitions]]\nvessels = ["follower1", "ghost"]\nstart = 1.0\nend = 2.0\n',
        "comms.partitions[0].vessels[1]",
        {},
    ),
    (
        "partition ending before it starts",
        BASE + '[[comms.partitions]]\nvessels = ["follower1"]\nstart = 5.0\nend = 2.0\n',
        "comms.partitions[0].end",
        {},
    ),
    (
        "fault on an unknown vessel",
        BASE + '[[faults]]\nvessel = "ghost"\nkind = "kill"\nat = 1.0\n',
        "faults[0].vessel",
        {},
    ),
    (
        "unknown fault kind",
        BASE + '[[faults]]\nvessel = "follower1"\nkind = "explode"\nat = 1.0\n',
        "faults[0].kind",
        {},
    ),
    (
        "pause without duration",
        BASE + '[[faults]]\nvessel = "follower1"\nkind = "pause"\nat = 1.0\n',
        "faults[0].duration",
        {},
    ),
    (
        "restart with zero duration",
        BASE + '[[faults]]\nvessel = "follower1"\nkind = "restart"\nat = 1.0\nduration = 0.0\n',
        "faults[0].duration",
        {},
    ),
    ("weights as a list", BASE + "[controller]\nweights = [1.0, 2.0, 0.3, 2.0]\n", "controller.weights", {}),
    ("a weight of no term", BASE + "[controller.weights]\nspeed = 1.0\n", "controller.weights.speed", {}),
    (
        "negative weight",
        BASE + "[controller.weights]\nsafety = -2.0\n",
        "controller.weights.safety",
        {},
    ),
    (
        "all weights zero",
        BASE + "[controller.weights]\nattainability = 0\nsafety = 0\nstability = 0\nrapidity = 0\ntracking = 0\n",
        "controller.weights",
        {},
    ),
    ("yaw sign not one", BASE + "[vessel_model]\nyaw_sign = 0.5\n", "vessel_model.yaw_sign", {}),
    ("unknown vessel_model key", BASE + "[vessel_model]\nbeam = 2.6\n", "vessel_model.beam", {}),
    (
        "start inside a static circle",
        BASE + "[[obstacles.static]]\ncenter = [0.0, 30.0]\nradius = 40.0\n",
        "vessels[0].start",
        {},
    ),
    (
        "start within half a hull of a circle",
        BASE + "[[obstacles.static]]\ncenter = [0.0, 12.0]\nradius = 10.0\n",
        "vessels[0].start",
        {},
    ),
    (
        "goal inside a static circle",
        BASE + "[[obstacles.static]]\ncenter = [0.0, 1500.0]\nradius = 40.0\n",
        "vessels[0].goal",
        {},
    ),
    ("start outside the area", BASE + "[area]\nx = [10.0, 100.0]\n", "vessels[0].start", {}),
    (
        "dynamic start inside a circle",
        BASE
        + "[[obstacles.static]]\ncenter = [500.0, 500.0]\nradius = 40.0\n"
        + "[[obstacles.dynamic]]\nstart = [520.0, 500.0]\nheading_deg = 0\nspeed = 1\n",
        "obstacles.dynamic[0].start",
        {},
    ),
    (
        "dynamic id taken by a vessel",
        BASE + '[[obstacles.dynamic]]\nid = "leader"\n' + MOVER,
        "obstacles.dynamic[0].id",
        {},
    ),
    (
        "start inside a map circle",
        BASE + '[map]\ncircles = "m.csv"\n',
        "vessels[1].start",
        {"m.csv": b"-100, -70, 20\n"},
    ),
    ("missing map file", BASE + '[map]\ncircles = "nowhere.csv"\n', "map.circles", {}),
    (
        "malformed map line",
        BASE + '[map]\ncircles = "bad.csv"\n',
        "map.circles",
        {"bad.csv": b"# x, y, r\n500, 500, 40\n500, 500\n"},
    ),
    (
        "map line with zero radius",
        BASE + '[map]\ncircles = "bad.csv"\n',
        "map.circles",
        {"bad.csv": b"500, 500, 0\n"},
    ),
    (
        "binary map file",
        BASE + '[map]\ncircles = "bad.csv"\n',
        "map.circles",
        {"bad.csv": b"\xff\xfe\x00\x01"},
    ),
    ("inline map circle without radius", BASE + "[map]\ncircles = [[500.0, 500.0, 40.0], [1.0, 2.0]]\n", "map.circles[1]", {}),
    ("inline map circle of zero radius", BASE + "[map]\ncircles = [[500.0, 500.0, 0]]\n", "map.circles[0]", {}),
    ("map circles neither file nor list", BASE + "[map]\ncircles = 3\n", "map.circles", {}),
    (
        "zero map scale",
        BASE + '[map]\ncircles = "m.csv"\nscale = 0\n',
        "map.scale",
        {"m.csv": b"500, 500, 40\n"},
    ),
    (
        "random count negative",
        BASE + "[obstacles.random]\ncount = -1\n",
        "obstacles.random.count",
        {},
    ),
    (
        "random radius reversed",
        BASE + "[obstacles.random]\nradius = [60.0, 10.0]\n",
        "obstacles.random.radius",
        {},
    ),
    (
        "random radius zero",
        BASE + "[obstacles.random]\nradius = [0.0, 10.0]\n",
        "obstacles.random.radius",
        {},
    ),
    (
        "random x reversed",
        BASE + "[obstacles.random]\nx = [1000.0, 0.0]\n",
        "obstacles.random.x",
        {},
    ),
    ("toml syntax error", BASE + "[run\nname = 1\n", "", {}),
    ("empty file", "", "vessels", {}),
]
