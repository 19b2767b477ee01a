"""The per-vehicle agent (thesis sec. 4.3, Fig. 4.1).

* :mod:`agents.agent.cascade` -- the pure dynamic data-driven cascade: estimate
  -> design -> MPC, measurement store, checkpoint penalties, commands, faults.
  No I/O, no clocks: time and solver timers are injected.
* :mod:`agents.agent.process` -- the agent process: wires the cascade to Zenoh
  and to a vehicle port (``skyplume agent``).
* :mod:`agents.agent.report` -- re-export of AgentEvent / AgentReport (defined in
  :mod:`agents.protocol.messages`).
"""
