"""The C3D format, parsed once for every reader: header, parameter section, DEC floats,
and the layout checks.

Both C3D readers (:mod:`gaitangles.io.c3d`, the ezc3d adapter, and
:mod:`gaitangles.io.c3d_fast`, the memory-mapped reader) and the write-back
(:mod:`gaitangles.io.c3d_write`) start from :func:`check_c3d_layout`: one header parser,
one parameter walker (:func:`parse_parameter_section`), one DEC (VAX F-float) codec and one
set of checks, so the readers refuse the same files and agree on the frame count and
numbering.

ezc3d (C++) trusts what a file declares: a damaged file can crash or hang the interpreter
or be read silently wrong. Every offset, count, data type and size the header and the
parameters declare is therefore checked here against each other, against the C3D
standard and against the file's size, before any C++ code sees the file. Each check was
added for a crash, hang or wrong result found by ``scripts/fuzz.py`` (docs/reliability.md).
"""

from __future__ import annotations

import os
import struct
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import (
    GaitAnglesWarning,
    InvalidFileError,
    TruncatedFileError,
    UnsupportedFormatError,
)

__all__ = [
    "C3DLayout",
    "ParamRecord",
    "check_c3d_layout",
    "dec_to_ieee",
    "dec_float",
    "parameter_lookup",
    "parse_parameter_section",
    "walk_parameter_section",
    "PROCESSOR_INTEL",
    "PROCESSOR_DEC",
    "PROCESSOR_SGI",
    "HEADER_MAX_FRAMES",
]

PROCESSOR_INTEL = 84
PROCESSOR_DEC = 85
PROCESSOR_SGI = 86

#: The 16-bit header's last frame cannot exceed this; longer captures say their length
#: in TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD (or only in the size of their data).
HEADER_MAX_FRAMES = 65535

#: Largest count the sanity checks accept (points, analog channels per frame).
MAX_POINTS = 65535
MAX_ANALOG_PER_FRAME = 1_000_000

_TYPE_SIZE = {-1: 1, 1: 1, 2: 2, 4: 4}

_FIX = "the file is damaged; re-export the trial from Nexus"


