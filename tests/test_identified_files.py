"""The shipped aircraft files hold what ``wingman identify NAME --write`` measures now.

Every number of ``[authority]``, ``[gains]``, ``[stall]`` and ``[pointmass]`` is identified on
the pinned JSBSim (:func:`aircraft.identify.identify`); a file that drifted from it (a JSBSim
upgrade, a change of the procedure or of the file) fails here with the fields that moved.
"""

import dataclasses
import math

import pytest
from wingman.aircraft.identify import identify
from wingman.validation.loop.scenario import load_aircraft

TABLES = ("authority", "gains", "stall", "pointmass")
REL_TOL = 1e-6  # the files hold the identified floats as written (repr); JSBSim is deterministic
ABS_TOL = 1e-9


def _numbers(value, name: str):
    """(dotted name, number) for every number of a table, arrays element by element."""
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            yield from _numbers(getattr(value, f.name), f"{name}.{f.name}")
    elif isinstance(value, tuple | list):
        for i, v in enumerate(value):
            yield from _numbers(v, f"{name}[{i}]")
    elif isinstance(value, bool | int | float):
        yield name, float(value)


def drift(shipped, identified) -> list[str]:
    """The fields whose shipped value differs from the identified one beyond the tolerance."""
    moved = []
    for table in TABLES:
        a = dict(_numbers(getattr(shipped, table), table))
        b = dict(_numbers(getattr(identified, table), table))
        if a.keys() != b.keys():
            moved.append(f"{table}: fields {sorted(a.keys() ^ b.keys())}")
            continue
        moved += [
            f"{k}: file {a[k]!r}, identified {b[k]!r}"
            for k in a
            if not math.isclose(a[k], b[k], rel_tol=REL_TOL, abs_tol=ABS_TOL)
        ]
    return moved


def test_drift_names_the_field_that_moved():
    c172p = load_aircraft("c172p")
    moved = dataclasses.replace(
        c172p, gains=dataclasses.replace(c172p.gains, bank_p=c172p.gains.bank_p * 1.001)
    )
    assert drift(c172p, c172p) == []
    assert [line.split(":")[0] for line in drift(c172p, moved)] == ["gains.bank_p"]


@pytest.mark.parametrize("name", ["c172p", "c172x", "J3Cub", "aerosonde"])  # 5-10 s each
def test_the_shipped_file_is_what_identify_writes(name):
    shipped = load_aircraft(name)
    identified, _ = identify(shipped)
    assert drift(shipped, identified) == []
