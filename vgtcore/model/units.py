"""The units a model declares: names for its length and force, used in every label.

vgt never converts a number: a model's values must be in one consistent system (E in
force/length², A in length², loads in force, coordinates in length, density in mass per
length³ with gravity in length/s² such that density · A · length · g is a force; a yield
stress ``fy`` in force/length², a second moment of area ``I`` in length⁴). The
declared units only name what the numbers are, in every table column, plot axis and text
output. The default is SI: metres and newtons, so energies are joules.

In a model file: ``units = { length = "mm", force = "kN" }`` (either key may be left out;
it keeps its SI default). A unit name is letters and digits, starting with a letter
(``m``, ``mm``, ``in``, ``kN``, ``lbf``, ``µm``), so that it can end a column name
(``force_kN``, ``stroke_mm``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: a unit name: a letter, then letters or digits (Unicode letters allowed: µm)
UNIT_NAME = re.compile(r"[^\W\d_][^\W_]*")
#: the keys of the ``units`` table
UNIT_KEYS = ("length", "force")


@dataclass(frozen=True)
class Units:
    """The length and force unit names of a model (SI by default)."""

    length: str = "m"
    force: str = "N"

    @property
    def energy(self) -> str:
        """The unit of an energy (force · length): ``J`` for newtons and metres."""
        return "J" if self.is_si else f"{self.force}·{self.length}"

    @property
    def stress(self) -> str:
        """The unit of a stress (force / length²): ``Pa`` for newtons and metres."""
        return "Pa" if self.is_si else f"{self.force}/{self.length}²"

    @property
    def is_si(self) -> bool:
        return self.length == "m" and self.force == "N"

    def as_dict(self) -> dict[str, str]:
        return {"length": self.length, "force": self.force}


SI = Units()
