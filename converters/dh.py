"""Denavit-Hartenberg tables into C-B notation (``cbkit.converters.dh.from_dh``).

Standard DH, link i: ``Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``. That is the C-B shape
matrix with beta = 0, so DH joint i is C-B joint i with ``theta = theta_i, h = d_i,
r = a_i, alpha = alpha_i``; C-B frame i+1 is DH frame i.

Craig's modified DH, row i holds ``(a_{i-1}, alpha_{i-1}, d_i, theta_i)`` and link i is
``Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``. Since ``Rx Tx = Tx Rx``, the product
regroups into C-B joints ``Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` using the next row's
a and alpha (zero after the last joint), after a fixed C-B link
``Tx(a_0) Rx(alpha_0)`` when row 1's a or alpha is non-zero.

The C-B variable is the DH joint angle theta_i (or d_i for a prismatic row), offset
included. Mass properties, when given, are in the DH link frame (standard: frame i at
the distal end, as roboticstoolbox; modified: frame i at joint i) and are moved to the
C-B body frame.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cbkit.errors import CBKitError, DHTableError, InputError
from cbkit.files import read_regular_file
from cbkit.model import Joint, JointType, Link, Robot, inertia_products, inertia_tensor
from cbkit.notation import after_motion, shape_matrix
from cbkit.robotfile import MAX_JOINTS

__all__ = ["from_dh", "read_dh_csv", "DH_COLUMNS"]

#: CSV columns: type, a [m], alpha [deg], d [m], theta [deg], lower, upper [deg or m];
#: optional mass [kg], cx cy cz [m] (centre of mass in the DH link frame) and
#: Ixx Iyy Izz Ixy Iyz Ixz [kg m^2] (about the centre of mass, products of inertia).
DH_COLUMNS = ("type", "a", "alpha", "d", "theta", "lower", "upper")
_MASS_COLUMNS = ("mass", "cx", "cy", "cz", "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz")


def read_dh_csv(path: str | Path) -> list[dict[str, Any]]:
    """Read a DH table CSV (see :data:`DH_COLUMNS`) into SI rows for :func:`from_dh`."""
    label = str(path)
    try:  # a regular file of at most MAX_MODEL_BYTES: a pipe or /dev/zero is refused, not read
        data = read_regular_file(path, "DH table")
    except InputError as exc:
        raise DHTableError(str(exc)) from None
    try:
        text = data.decode("utf-8-sig")  # a byte-order mark is accepted
    except UnicodeDecodeError as exc:
        raise DHTableError(f"{label}: not UTF-8 text (byte {exc.start})") from None
    if len(text) > 1_000_000:
        raise DHTableError(f"{label}: {len(text):,} characters; a DH table has at most 1,000,000")
    try:
        csv.field_size_limit(10_000)  # a field of a DH table is a name or a number
        reader = csv.reader(row for row in io.StringIO(text, newline="") if row.strip() and not row.lstrip().startswith("#"))
        lines = list(reader)
    except csv.Error as exc:
        raise DHTableError(f"{label}: not a readable CSV table: {exc}") from None
    header = [h.strip() for h in lines[0]] if lines else []
    problems = [f"column '{c}' is missing" for c in DH_COLUMNS if c not in header]
    problems += [f"column '{c}' is not a DH-table column" for c in header if c not in DH_COLUMNS + _MASS_COLUMNS]
    problems += [f"column '{c}' appears {header.count(c)} times" for c in dict.fromkeys(header) if header.count(c) > 1]
    given = [c for c in _MASS_COLUMNS if c in header]
    if given and len(given) != len(_MASS_COLUMNS):
        problems.append(f"mass columns {', '.join(given)} without {', '.join(c for c in _MASS_COLUMNS if c not in header)}: "
                        "give all of mass, cx, cy, cz, Ixx, Iyy, Izz, Ixy, Iyz, Ixz or none")
    if len(lines) - 1 > MAX_JOINTS:
        raise DHTableError(f"{label}: {len(lines) - 1:,} rows; a robot has at most {MAX_JOINTS:,} joints (MAX_JOINTS)")
    raw = []
    for k, values in enumerate(lines[1:], start=1):
        if len(values) != len(header):
            problems.append(f"row {k}: {len(values)} values for {len(header)} columns")
        raw.append(dict(zip(header, values)))
    if problems:
        raise DHTableError(f"{label}: " + "; ".join(problems))
    rows = []
    for i, r in enumerate(raw, start=1):
        row: dict[str, Any] = {"type": (r.get("type") or "").strip().upper()}
        for key in DH_COLUMNS[1:] + tuple(c for c in _MASS_COLUMNS if c in header):
            try:
                value = float(r[key])
            except (TypeError, ValueError):
                problems.append(f"row {i}, column '{key}': not a number: {r[key]!r}")
                continue
            if not math.isfinite(value):
                problems.append(f"row {i}, column '{key}': must be finite, got {r[key]!r}")
            row[key] = value
        if row["type"] not in ("R", "P"):
            problems.append(f"row {i}, column 'type': must be R or P, got {r['type']!r}")
        if not problems:
            rev = row["type"] == "R"
            for key in ("alpha", "theta") + (("lower", "upper") if rev else ()):
                row[key] = math.radians(row[key])
            row["limits"] = (row.pop("lower"), row.pop("upper"))
            if "mass" in row:
                row["com"] = tuple(row.pop(c) for c in ("cx", "cy", "cz"))
                row["inertia"] = tuple(row.pop(c) for c in ("Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz"))
        rows.append(row)
    if problems:
        raise DHTableError(f"{label}: " + "; ".join(problems))
    if not rows:
        raise DHTableError(f"{label}: no rows")
    return rows


def _check_limits(jtype: JointType, row: Mapping[str, Any], csv_columns: bool) -> None:
    """A row's limits (the caller names the file and the row): lower < upper, and the joint variable's value (theta of an R
    row, d of a P row) within them; else a :class:`DHTableError` naming the row and the
    column, in the table's units (deg or m). A table that imports is a robot that loads."""
    lo, hi = (float(v) for v in row["limits"])
    key = "theta" if jtype is JointType.R else "d"
    value = float(row[key])
    deg = jtype is JointType.R
    show = (lambda x: f"{math.degrees(x):g} deg") if deg else (lambda x: f"{x:g} m")
    columns = "columns 'lower', 'upper'" if csv_columns else "key 'limits'"
    if lo > hi:
        raise DHTableError(f"{columns}: lower {show(lo)} is above upper {show(hi)}")
    if lo == hi:
        raise DHTableError(f"{columns}: zero-width limits [{show(lo)}, {show(hi)}]: a joint that "
                           "cannot move (give it a range, lower < upper)")
    if csv_columns and not lo <= value <= hi:  # in code, theta may be an offset (roboticstoolbox's); see from_dh
        raise DHTableError(f"column '{key}': {show(value)} is outside the limits "
                           f"[{show(lo)}, {show(hi)}] ({columns})")


