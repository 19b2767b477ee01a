"""Decentralized mixed-integer MPC on HiGHS (thesis sec. 2.3-2.5, 4.5.3).

Building blocks: :mod:`~agents.control.milp` (modelling layer, Big-M helpers),
:mod:`~agents.control.dynamics` (vehicle models), :mod:`~agents.control.distance`
(linearized distances, work area), :mod:`~agents.control.problem` (the
subsystem MPC skeleton) and the composable mission terms in
:mod:`agents.control.terms`.
"""
