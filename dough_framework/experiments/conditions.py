"""The conditions of the paper's experiments: the factors and their named levels."""

from __future__ import annotations

from dataclasses import dataclass

#: The factors of the paper's experiments, in table order (Hydra config groups).
FACTORS: tuple[str, ...] = ("material", "start_point", "end_point", "shrink", "target")
#: Paper target sizes (diameter, inch) by config name.
TARGET_INCHES: dict[str, float] = {"t3_5": 3.5, "t4_0": 4.0, "t4_5": 4.5}


@dataclass(frozen=True, order=True)
class Condition:
    """One cell of the paper's experiment grids (config names, e.g. ``play_doh``)."""

    material: str
    start_point: str
    end_point: str
    shrink: str
    target: str

    def get(self, factor: str) -> str:
        value: str = getattr(self, factor)
        return value
