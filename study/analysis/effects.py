"""The effects of the paper's two-way mixed ANOVA, as every table of the analysis stage names them.

The ``effect`` column of the ANOVA, the aligned rank transform, the power tables and
``analysis.json``'s ``significant`` all use these names, in this order.
"""

from __future__ import annotations

from typing import Literal

Effect = Literal["within", "between", "interaction"]
"""An effect of the two-way mixed ANOVA: the within factor, the between factor, their interaction."""

EFFECTS: tuple[Effect, ...] = ("within", "between", "interaction")
"""The effects, in the order the tables list them."""