# ----------------------------------------------------------------------------- DEC floats
def dec_to_ieee(raw: NDArray[np.uint16]) -> NDArray[np.float32]:
    """DEC (VAX F-float) words to IEEE float32: swap the two 16-bit words, divide by 4.

    A DEC exponent of 0 means 0 (the sign bit set there is a VAX reserved operand, which
    no writer produces); it is decoded as 0.

    Parameters
    ----------
    raw : ndarray of uint16, shape (..., 2 * m)
        Little-endian 16-bit words, two per value, as stored.

    Returns
    -------
    ndarray of float32, shape (..., m)
    """
    pairs = raw.reshape(raw.shape[:-1] + (raw.shape[-1] // 2, 2))
    swapped = np.ascontiguousarray(pairs[..., ::-1])
    out = swapped.view("<f4")[..., 0] / np.float32(4.0)
    zero = (swapped.view("<u4")[..., 0] & 0x7F800000) == 0  # DEC exponent 0: zero
    if zero.any():
        out[zero] = 0.0
    return out


def dec_float(b: bytes) -> float:
    """One DEC 4-byte value as a Python float (see :func:`dec_to_ieee`)."""
    return float(dec_to_ieee(np.frombuffer(b[:4], dtype="<u2"))[0])


# ----------------------------------------------------------------------------- parameters
class ParamRecord:
    """One record of a C3D parameter section: a group (``group_id < 0``) or a parameter.

    ``raw`` holds the record's bytes from its name-length byte up to the start of the next
    record (slack included), so an untouched record is written back byte for byte.
    """

    __slots__ = ("group_id", "name", "raw", "dtype", "dims", "data", "desc", "last", "pos",
                 "slack", "key")

    def __init__(
        self,
        group_id: int,
        name: bytes,
        raw: bytes,
        dtype: int = 0,
        dims: tuple[int, ...] = (),
        data: bytes = b"",
        desc: bytes = b"",
        last: bool = False,
    ) -> None:
        self.group_id = group_id
        self.name = name
        self.raw = raw
        self.dtype = dtype
        self.dims = dims
        self.data = data
        self.desc = desc
        self.last = last
        self.pos = 0  # offset of the record in its section
        self.slack = 0  # bytes between the record's end and the next record
        #: The name as looked up: upper case, blanks stripped.
        self.key = _key(name)

    @property
    def data_pos(self) -> int:
        """Offset of the record's data in its section (parameters only)."""
        return self.pos + 2 + len(self.name) + 2 + 2 + len(self.dims)

    @property
    def is_group(self) -> bool:
        return self.group_id < 0

    def strings(self) -> list[bytes]:
        """A char parameter's entries as raw bytes (trailing blanks and NULs removed)."""
        if self.dtype != -1:
            return []
        if not self.dims:
            return [self.data.rstrip(b" \x00")]
        width = self.dims[0]
        count = len(self.data) // width if width else 0
        return [self.data[i * width : (i + 1) * width].rstrip(b" \x00") for i in range(count)]

    def numbers(self, processor: int) -> list[float]:
        """A numeric parameter's values (empty for char parameters)."""
        if self.dtype == 1:
            return [float(v) for v in struct.unpack(f"{len(self.data)}b", self.data)]
        endian = ">" if processor == PROCESSOR_SGI else "<"
        if self.dtype == 2:
            n = len(self.data) // 2
            return [float(v) for v in struct.unpack(f"{endian}{n}h", self.data[: 2 * n])]
        if self.dtype == 4:
            n = len(self.data) // 4
            if processor == PROCESSOR_DEC:
                return [float(v) for v in dec_to_ieee(np.frombuffer(self.data[: 4 * n], "<u2"))]
            return [float(v) for v in struct.unpack(f"{endian}{n}f", self.data[: 4 * n])]
        return []


#: One record of a walked parameter section, without copies of its bytes:
#: ``(group_id, name, start, data_start, data_end, end, next_pos, dtype, dims)``.
#: ``name`` as stored; the record spans ``start``-``end`` (description included), the
#: data ``data_start``-``data_end`` (a group: the description's length byte at
#: ``data_start``, no data); ``next_pos`` is 0 for the last record.
Entry = tuple[int, bytes, int, int, int, int, int, int, tuple[int, ...]]


def walk_parameter_section(
    section: bytes, processor: int, path: Path | str = "<c3d>"
) -> list[Entry]:
    """Walk a parameter section (starting with its 4-byte header) into :data:`Entry` s.

    See :func:`_walk` (which also says whether a text parameter has no dimensions).
    """
    return _walk(section, processor, path)[0]


def _walk(
    section: bytes, processor: int, path: Path | str = "<c3d>"
) -> tuple[list[Entry], bool]:
    """Walk a parameter section (starting with its 4-byte header) into :data:`Entry` s.

    Every offset and size is checked against the section's length, so a damaged section
    raises :class:`InvalidFileError` instead of being read past its end. Nothing is copied
    or decoded: the readers decode the few values they use from ``section`` on first
    access (:func:`gaitangles.io.c3d_fast.parameter_groups`), the write-back materialises
    :class:`ParamRecord` s (:func:`parse_parameter_section`).

    A section the lean walk (:func:`_walk_lean`) finds anything wrong with is walked again
    by :func:`_walk_checked`, which names the first problem.
    """
    walked = _walk_lean(section, processor == PROCESSOR_SGI)
    return walked if walked is not None else _walk_checked(section, processor, path)


def _walk_lean(section: bytes, big: bool) -> tuple[list[Entry], bool] | None:
    """:func:`_walk_checked` for a sound section, with the fewest operations per record
    (a reader walks 100-250 records per file): None as soon as any check of
    :func:`_walk_checked` might fail, or a read falls outside the section (IndexError),
    so that the checked walk gives the message. On a sound section both give the same
    entries (``tests/test_c3d_layout.py``, every real file and the fuzz cases)."""
    entries: list[Entry] = []
    append = entries.append
    size_of = _SIZE_OF_CODE
    text_without_dims = False
    pos = 4
    n = len(section)
    try:
        while pos + 2 <= n:
            n_chars = section[pos]
            if n_chars == 0:
                break
            gid = section[pos + 1]
            if gid == 0:
                break
            if n_chars > 127:
                n_chars = 256 - n_chars
            at = pos + 2 + n_chars
            offset = (section[at] << 8 | section[at + 1]) if big else (
                section[at] | section[at + 1] << 8)
            if offset > 32767:
                return None
            next_pos = at + offset if offset else 0
            body = at + 2
            entry: Entry
            if gid > 127:  # a group: its description's length byte at body
                end = body + 1 + section[body]
                entry = (gid - 256, section[pos + 2 : at], pos, body, body, end, next_pos, 0,
                         ())
            else:
                code = section[body]
                ndim = section[body + 1]
                size = size_of[code]
                if not size:  # not a C3D type
                    return None
                if ndim == 1:
                    dim = section[body + 2]
                    dims: tuple[int, ...] = (dim,)
                    size *= dim
                elif ndim == 2:
                    d0, d1 = section[body + 2], section[body + 3]
                    dims = (d0, d1)
                    size *= d0 * d1
                elif ndim == 0:
                    dims = ()
                    if code == 255:
                        text_without_dims = True
                else:
                    if ndim > 7:
                        return None
                    dims = tuple(section[body + 2 : body + 2 + ndim])
                    for dim in dims:
                        size *= dim
                data_start = body + 2 + ndim
                data_end = data_start + size
                end = data_end + 1 + section[data_end]  # IndexError: past the section
                entry = (gid, section[pos + 2 : at], pos, data_start, data_end, end, next_pos,
                         -1 if code == 255 else code, dims)
            if not offset:  # the last record
                if end > n:
                    return None
                append(entry)
                break
            if next_pos > n or end > next_pos:
                return None
            append(entry)
            pos = next_pos
    except IndexError:
        return None
    return entries, text_without_dims


#: Bytes per element by the stored type byte (0: not a C3D type).
_SIZE_OF_CODE = tuple({255: 1, 1: 1, 2: 2, 4: 4}.get(c, 0) for c in range(256))


def _walk_checked(
    section: bytes, processor: int, path: Path | str = "<c3d>"
) -> tuple[list[Entry], bool]:
    """:func:`_walk`, every check in order: the first problem raises
    :class:`InvalidFileError` naming it."""
    big = processor == PROCESSOR_SGI
    entries: list[Entry] = []
    append = entries.append
    dims: tuple[int, ...]
    size_of = _TYPE_SIZE_BYTE
    text_without_dims = False
    pos = 4
    n = len(section)
    # one pass, a handful of byte reads per record (a Nexus file holds 100-250 records)
    while pos + 2 <= n:
        n_chars = section[pos]
        if n_chars == 0:
            break
        if n_chars > 127:
            n_chars = 256 - n_chars
        gid = section[pos + 1]
        if gid == 0:
            break
        start = pos
        at = pos + 2 + n_chars
        name = section[pos + 2 : at]
        if at + 2 > n:
            raise InvalidFileError(_param_damage(path, "a record runs past the section"))
        offset = (section[at] << 8 | section[at + 1]) if big else (
            section[at] | section[at + 1] << 8)
        if offset > 32767:  # 0 marks the last record; a negative offset is not a C3D's
            raise InvalidFileError(
                _param_damage(path, f"record {name!r} has a negative offset ({offset - 65536})")
            )
        next_pos = at + offset if offset > 0 else 0
        body = at + 2
        if gid > 127:  # a group (negative id)
            gid -= 256
            if body + 1 > n:
                raise InvalidFileError(_param_damage(path, "a group runs past the section"))
            dtype, dims, data_start, data_end = 0, (), body, body
        else:
            if body + 2 > n:
                raise InvalidFileError(_param_damage(path, "a parameter runs past the section"))
            code = section[body]
            size = size_of.get(code)
            if size is None:
                shown = code - 256 if code > 127 else code
                raise InvalidFileError(
                    _param_damage(path, f"parameter {name!r} has data type {shown}")
                )
            dtype = -1 if code == 255 else code
            ndim = section[body + 1]
            if ndim == 0 and code == 255:
                text_without_dims = True
            data_start = body + 2 + ndim
            if ndim > 7 or data_start > n:
                raise InvalidFileError(
                    _param_damage(path, f"parameter {name!r} declares {ndim} dimensions")
                )
            if ndim == 1:
                dims = (section[body + 2],)
                size *= dims[0]
            elif ndim == 2:
                dims = (section[body + 2], section[body + 3])
                size *= dims[0] * dims[1]
            else:
                dims = tuple(section[body + 2 : data_start])
                for dim in dims:
                    size *= dim
            data_end = data_start + size
            if data_end + 1 > n:
                raise InvalidFileError(
                    _param_damage(path, f"parameter {name!r} runs past the section")
                )
        end = data_end + 1 + section[data_end]
        if end > n:
            raise InvalidFileError(_param_damage(path, f"record {name!r} runs past the section"))
        if next_pos == 0 or next_pos <= start:
            append((gid, name, start, data_start, data_end, end, 0, dtype, dims))
            break
        if next_pos > n:
            raise InvalidFileError(
                _param_damage(path, f"record {name!r} points past the section")
            )
        if end > next_pos:
            raise InvalidFileError(
                _param_damage(path, f"record {name!r} overlaps the next record")
            )
        append((gid, name, start, data_start, data_end, end, next_pos, dtype, dims))
        pos = next_pos
    return entries, text_without_dims


#: Bytes per element by the stored type byte (-1, characters, is stored as 255).
_TYPE_SIZE_BYTE = {255: 1, 1: 1, 2: 2, 4: 4}


def record_from_entry(section: bytes, e: Entry) -> ParamRecord:
    """The :class:`ParamRecord` of one walked record (its bytes copied out of ``section``)."""
    gid, name, start, ds, de, end, nxt, dtype, dims = e
    if gid < 0:
        rec = ParamRecord(gid, name, b"", desc=section[ds + 1 : end])
    else:
        rec = ParamRecord(gid, name, b"", dtype, dims, section[ds:de], section[de + 1 : end])
    rec.pos = start
    if nxt == 0:
        rec.raw = section[start:end]
        rec.last = True
    else:
        rec.slack = nxt - end
        rec.raw = section[start : max(nxt, end)]
    return rec


def parse_parameter_section(
    section: bytes, processor: int, path: Path | str = "<c3d>"
) -> list[ParamRecord]:
    """Split a parameter section (starting with its 4-byte header) into records.

    Every offset and size is checked against the section's length, so a damaged section
    raises :class:`InvalidFileError` instead of being read past its end
    (:func:`walk_parameter_section`).

    Parameters
    ----------
    section : bytes
        The parameter blocks, ``512 * n`` bytes from the first byte of the section.
    processor : int
        84 (Intel), 85 (DEC) or 86 (MIPS, big-endian).
    """
    return [record_from_entry(section, e) for e in walk_parameter_section(section, processor,
                                                                          path)]


def _param_damage(path: Path | str, what: str) -> str:
    return (
        f"{path}: damaged C3D parameter section ({what}); re-export the trial from Nexus "
        "or copy the file again"
    )


def parameter_lookup(
    records: list[ParamRecord],
) -> dict[str, dict[str, ParamRecord]]:
    """``{GROUP: {PARAM: record}}`` from a record list (names upper-case).

    A parameter name repeated in a group keeps its last record, as ezc3d does (BTK-written
    files repeat PROCESSING values), so the checks see the values the readers use.
    """
    groups = {-r.group_id: r.key for r in records if r.is_group}
    out: dict[str, dict[str, ParamRecord]] = {g: {} for g in groups.values()}
    for r in records:
        if not r.is_group and r.group_id in groups:
            out[groups[r.group_id]][r.key] = r
    return out


# ----------------------------------------------------------------------------- types
#: Data types the C3D standard gives the parameters the readers (and ezc3d) use: 4 = real,
#: 1/2 = integer, -1 = characters. A numeric parameter stored as characters, or a real one
#: stored as an integer, crashes or hangs ezc3d 1.7.2 (``tests/test_io_c3d.py``). Integer
#: counts may be stored as reals: ezc3d's writer stores the values set from Python so.
_REAL = frozenset({4})
_NUMBER = frozenset({1, 2, 4})
_INT = frozenset({2, 4})  # 8-bit counts: ezc3d 1.7.2 misreads the section after them
_CHAR = frozenset({-1})
PARAMETER_TYPES: dict[tuple[str, str], frozenset[int]] = {
    ("POINT", "USED"): _INT,
    ("POINT", "SCALE"): _REAL,
    ("POINT", "RATE"): _REAL,
    ("POINT", "DATA_START"): _INT,
    ("POINT", "FRAMES"): _NUMBER,
    ("POINT", "LABELS"): _CHAR,
    ("POINT", "DESCRIPTIONS"): _CHAR,
    ("POINT", "UNITS"): _CHAR,
    ("ANALOG", "USED"): _INT,
    ("ANALOG", "RATE"): _REAL,
    ("ANALOG", "GEN_SCALE"): _REAL,
    ("ANALOG", "SCALE"): _REAL,
    ("ANALOG", "OFFSET"): _INT,
    ("ANALOG", "BITS"): _INT,
    ("ANALOG", "LABELS"): _CHAR,
    ("ANALOG", "DESCRIPTIONS"): _CHAR,
    ("ANALOG", "UNITS"): _CHAR,
    ("ANALOG", "FORMAT"): _CHAR,
    ("TRIAL", "ACTUAL_START_FIELD"): _NUMBER,
    ("TRIAL", "ACTUAL_END_FIELD"): _NUMBER,
    ("TRIAL", "CAMERA_RATE"): _REAL,
    ("TRIAL", "VIDEO_RATE_DIVIDER"): _INT,
    ("EVENT", "USED"): _INT,
    ("EVENT", "TIMES"): _REAL,
    ("EVENT", "LABELS"): _CHAR,
    ("EVENT", "CONTEXTS"): _CHAR,
    ("FORCE_PLATFORM", "USED"): _INT,
    ("FORCE_PLATFORM", "TYPE"): _INT,
    ("FORCE_PLATFORM", "ZERO"): _INT,
    ("FORCE_PLATFORM", "CHANNEL"): _INT,
    ("FORCE_PLATFORM", "CORNERS"): _REAL,
    ("FORCE_PLATFORM", "ORIGIN"): _REAL,
    ("FORCE_PLATFORM", "CAL_MATRIX"): _REAL,
    ("SUBJECTS", "USED"): _INT,
}

_TYPE_NAME = {-1: "characters", 1: "8-bit integers", 2: "16-bit integers", 4: "reals"}

#: Parameters ezc3d reads a first value of (valuesAsDouble()[0]...): present and empty, it
#: segfaults (found by the fuzzer: POINT:RATE's dimension count 0 -> 4 made it 0 values).
#: None of them is empty in the 48 real files, nor in files ezc3d writes (whose
#: ANALOG:BITS is empty: not in the list).
_NEED_A_VALUE = frozenset({
    ("POINT", "USED"), ("POINT", "SCALE"), ("POINT", "RATE"), ("POINT", "DATA_START"),
    ("POINT", "FRAMES"), ("ANALOG", "USED"), ("ANALOG", "RATE"), ("ANALOG", "GEN_SCALE"),
    ("TRIAL", "CAMERA_RATE"), ("TRIAL", "VIDEO_RATE_DIVIDER"),
    ("EVENT", "USED"), ("SUBJECTS", "USED"), ("FORCE_PLATFORM", "USED"),
})


def _check_types(path: Path, layout: C3DLayout) -> None:
    """Refuse parameters whose data type ezc3d cannot read (crash, hang or garbage).

    Every parameter the readers see (the last of a repeated name) is checked, from the
    walked entries: no record is decoded. The few parameters the rules name are looked
    up first; only a file where one of them breaks a rule is walked in full (in file
    order, so the message names the first problem).
    """
    if _type_problem(layout):
        _check_types_in_order(path, layout)


def _type_problem(layout: C3DLayout) -> bool:
    """Whether any parameter may break a rule of :func:`_check_types` (a superset)."""
    index, entries = layout.index, layout.entries
    for gname, rules in _RULES.items():
        group = index.get(gname)
        if group is None:
            continue
        for pname, allowed, need_value in rules:
            k = group.get(pname)
            if k is not None:
                e = entries[k]
                if e[7] not in allowed or (need_value and e[4] == e[3]):
                    return True
        if gname == "POINT":
            for pname, k in group.items():
                if pname[:6] in ("LABELS", "DESCRI") and entries[k][7] != -1:
                    return True
    return layout.text_without_dims


#: :data:`PARAMETER_TYPES` and :data:`_NEED_A_VALUE` by group: (name, allowed types,
#: needs a value), so that :func:`_type_problem` looks each group up once.
_RULES: dict[str, list[tuple[str, frozenset[int], bool]]] = {}
for (_g, _p), _allowed in PARAMETER_TYPES.items():
    _RULES.setdefault(_g, []).append((_p, _allowed, (_g, _p) in _NEED_A_VALUE))
del _g, _p, _allowed


def _check_types_in_order(path: Path, layout: C3DLayout) -> None:
    entries = layout.entries
    for gname, group in layout.index.items():
        for pname, k in group.items():
            e = entries[k]
            dtype, dims = e[7], e[8]
            allowed = PARAMETER_TYPES.get((gname, pname))
            if allowed is None and gname == "POINT" and pname[:6] in ("LABELS", "DESCRI"):
                allowed = _CHAR  # LABELS2, DESCRIPTIONS3...
            if allowed is not None and dtype not in allowed:
                want = " or ".join(_TYPE_NAME[t] for t in sorted(allowed, key=abs))
                raise InvalidFileError(
                    f"{path}: damaged C3D: parameter {gname}:{pname} is stored as "
                    f"{_TYPE_NAME[dtype]} where the C3D standard has {want}; {_FIX}"
                )
            if e[4] == e[3] and (gname, pname) in _NEED_A_VALUE:
                raise InvalidFileError(
                    f"{path}: damaged C3D: parameter {gname}:{pname} holds no value "
                    f"(dimensions {dims}); {_FIX}"
                )
            if dtype == -1 and not dims:
                # a character parameter without dimensions: ezc3d 1.7.2 segfaults on it
                raise InvalidFileError(
                    f"{path}: damaged C3D: parameter {gname}:{pname} is text without "
                    f"dimensions (a C3D text parameter has at least one); {_FIX}"
                )


def _check_no_slack(path: Path, layout: C3DLayout) -> None:
    """Every record must end where the next begins.

    Every record of the real files (6 822 in 48) does; ezc3d 1.7.2 refuses one that does
    not ("the format is not standard").
    """
    for e in layout.entries:
        if e[6] and e[6] != e[5]:
            raise InvalidFileError(
                _param_damage(path, f"record {e[1]!r} ends {e[6] - e[5]} bytes before "
                              "the next record")
            )


def _key(name: bytes) -> str:
    """A record's name as looked up: upper case, blanks stripped (ParamRecord.key).

    Names repeat from file to file (a Nexus file's 100-250 records use the same few
    hundred names): they are converted once per process.
    """
    key = _KEYS.get(name)
    if key is None:
        if len(_KEYS) > 100_000:
            _KEYS.clear()
        key = _KEYS[name] = name.decode("latin-1").strip().upper()
    return key


_KEYS: dict[bytes, str] = {}


def _index(entries: list[Entry]) -> _Index:
    """``{GROUP: {PARAM: entry number}}``: :func:`parameter_lookup` over entries (a
    repeated name keeps its last record, as ezc3d does); a group's names are converted
    when the group is first looked up."""
    heads: list[int] = []  # the group records
    by_gid: dict[int, list[int]] = {}  # the parameters of each group id, in file order
    for k, e in enumerate(entries):
        gid = e[0]
        if gid < 0:
            heads.append(k)
        else:
            ks = by_gid.get(gid)
            if ks is None:
                by_gid[gid] = [k]
            else:
                ks.append(k)
    keys = _KEYS
    groups = {-entries[k][0]: keys.get(entries[k][1]) or _key(entries[k][1]) for k in heads}
    members: dict[str, list[int]] = {}
    for gid, g in groups.items():
        ks = by_gid.get(gid, [])
        # two group ids of one name: one group, its parameters in file order
        members[g] = sorted(members[g] + ks) if g in members else ks
    return _Index(entries, members, heads, by_gid)


class _Index(Mapping[str, dict[str, int]]):
    """:attr:`C3DLayout.index`: each group's ``{PARAM: entry number}`` made on first use.

    ``heads`` (the group records' entry numbers) and ``by_gid`` (each group id's
    parameter entry numbers, file order) are shared with
    :func:`gaitangles.io.c3d_fast.parameter_groups` (read only).
    """

    __slots__ = ("_entries", "_members", "_done", "heads", "by_gid")

    def __init__(self, entries: list[Entry], members: dict[str, list[int]],
                 heads: list[int] | None = None,
                 by_gid: dict[int, list[int]] | None = None) -> None:
        self._entries = entries
        self._members = members
        self._done: dict[str, dict[str, int]] = {}
        self.heads = heads
        self.by_gid = by_gid

    def __getitem__(self, group: str) -> dict[str, int]:
        done = self._done.get(group)
        if done is None:
            entries, keys = self._entries, _KEYS
            done = self._done[group] = {
                keys.get(entries[k][1]) or _key(entries[k][1]): k
                for k in self._members[group]}
        return done

    def __iter__(self) -> Iterator[str]:
        return iter(self._members)

    def __len__(self) -> int:
        return len(self._members)

    def __contains__(self, group: object) -> bool:
        return group in self._members

    def get(self, group: str, default: Any = None) -> Any:
        return self[group] if group in self._members else default


class _RecordGroup(Mapping[str, ParamRecord]):
    """One group of :attr:`C3DLayout.lookup`: records materialised on first access."""

    __slots__ = ("_layout", "_names")

    def __init__(self, layout: C3DLayout, names: dict[str, int]) -> None:
        self._layout = layout
        self._names = names

    def __getitem__(self, name: str) -> ParamRecord:
        return self._layout.record_at(self._names[name])

    def get(self, name: str, default: Any = None) -> Any:  # the checks' lookups
        k = self._names.get(name)
        return default if k is None else self._layout.record_at(k)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


class _Lookup(Mapping[str, Mapping[str, ParamRecord]]):
    """:attr:`C3DLayout.lookup`: ``{GROUP: {PARAM: record}}`` without materialising the
    records nobody asks for."""

    __slots__ = ("_layout",)

    def __init__(self, layout: C3DLayout) -> None:
        self._layout = layout

    def __getitem__(self, group: str) -> Mapping[str, ParamRecord]:
        return _RecordGroup(self._layout, self._layout.index[group])

    def get(self, group: str, default: Any = None) -> Any:
        index = self._layout.index
        return _RecordGroup(self._layout, index[group]) if group in index else default

    def __iter__(self) -> Iterator[str]:
        return iter(self._layout.index)

    def __len__(self) -> int:
        return len(self._layout.index)


# ----------------------------------------------------------------------------- layout
class C3DLayout:
    """What the header and parameter section of a C3D declare about the data block.

    ``first_frame`` / ``last_frame`` are the header's 16-bit words; :attr:`n_frames` and
    :attr:`capture_first` are the frame count and the capture number of the first frame
    every reader uses (TRIAL fields of captures longer than the header can say included).
    """

    def __init__(
        self,
        n_points: int,
        n_analog_per_frame: int,
        first_frame: int,
        last_frame: int,
        scale: float,
        data_start_block: int,
        processor: int,
        rate: float,
    ) -> None:
        self.n_points = n_points
        self.n_analog_per_frame = n_analog_per_frame
        self.first_frame = first_frame
        self.last_frame = last_frame
        self.scale = scale
        self.data_start_block = data_start_block
        self.processor = processor
        self.rate = rate
        #: The parameter section's bytes and its walked records (no copies).
        self.section = b""
        self.entries: list[Entry] = []
        #: ``{GROUP: {PARAM: entry number}}`` (upper-case names, the last of a repeat).
        self.index: Mapping[str, dict[str, int]] = {}
        self._records: dict[int, ParamRecord] = {}
        #: Some text parameter (a shadowed repeat included) has no dimensions.
        self.text_without_dims = False
        self.frame_count: int | None = None
        self.capture_first: int = first_frame
        self.file_size = 0
        #: Things the readers warn about (the layout itself never warns: the write-back
        #: checks the same file again).
        self.notes: list[str] = []

    def record_at(self, k: int) -> ParamRecord:
        """The :class:`ParamRecord` of entry ``k`` (made once, on first access)."""
        rec = self._records.get(k)
        if rec is None:
            rec = self._records[k] = record_from_entry(self.section, self.entries[k])
        return rec

    @property
    def records(self) -> list[ParamRecord]:
        """Every record, in file order (what the write-back rewrites)."""
        return [self.record_at(k) for k in range(len(self.entries))]

    @property
    def lookup(self) -> Mapping[str, Mapping[str, ParamRecord]]:
        """``{GROUP: {PARAM: record}}`` (names upper-case), records made on access."""
        return _Lookup(self)

    def warn(self, stacklevel: int = 3) -> None:
        """Issue :attr:`notes` as :class:`GaitAnglesWarning` (a reader calls this once)."""
        for note in self.notes:
            warnings.warn(GaitAnglesWarning(note), stacklevel=stacklevel)

    @property
    def n_frames(self) -> int:
        if self.frame_count is not None:
            return self.frame_count
        return max(self.last_frame - self.first_frame + 1, 0)

    @property
    def is_float(self) -> bool:
        return self.scale < 0

    @property
    def frame_bytes(self) -> int:
        word = 4 if self.scale < 0 else 2
        return (self.n_points * 4 + self.n_analog_per_frame) * word

    @property
    def data_offset(self) -> int:
        return (self.data_start_block - 1) * 512

    @property
    def expected_size(self) -> int:
        return self.data_offset + self.n_frames * self.frame_bytes

    def complete_frames(self, size: int | None = None) -> int:
        """Whole frames the data section of a file of ``size`` bytes holds."""
        size = self.file_size if size is None else size
        if self.frame_bytes == 0:
            return self.n_frames
        return max((size - self.data_offset) // self.frame_bytes, 0)


def _header_words(head: bytes, processor: int) -> tuple[int, int, int, int, float, int, float]:
    """n_points, n_analog, first, last, scale, data block, rate from a 512-byte header."""
    end = ">" if processor == PROCESSOR_SGI else "<"
    n_points, n_analog, first, last = struct.unpack(end + "4H", head[2:10])
    if processor == PROCESSOR_DEC:
        scale = dec_float(head[12:16])
        rate = dec_float(head[20:24])
    else:
        scale = struct.unpack(end + "f", head[12:16])[0]
        rate = struct.unpack(end + "f", head[20:24])[0]
    data_start = struct.unpack(end + "H", head[16:18])[0]
    return n_points, n_analog, first, last, scale, data_start, rate


def check_c3d_layout(
    path: str | os.PathLike[str], *, big_endian: bool = False
) -> C3DLayout:
    """Check a C3D's header and parameter section before any decoder reads it.

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    big_endian : bool
        Accept SGI/MIPS (big-endian) files (the fast reader decodes them; ezc3d cannot).

    Returns
    -------
    C3DLayout
        What the file declares (points, analog samples per frame, frames, storage), with
        the parameter records and their ``{GROUP: {NAME: record}}`` lookup.

    Raises
    ------
    InvalidFileError
        Not a C3D (byte 2 is not 0x50), an unknown processor type, a damaged parameter
        section, or header and parameters that disagree.
    UnsupportedFormatError
        A big-endian (MIPS, SGI) C3D when ``big_endian`` is false.
    TruncatedFileError
        The file ends before its parameter section does; the readers also raise it when
        the data section is shorter than declared.
    """
    path = path if isinstance(path, Path) else Path(path)
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        head = fh.read(512)
        _check_signature(path, head, size)
        param_block, pstart = _parameter_start(path, head, size)
        fh.seek(pstart)
        phead = fh.read(4)
        processor, n_blocks = _parameter_header(path, phead, big_endian)
        _check_section_fits(path, size, pstart, n_blocks)
        fh.seek(pstart)
        section = fh.read(n_blocks * 512)
    layout = _header_layout(path, head, processor, size, param_block, n_blocks)
    _walk_parameters(path, layout, section)
    values = _ValueLookup(layout)  # what the checks read: type and data, no records
    _check_declared(path, layout, values)
    if size < layout.data_offset:
        raise TruncatedFileError(
            f"{path}: truncated C3D: the file ends before its data section "
            f"({size} bytes, data declared at byte {layout.data_offset}); "
            "copy the file again from the capture PC"
        )
    _frames(path, layout, values)
    return layout


class _Value:
    """A parameter's data type and data bytes: what the checks of :func:`_check_declared`
    and :func:`_frames` read of a :class:`ParamRecord` (``dtype``, ``data``,
    :meth:`ParamRecord.numbers`), without materialising the record."""

    __slots__ = ("dtype", "data")

    def __init__(self, dtype: int, data: bytes) -> None:
        self.dtype = dtype
        self.data = data

    numbers = ParamRecord.numbers


class _ValueGroup:
    __slots__ = ("_layout", "_names")

    def __init__(self, layout: C3DLayout, names: dict[str, int]) -> None:
        self._layout = layout
        self._names = names

    def get(self, name: str, default: Any = None) -> Any:
        k = self._names.get(name)
        if k is None:
            return default
        e = self._layout.entries[k]
        return _Value(e[7], self._layout.section[e[3] : e[4]])


class _ValueLookup:
    """``{GROUP: {PARAM: _Value}}`` lookups (``.get`` only) over a walked layout."""

    __slots__ = ("_layout",)

    def __init__(self, layout: C3DLayout) -> None:
        self._layout = layout

    def get(self, group: str, default: Any = None) -> Any:
        names = self._layout.index.get(group)
        return default if names is None else _ValueGroup(self._layout, names)


def _check_signature(path: Path, head: bytes, size: int) -> None:
    """A C3D starts with a 512-byte header whose second byte is 0x50."""
    if len(head) < 512 or head[1] != 0x50:
        if 0 < len(head) < 512 and head[1:2] == b"\x50":
            raise TruncatedFileError(
                f"{path}: truncated C3D: {size} bytes, shorter than its 512-byte header; "
                "copy the file again from the capture PC"
            )
        raise InvalidFileError(
            f"{path}: not a C3D file (no C3D header signature); "
            "check that the file is a .c3d export and not renamed or damaged"
        )


def _parameter_start(path: Path, head: bytes, size: int) -> tuple[int, int]:
    """The parameter section's first block (header byte 0) and its byte offset."""
    param_block = head[0]
    if param_block < 2:
        raise InvalidFileError(
            f"{path}: damaged C3D header (parameter block {param_block}); "
            "re-export the trial from Nexus"
        )
    pstart = (param_block - 1) * 512
    if size < pstart + 4:
        raise TruncatedFileError(
            f"{path}: truncated C3D: the file ends before its parameter section "
            f"({size} bytes, parameters declared at byte {pstart}); copy the file again"
        )
    return param_block, pstart


def _parameter_header(path: Path, phead: bytes, big_endian: bool) -> tuple[int, int]:
    """Processor type and block count from the parameter section's 4-byte header."""
    processor = phead[3]
    if processor == PROCESSOR_SGI and not big_endian:
        raise UnsupportedFormatError(
            f"{path}: big-endian (MIPS/SGI) C3D, which the C3D library ezc3d cannot "
            "read; read it with engine='fast' (the default), or convert it to an Intel "
            "C3D (e.g. re-save it in Mokka or Nexus)"
        )
    if processor not in (PROCESSOR_INTEL, PROCESSOR_DEC, PROCESSOR_SGI):
        raise InvalidFileError(
            f"{path}: damaged C3D: unknown processor type {processor} in the parameter "
            "section (expected 84 Intel, 85 DEC or 86 MIPS); re-export the trial"
        )
    n_blocks = phead[2]
    if n_blocks < 1:
        raise InvalidFileError(
            f"{path}: damaged C3D: the parameter section declares {n_blocks} blocks; "
            "re-export the trial"
        )
    return processor, n_blocks


def _check_section_fits(path: Path, size: int, pstart: int, n_blocks: int) -> None:
    pend = pstart + n_blocks * 512
    if size < pend:
        raise TruncatedFileError(
            f"{path}: truncated C3D: the file ends inside its parameter section "
            f"({size} bytes, parameters declared up to byte {pend}); copy the file again "
            "from the capture PC"
        )


def _header_layout(
    path: Path, head: bytes, processor: int, size: int, param_block: int, n_blocks: int
) -> C3DLayout:
    """The layout the header's words declare; the data must follow the parameters."""
    n_points, n_analog, first, last, scale, data_block, rate = _header_words(head, processor)
    layout = C3DLayout(n_points, n_analog, first, last, scale, data_block, processor, rate)
    layout.file_size = size
    data_start = layout.data_start_block
    if data_start < param_block + n_blocks:
        raise InvalidFileError(
            f"{path}: damaged C3D: the data section (block {data_start}) does not start "
            f"after the header and the parameter section (blocks {param_block}-"
            f"{param_block + n_blocks - 1}); re-export the trial"
        )
    return layout


def _walk_parameters(path: Path, layout: C3DLayout, section: bytes) -> None:
    """Walk the parameter section into the layout and check the records' types and
    spacing (nothing is decoded here)."""
    layout.section = section
    layout.entries, layout.text_without_dims = _walk(section, layout.processor, path)
    layout.index = _index(layout.entries)
    _check_types(path, layout)
    _check_no_slack(path, layout)


def _first_number(rec: ParamRecord | None, processor: int) -> float | None:
    """The first value of a numeric parameter (None: absent, text or empty), decoded
    alone: ``rec.numbers(processor)[0]``."""
    if rec is None:
        return None
    dtype, data = rec.dtype, rec.data
    if dtype == 4 and len(data) >= 4:
        if processor == PROCESSOR_DEC:
            return dec_float(data)
        return float(struct.unpack_from(">f" if processor == PROCESSOR_SGI else "<f", data)[0])
    if dtype == 2 and len(data) >= 2:
        return float(struct.unpack_from(">h" if processor == PROCESSOR_SGI else "<h", data)[0])
    if dtype == 1 and data:
        return float(data[0] - 256 if data[0] > 127 else data[0])
    return None


def _count(rec: ParamRecord) -> int:
    """How many numbers a numeric parameter holds (``len(rec.numbers(...))``)."""
    return len(rec.data) // _TYPE_SIZE[rec.dtype] if rec.dtype in (1, 2, 4) else 0


def _agree(a: float, b: float) -> bool:
    """Two stored float32 copies of the same value (header word, parameter)."""
    return bool(abs(a - b) <= 1e-6 * max(abs(a), abs(b)))


def _check_declared(
    path: Path, layout: C3DLayout, lookup: Any
) -> None:
    """Header and parameters must agree on what the data section holds.

    ``lookup``: ``lookup.get(GROUP, {}).get(PARAM)`` gives a :class:`ParamRecord` or a
    :class:`_Value` (``dtype``, ``data``, ``numbers``), or None.
    """
    point = lookup.get("POINT", {})
    analog = lookup.get("ANALOG", {})
    proc = layout.processor
    if not np.isfinite(layout.scale) or layout.scale == 0:
        raise InvalidFileError(
            f"{path}: the C3D header declares a scale of {layout.scale}; {_FIX}"
        )
    pscale = _first_number(point.get("SCALE"), proc)
    if pscale is not None and not (
        np.isfinite(pscale) and pscale != 0 and (pscale < 0) == (layout.scale < 0)
        and (pscale < 0 or _agree(pscale, layout.scale))
    ):
        # the sign says float or integer storage, the size the integer unit (float data are
        # stored in the file's unit: there the size is only informative; ezc3d's writer
        # puts -1 in the header): two copies that disagree cannot be decoded without
        # guessing which one is right
        raise InvalidFileError(
            f"{path}: the C3D header declares a scale of {layout.scale:g} "
            f"({'float' if layout.scale < 0 else 'integer'} storage) but POINT:SCALE says "
            f"{pscale:g}; {_FIX}"
        )
    prate = _first_number(point.get("RATE"), proc)
    header_rate_ok = np.isfinite(layout.rate) and 0 < layout.rate <= 1e6
    if not header_rate_ok:
        if prate is None or not np.isfinite(prate) or not 0 < prate <= 1e6:
            raise InvalidFileError(
                f"{path}: the C3D declares a point rate of {layout.rate:g} Hz; {_FIX}"
            )
        layout.rate = float(prate)
    elif prate is not None and not (np.isfinite(prate) and _agree(prate, layout.rate)):
        raise InvalidFileError(
            f"{path}: the C3D header declares a point rate of {layout.rate:g} Hz but "
            f"POINT:RATE says {prate:g} Hz; {_FIX}"
        )
    pstart = _first_number(point.get("DATA_START"), proc)
    if pstart is not None and int(pstart) & 0xFFFF != layout.data_start_block:
        raise InvalidFileError(
            f"{path}: the C3D header puts the data at block {layout.data_start_block} but "
            f"POINT:DATA_START says {int(pstart) & 0xFFFF}; {_FIX}"
        )
    used = _first_number(point.get("USED"), proc)
    if used is not None and int(used) & 0xFFFF != layout.n_points:
        raise InvalidFileError(
            f"{path}: the C3D header declares {layout.n_points} points but POINT:USED says "
            f"{int(used) & 0xFFFF}; {_FIX}"
        )
    if layout.last_frame < layout.first_frame or layout.first_frame == 0:
        raise InvalidFileError(
            f"{path}: the C3D header declares frames {layout.first_frame} to "
            f"{layout.last_frame}: no frames to read; {_FIX}"
        )
    if layout.n_points == 0 and layout.n_analog_per_frame == 0:
        raise InvalidFileError(f"{path}: the C3D declares no points and no analog data; {_FIX}")
    a_used = _first_number(analog.get("USED"), proc)
    if a_used is not None and a_used > 0:
        a_rate = _first_number(analog.get("RATE"), proc)
        if a_rate is None or not np.isfinite(a_rate) or a_rate <= 0:
            raise InvalidFileError(
                f"{path}: the C3D declares {int(a_used)} analog channels at a rate of "
                f"{a_rate} Hz; {_FIX}"
            )
        per_frame = int(a_used) * int(round(a_rate / layout.rate))
        if per_frame != layout.n_analog_per_frame:
            raise InvalidFileError(
                f"{path}: the C3D header declares {layout.n_analog_per_frame} analog samples "
                f"per frame but ANALOG:USED ({int(a_used)}) and ANALOG:RATE ({a_rate:g} Hz) "
                f"give {per_frame}; {_FIX}"
            )
        for name in ("SCALE", "OFFSET"):  # ezc3d dereferences these for every channel
            rec = analog.get(name)
            if rec is None or _count(rec) < int(a_used):
                raise InvalidFileError(
                    f"{path}: the C3D declares {int(a_used)} analog channels but "
                    f"ANALOG:{name} holds {0 if rec is None else _count(rec)} "
                    f"values; {_FIX}"
                )
    elif layout.n_analog_per_frame and (a_used is None or a_used <= 0):
        # ezc3d lays the frames out from the ANALOG group: without it the points come
        # back shifted, silently (found by the fast reader's fuzzing)
        shown = "missing" if a_used is None else f"{a_used:g}"
        raise InvalidFileError(
            f"{path}: the C3D header declares {layout.n_analog_per_frame} analog samples per "
            f"frame but ANALOG:USED is {shown}; {_FIX}"
        )


def field_number(rec: ParamRecord | None, processor: int) -> int | None:
    """A TRIAL:ACTUAL_START_FIELD / END_FIELD frame number, as the C3D standard stores it.

    Integer storage: two 16-bit words, low word first, each unsigned (the number is
    ``low + 65536 * high``). Real storage (ezc3d's writer): the same two words as reals,
    or one real holding the number.
    """
    if rec is None:
        return None
    values = rec.numbers(processor)
    if not values or not all(np.isfinite(v) for v in values):
        return None
    if rec.dtype in (1, 2):
        mask = 0xFF if rec.dtype == 1 else 0xFFFF
        low = int(values[0]) & mask
        high = int(values[1]) & mask if len(values) > 1 else 0
        return low + high * (mask + 1)
    low_f = values[0]
    high_f = values[1] if len(values) > 1 else 0.0
    if low_f < 0 or high_f < 0 or low_f != int(low_f) or high_f != int(high_f):
        return None
    return int(low_f) + int(high_f) * 65536


def _frames(
    path: Path, layout: C3DLayout, lookup: Any
) -> None:
    """Frame count and capture numbering, the same for every reader.

    The header's 16-bit first/last frame give the numbering modulo 65536 and the count of
    captures up to 65535 frames. TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD give the
    capture's own numbers (Nexus exports a range of a longer capture) and the length of
    captures the header cannot hold; they are used when they agree with the header and
    ignored, with a warning, when they do not. A header at its 65535-frame ceiling whose
    data holds more complete frames than anything declares is read to its end (ezc3d's
    own writer stores no TRIAL fields), with a warning.
    """
    proc = layout.processor
    point = lookup.get("POINT", {})
    trial = lookup.get("TRIAL", {})
    n_header = max(layout.last_frame - layout.first_frame + 1, 0)
    at_ceiling = layout.last_frame == HEADER_MAX_FRAMES
    frames_rec = point.get("FRAMES")
    frames = _first_number(frames_rec, proc)
    declared = None
    if frames is not None and np.isfinite(frames) and frames_rec is not None:
        declared = int(frames) if frames_rec.dtype == 4 else int(frames) & 0xFFFF
    count = n_header
    if at_ceiling and declared is not None and frames_rec is not None \
            and frames_rec.dtype == 4 and declared > count:
        count = declared  # a real-valued POINT:FRAMES can say more than the header
    start = field_number(trial.get("ACTUAL_START_FIELD"), proc)
    end = field_number(trial.get("ACTUAL_END_FIELD"), proc)
    first = layout.first_frame
    if start is not None:
        consistent = start >= 1 and (start - layout.first_frame) % 65536 == 0
        if consistent and end is not None:
            n_trial = end - start + 1
            consistent = n_trial == count or (at_ceiling and n_trial > n_header)
        if consistent:
            first = start
            if end is not None and at_ceiling and end - start + 1 > count:
                count = end - start + 1
        else:
            shown = f"{start}" + (f" to {end}" if end is not None else "")
            layout.notes.append(
                f"{path}: TRIAL:ACTUAL_START_FIELD/END_FIELD say capture frames {shown}, "
                f"which disagree with the header's frames {layout.first_frame}-"
                f"{layout.last_frame}; frames are numbered from the header"
            )
    # POINT:FRAMES must say the count, except an integer one of a longer capture, which
    # stops at 65535
    capped = frames_rec is not None and frames_rec.dtype != 4 and declared == HEADER_MAX_FRAMES
    if declared is not None and declared != count and not (capped and count > declared):
        raise InvalidFileError(
            f"{path}: the C3D header declares {count} frames but POINT:FRAMES says "
            f"{declared}; {_FIX}"
        )
    if at_ceiling and layout.frame_bytes:
        extra = layout.file_size - (layout.data_offset + count * layout.frame_bytes)
        if extra > 512:  # more than a last block of padding: frames nothing declares
            raise InvalidFileError(
                f"{path}: the C3D header stops at its {HEADER_MAX_FRAMES}-frame ceiling and "
                f"the parameters declare {count} frames, but the data section holds about "
                f"{count + extra // layout.frame_bytes}; without TRIAL:ACTUAL_START_FIELD / "
                "ACTUAL_END_FIELD the frame count is unknown: export the trial again with "
                "them (Nexus writes them) or in parts shorter than 65535 frames"
            )
    layout.frame_count = count
    layout.capture_first = first


def frames_to_read(path: Path, layout: C3DLayout, allow_truncated: bool) -> int:
    """How many frames a reader decodes: all declared, or the complete ones of a file cut
    short when ``allow_truncated`` (with a warning naming the missing capture frames).

    Raises
    ------
    TruncatedFileError
        The data section is shorter than declared (and ``allow_truncated`` is false, or
        not one frame is complete).
    """
    n = layout.n_frames
    complete = layout.complete_frames()
    if complete >= n:
        return n
    if not allow_truncated:
        raise TruncatedFileError(
            f"{path}: truncated C3D: {n} frames declared but only {complete} complete "
            f"frames in the file ({layout.file_size} of {layout.expected_size} bytes); copy "
            "it again, or read the complete frames with allow_truncated=True"
        )
    if complete == 0:
        raise TruncatedFileError(
            f"{path}: truncated C3D: {n} frames declared but not one complete frame in "
            f"the file ({layout.file_size} of {layout.expected_size} bytes); copy the file "
            "again from the capture PC"
        )
    first = layout.capture_first
    warnings.warn(
        GaitAnglesWarning(
            f"{path}: truncated C3D: using the {complete} complete frames of {n} declared; "
            f"capture frames {first + complete}-{first + n - 1} are missing"
        ),
        stacklevel=3,
    )
    return complete
