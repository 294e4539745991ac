"""The viewer: a run's bus, logged to Rerun on the simulation-time timeline (`python -m fleet.viewer`).

On the ``sim_time`` timeline it logs:

- ``map/world/...``: the area, the leader's goal area, every obstacle (``obstacles/<id>``;
  fixed ones once, moving ones every tick), and per vessel (``vessels/<id>/...``) its hull
  at true size, a marker with its name and heading, its trail, its predicted trajectory
  (green, from its report's plan), its sub-target, its desired slot (followers) and its
  detection and safety ranges. ``map/world`` flips y, so that north is up in the 2D view.
- ``series/<q>/<id>`` for q in V, psi, n, delta, T, D, E: V, psi and n from the state,
  delta and T from the command; D and E computed from the states and obstacle reports with
  the simulator's own functions (`fleet.core.geometry.clearance`, `fleet.core.formation`),
  so they match ``timeseries.csv``.
- ``comms/...``: the staleness of each vessel's newest report at every tick, the mode each
  receiver used for each peer (`Command.peer_modes`), and counts of delivered and dropped
  peer reports as the receivers saw them; the nodes' end-of-run counters.
- ``events``: the events on the bus, agents lost, formation changes starting, and goals
  and collisions inferred at the control ticks.

Modules: `node` (the node's loop, `run`, `start_memory`), `handlers` (a handler per message
type), `ticks` and `collisions` (what a complete tick shows), `comms`, `event_log`, `scene`
(the layout and the static entities), `stream` (the recording being written), `sinks`
(ports, the native and web viewers), `recording` (entity names, reading a recording back),
`styles` (colours, shared with `fleet report`). Only the viewer imports rerun, and only
when a node runs or a recording is read, so these modules import cheaply without it.
"""
