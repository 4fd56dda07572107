"""The parameter-section walkers of gaitangles.io.c3d_format: the lean walk every read
uses, and the checked walk that names a damaged section's first problem.

Oracle: the checked walk (every check in file order, the messages the readers give). The
lean walk must return exactly its entries on every sound section, and give up (None) on
every section the checked walk refuses; the readers then raise the checked walk's message.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHARED_DATA, TESTS_DATA

from gaitangles.errors import InvalidFileError
from gaitangles.io.c3d_format import (
    PROCESSOR_SGI,
    _walk,
    _walk_checked,
    _walk_lean,
    check_c3d_layout,
)


def _sections() -> list[tuple[str, bytes, int]]:
    """(name, parameter section, processor) of every real C3D at hand."""
    paths = sorted(SHARED_DATA.rglob("*.c3d")) or sorted(TESTS_DATA.glob("*.c3d"))
    out = []
    for p in paths:
        try:
            lay = check_c3d_layout(p, big_endian=True)
        except Exception:  # noqa: BLE001 - a file the layout refuses has no sound section
            continue
        out.append((p.name, lay.section, lay.processor))
    return out


SECTIONS = _sections()


def test_there_are_sections() -> None:
    assert len(SECTIONS) >= 3


@pytest.mark.parametrize("name,section,processor", SECTIONS, ids=[s[0] for s in SECTIONS])
def test_lean_walk_equals_checked_walk_on_real_files(name: str, section: bytes,
                                                     processor: int) -> None:
    lean = _walk_lean(section, processor == PROCESSOR_SGI)
    assert lean is not None
    assert lean == _walk_checked(section, processor, name)


def _outcome(section: bytes, processor: int) -> tuple[str, object]:
    try:
        return "ok", _walk_checked(section, processor, "f.c3d")
    except InvalidFileError as exc:
        return "error", str(exc)


def test_lean_walk_gives_up_wherever_the_checked_walk_refuses() -> None:
    """Damaged sections (random bytes changed, cut short, read with the other byte order):
    whenever the lean walk answers, the checked walk answers the same; whenever the
    checked walk refuses, the lean walk gives up and _walk raises the checked message."""
    rng = np.random.default_rng(15)
    seen = {"lean": 0, "gave up, refused": 0, "gave up, read": 0}
    for name, section, processor in SECTIONS[:12]:
        for case in range(150):
            raw = bytearray(section)
            if case % 5 == 4:  # cut short
                raw = raw[: int(rng.integers(4, len(raw)))]
            else:
                # the records' header bytes live in the first part of a Nexus section
                hot = min(len(raw), 4096)
                for _ in range(int(rng.integers(1, 6))):
                    raw[int(rng.integers(4, hot))] = int(rng.integers(0, 256))
            proc = PROCESSOR_SGI if case % 7 == 6 else processor
            data = bytes(raw)
            lean = _walk_lean(data, proc == PROCESSOR_SGI)
            kind, ref = _outcome(data, proc)
            if lean is not None:
                assert kind == "ok" and lean == ref, (name, case)
                seen["lean"] += 1
                continue
            if kind == "error":
                with pytest.raises(InvalidFileError) as info:
                    _walk(data, proc, "f.c3d")
                assert str(info.value) == ref
                seen["gave up, refused"] += 1
            else:  # a rare sound section the lean walk declines: _walk still reads it
                assert _walk(data, proc, "f.c3d") == ref
                seen["gave up, read"] += 1
    assert seen["lean"] > 100 and seen["gave up, refused"] > 100, seen



def _groups(layout: object) -> dict[str, list[object]]:
    from gaitangles.io.c3d_fast import parameter_groups

    return {g: list(v._entries) for g, v in parameter_groups(layout).items()}  # type: ignore[attr-defined]


def _synthetic_layout(entries: list[tuple]) -> object:  # type: ignore[type-arg]
    from gaitangles.io.c3d_format import C3DLayout, _index

    lay = C3DLayout(1, 0, 1, 1, -1.0, 3, 84, 100.0)
    lay.entries = entries
    lay.index = _index(entries)
    return lay


@pytest.mark.parametrize("name,section,processor", SECTIONS[:8], ids=[s[0] for s in SECTIONS[:8]])
def test_groups_from_the_index_equal_groups_from_the_entries(name: str, section: bytes,
                                                              processor: int) -> None:
    """parameter_groups takes each group's records from the layout's index; without it
    (index.by_gid None) it groups the entries itself: the same groups, same order."""
    entries = _walk_checked(section, processor, name)[0]
    lay = _synthetic_layout(entries)
    grouped = _groups(lay)
    lay.index.by_gid = None  # type: ignore[attr-defined]
    assert grouped == _groups(lay)
    index = lay.index  # type: ignore[attr-defined]
    assert list(index) and all(index[g] for g in index if g in ("POINT",))


def test_index_and_groups_with_repeated_group_names() -> None:
    """Two group ids named alike (POINT twice; 'point ' and 'POINT' share a lookup key):
    one group, its parameters in file order, as the entry-by-entry grouping gives."""
    def e(gid: int, name: bytes) -> tuple:  # type: ignore[type-arg]
        return (gid, name, 0, 0, 0, 0, 0, 4 if gid > 0 else 0, ())

    entries = [e(-1, b"POINT"), e(-2, b"POINT"), e(-3, b"point "), e(2, b"B"), e(1, b"A"),
               e(3, b"C"), e(2, b"D"), e(4, b"ORPHAN"), e(-5, b"EVENT"), e(5, b"USED")]
    lay = _synthetic_layout(entries)
    grouped = _groups(lay)
    assert [x[1] for x in grouped["POINT"]] == [b"B", b"A", b"D"]
    assert [x[1] for x in grouped["point "]] == [b"C"]
    lay.index.by_gid = None  # type: ignore[attr-defined]
    assert _groups(lay) == grouped
    index = lay.index  # type: ignore[attr-defined]
    assert list(index) == ["POINT", "EVENT"]
    assert index["POINT"] == {"B": 3, "A": 4, "C": 5, "D": 6}
    assert index["EVENT"] == {"USED": 9}


def test_type_rules_by_group_cover_every_rule() -> None:
    """_type_problem reads the rules grouped (_RULES): every type rule and every
    needs-a-value rule is there."""
    from gaitangles.io.c3d_format import _NEED_A_VALUE, _RULES, PARAMETER_TYPES

    flat = {(g, p): (allowed, need) for g, rules in _RULES.items() for p, allowed, need in rules}
    assert {k: v[0] for k, v in flat.items()} == PARAMETER_TYPES
    assert {k for k, v in flat.items() if v[1]} == set(_NEED_A_VALUE)