def _link_in_body(joint: Joint, row: Mapping[str, Any], K: np.ndarray) -> Link:
    """Mass properties given in the DH frame, which is the body frame times K."""
    if "mass" not in row:
        return Link()
    R = K[:3, :3]
    com = K @ np.append(np.asarray(row["com"], float), 1.0)
    Ib = R @ inertia_tensor(row["inertia"]) @ R.T
    return Link(mass=float(row["mass"]), inertia=inertia_products(Ib), mu=None, com=tuple(float(v) for v in com[:3]))


def from_dh(
    table: Sequence[Mapping[str, Any]] | str | Path,
    convention: str = "standard",
    name: str = "DH robot",
    gravity: float = 9.81,
    payload: float = 0.0,
) -> Robot:
    """A C-B robot from a Denavit-Hartenberg table.

    Parameters
    ----------
    table : sequence of mappings, or a CSV path
        One row a joint with ``type`` ("R" or "P"), ``a`` [m], ``alpha`` [rad], ``d`` [m],
        ``theta`` [rad] (for the joint variable, its reference value) and ``limits``
        [rad or m]; optionally ``mass`` [kg], ``com`` [m] and ``inertia``
        [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] in the DH link frame. A CSV path is read by
        :func:`read_dh_csv` (degrees there).
    convention : {"standard", "modified"}
        Standard DH, or Craig's modified DH (row i holds a_{i-1}, alpha_{i-1}).
    name : str
    gravity : float
        [m/s^2] along -Z.
    payload : float
        [kg] at the last frame's origin.

    Raises
    ------
    DHTableError
        Naming the file, the row and the column: a missing or non-numeric value, limits
        with ``lower >= upper``, and, for a CSV table, a theta (R) or d (P) outside its
        row's limits (a table that imports is a robot file that loads). A table given in
        code may hold such a value (roboticstoolbox's offsets); that robot works but
        :func:`cbkit.robotfile.write_robot` refuses to write it, naming the joint.
    """
    label = "<table>"
    csv_columns = isinstance(table, (str, Path))  # problems named by the CSV's columns lower, upper
    if csv_columns:
        label = str(table)
        table = read_dh_csv(table)
    if convention not in ("standard", "modified"):
        raise DHTableError(f"{label}: unknown convention {convention!r}; choose standard or modified")
    rows = list(table)
    if not rows:
        raise DHTableError(f"{label}: no rows")
    joints: list[Joint] = []
    links: list[Link] = []
    i = 0  # the row a problem is reported at (row 1 for the modified table's base offset)
    try:
        if convention == "modified" and (rows[0]["a"] != 0.0 or rows[0]["alpha"] != 0.0):
            joints.append(Joint(JointType.F, r=float(rows[0]["a"]), alpha=float(rows[0]["alpha"])))
            links.append(Link())
        for i, row in enumerate(rows):
            if convention == "standard":
                a, alpha = row["a"], row["alpha"]
            else:
                nxt = rows[i + 1] if i + 1 < len(rows) else {"a": 0.0, "alpha": 0.0}
                a, alpha = nxt["a"], nxt["alpha"]
            jtype = JointType(row["type"])
            _check_limits(jtype, row, csv_columns)
            joint = Joint(jtype, theta=float(row["theta"]), h=float(row["d"]), r=float(a), alpha=float(alpha),
                          limits=tuple(float(v) for v in row["limits"]), name=row.get("name"))
            if convention == "standard":
                K = after_motion(joint)  # DH frame i = C-B frame i+1 = body frame * K
            else:
                K = shape_matrix(0.0, joint.h, 0.0, 0.0, 0.0) if jtype is JointType.R else np.eye(4)
            joints.append(joint)
            links.append(_link_in_body(joint, row, K))
    except KeyError as exc:
        raise DHTableError(f"{label}: row {i + 1}: key {exc.args[0]!r} is missing") from None
    except (CBKitError, ValueError) as exc:
        raise DHTableError(f"{label}: row {i + 1}: {exc}") from None
    return Robot(name=name, source=f"from a {convention} DH table {label}", joints=tuple(joints), links=tuple(links),
                 gravity=gravity, payload=payload)
