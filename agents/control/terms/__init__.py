"""Composable mission terms of the subsystem MPC.

Each module ``agents/control/terms/<name>.py`` exposes
``add_<name>(problem, ..., weight=...)`` that adds its columns/rows to a
:class:`~agents.control.problem.SubsystemProblem` and registers its objective
contribution under a term name (see ``SubsystemProblem.term_values``).
"""
