"""What the thesis measured (SPEC 6, Table 1): the figures a bench run is put beside.

Core 2 Duo E6300 1.86 GHz, Radeon X1300, FPS capped at 20, U = cos(pi/3), lumps of 2
particles, at most 100 lumps. "in contact test" is the mean number of particles in the
contact tests (the thesis does not say whether lump particles are counted).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Table1Row", "TABLE1", "TABLE1_RINGS", "TABLE1_OVERRIDES", "FPS_CAP", "GOALS"]


@dataclass(frozen=True)
class Table1Row:
    rings: int
    vertices: int
    surface_particles: int
    in_contact_test: int  # mean
    fps: float


TABLE1: tuple[Table1Row, ...] = (
    Table1Row(10, 331, 1795, 670, 20),
    Table1Row(11, 397, 2173, 800, 20),
    Table1Row(12, 469, 2587, 960, 20),
    Table1Row(13, 547, 3037, 1130, 19),
    Table1Row(14, 631, 3523, 1300, 18),
    Table1Row(16, 817, 4603, 1700, 15),
    Table1Row(18, 1027, 5827, 2150, 11),
    Table1Row(20, 1261, 7195, 2650, 8),
)
TABLE1_RINGS: tuple[int, ...] = tuple(r.rings for r in TABLE1)
FPS_CAP = 20.0  # the thesis's frame cap

# The thesis's settings of Table 1 as config overrides (U = cos(pi/3)); its model had no
# second spawn condition (our overflow lumps), so Table 1 runs without it.
TABLE1_OVERRIDES = {"proposed.contact_cos": 0.5, "proposed.lump_particles": 2, "proposed.max_lumps": 100,
                    "proposed.overflow": False}

# The model issues' speed goals: the proposed model, single thread, steps/s at these vertices.
GOALS: dict[int, float] = {331: 1000.0, 1261: 500.0}


def row_for(rings: int) -> Table1Row | None:
    return next((r for r in TABLE1 if r.rings == rings), None)
