"""Headless missions (``skyplume simulate``): process table, supervisor, collection, result.

* :mod:`skyplume.simulate.processes` -- the declarative process table and the
  supervisor that starts and watches it;
* :mod:`skyplume.simulate.world` -- the world process entry point;
* :mod:`skyplume.simulate.runner` -- one simulated mission end to end: Zenoh
  router, mission queryable, processes, collection over Zenoh;
* :mod:`skyplume.simulate.result` -- the result document (DESIGN.md 2.3) and
  its PNG summary.
"""
