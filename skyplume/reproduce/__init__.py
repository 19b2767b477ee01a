"""Reproductions of the thesis' figures (``skyplume reproduce``).

FIGURES maps a figure name to ``(module, function)``; the function takes the
parsed CLI namespace (``runs``, ``seed``, ``out``, ``no_progress``, ...) and
returns the list of files it wrote.
"""

from __future__ import annotations

FIGURES: dict[str, tuple[str, str]] = {}
FIGURES.update({f"fig3.{n}": ("skyplume.reproduce.ch3", f"fig3_{n}") for n in (5, 8, 12, 13, 14)})
FIGURES["patrol"] = ("skyplume.reproduce.patrol", "run")
FIGURES.update({f"fig2.{n}": ("skyplume.reproduce.ch2", f"fig2_{n}") for n in (8, 9)})
FIGURES.update({f"fig4.{n}": ("skyplume.reproduce.ch4", f"fig4{n}") for n in (9, 10, 13)})
