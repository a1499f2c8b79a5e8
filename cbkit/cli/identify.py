"""``cbkit identify ROBOT LOG``: the inertial parameters a robot's log shows, against its model.

The log is a CSV or NPZ file of measured joint values, rates, accelerations and torques
(SI: rad, m, rad/s, m/s, N m, N). The command estimates the base parameters by weighted
least squares (:func:`cbkit.regressor.identify`), prints them with their standard
errors and the estimate constrained to physical consistency beside them
(:func:`cbkit.regressor.physical_fit`), names the links whose parameters differ from the model, and exits 0 when the log
agrees with the model, 1 when it differs, 2 on a bad file or argument.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..regressor import PARAMETER_NAMES, identify, inertial_parameters
from .common import add_robot_arg, robot_of, table
from .exits import EXIT_FAIL, EXIT_OK

__all__ = ["register", "read_log", "KEYS", "MAX_LOG_BYTES", "max_samples"]

#: the four series a log holds
KEYS = ("q", "qd", "qdd", "tau")
#: the largest log file read [bytes]
MAX_LOG_BYTES = 2**30


def register(sub) -> None:
    """Add ``identify`` to the ``cbkit`` parser's subcommands."""
    p = sub.add_parser("identify", help="estimate the inertial parameters from a log of q, qd, qdd, tau and name the "
                                        "links that differ from the model (exit 0 same, 1 differs, 2 bad input)")
    add_robot_arg(p)
    p.add_argument("log", metavar="LOG",
                   help="CSV (header: q_<variable>, qd_<velocity>, qdd_<velocity>, tau_<velocity>, or q0, q1, ...) "
                        "or NPZ (arrays q (N, nq), qd, qdd, tau (N, nv)); SI units")
    p.add_argument("--alpha", type=float, default=1e-3, help="significance level of the tests (default 1e-3)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_cmd_identify)


def _columns(robot, key: str) -> tuple[list[str], list[str]]:
    """The two accepted column namings of a key: by name, by index."""
    names = robot.variable_names if key == "q" else robot.velocity_names
    return [f"{key}_{n}" for n in names], [f"{key}{k}" for k in range(len(names))]


def _finite(path, key: str, arr: np.ndarray) -> None:
    bad = np.argwhere(~np.isfinite(arr))
    if len(bad):
        row, col = (int(v) for v in bad[0])
        raise InputError(f"{path}: key {key!r}: a non-finite value ({arr[row, col]}) at sample {row}, column {col}")


def _check_npz_member(path: Path, data, key: str, robot) -> None:
    """Refuse a member whose header announces more values than a log may hold, before it
    is decompressed (a few compressed bytes can announce gigabytes)."""
    from numpy.lib import format as npy

    with data.zip.open(f"{key}.npy") as member:
        version = npy.read_magic(member)
        shape, _, _ = (npy.read_array_header_1_0 if version == (1, 0) else npy.read_array_header_2_0)(member)
    width = robot.nq if key == "q" else robot.nv
    if int(np.prod(shape, dtype=np.int64)) > max_samples(robot) * width:
        raise InputError(f"{path}: key {key!r} has shape {tuple(shape)}: more than {max_samples(robot):,} samples, the "
                         f"most a log of {robot.name!r} may hold (its regressor within MAX_BATCH_VALUES)")


def _read_npz(path: Path, robot) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            present = set(data.files)
            out = {}
            for key in KEYS:
                if key not in present:
                    raise InputError(f"{path}: key {key!r} is missing (a log holds {', '.join(KEYS)}; found "
                                     f"{', '.join(sorted(present)) or 'none'})")
                _check_npz_member(path, data, key, robot)
                raw = data[key]
                if raw.dtype.kind not in "iuf":
                    raise InputError(f"{path}: key {key!r} holds {raw.dtype} values, not numbers")
                out[key] = np.asarray(raw, dtype=float)
    except InputError:
        raise
    except Exception as exc:  # numpy's own errors on a file that is not an npz (or holds objects)
        raise InputError(f"{path}: not a readable NPZ log: {' '.join(str(exc).split())[:200]}") from None
    return out


def max_samples(robot) -> int:
    """The most samples a log of this robot may hold: its regressor, (N, nv, 10 n), within
    :data:`cbkit.state.MAX_BATCH_VALUES`."""
    from ..state import MAX_BATCH_VALUES

    return max(1, MAX_BATCH_VALUES // (robot.nv * 10 * robot.n))


def _read_csv(path: Path, robot) -> dict[str, np.ndarray]:
    """A CSV log, read row by row (never the whole file in Python lists) up to
    :func:`max_samples` rows."""
    import csv

    limit = max_samples(robot)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                raise InputError(f"{path}: empty: a CSV log needs a header row and one row per sample")
            header = [h.strip() for h in header]
            index = {}
            for k, h in enumerate(header):
                if h in index:
                    raise InputError(f"{path}: column {h!r} appears twice")
                index[h] = k
            chosen = []  # (key, column names)
            for key in KEYS:
                by_name, by_index = _columns(robot, key)
                cols = (by_name if all(c in index for c in by_name)
                        else by_index if all(c in index for c in by_index) else None)
                if cols is None:
                    missing = next(c for c in by_name if c not in index)
                    raise InputError(f"{path}: column {missing!r} is missing (key {key!r}: columns "
                                     f"{by_name[0]}..{by_name[-1]} or {by_index[0]}..{by_index[-1]})")
                chosen.append((key, cols))
            where = [(key, name, index[name]) for key, cols in chosen for name in cols]
            blocks, block, r = [], [], 0
            for r, row in enumerate(reader, start=2):
                if r - 1 > limit:
                    raise InputError(f"{path}: more than {limit:,} samples, the most a log of {robot.name!r} may hold "
                                     "(its regressor within MAX_BATCH_VALUES)")
                if len(row) != len(header):
                    raise InputError(f"{path}: row {r} has {len(row)} cells; the header has {len(header)}")
                values = []
                for key, name, k in where:
                    try:
                        values.append(float(row[k]))
                    except ValueError:
                        raise InputError(f"{path}: row {r}, column {name!r} (key {key!r}): {row[k][:40]!r} is not a "
                                         "number") from None
                block.append(values)
                if len(block) == 10_000:
                    blocks.append(np.array(block))
                    block = []
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: not a readable CSV log: {' '.join(str(exc).split())[:200]}") from None
    if block:
        blocks.append(np.array(block))
    table_ = np.concatenate(blocks) if blocks else np.zeros((0, len(where)))
    out, k = {}, 0
    for key, cols in chosen:
        out[key] = table_[:, k:k + len(cols)]
        k += len(cols)
    return out


def read_log(path, robot) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd, tau of a log file, checked: shapes (N, nq), (N, nv) x 3, finite, the same N.

    Raises
    ------
    InputError
        One line naming the file and the key (or column, row) at fault.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    size = path.stat().st_size
    if size > MAX_LOG_BYTES:
        raise InputError(f"{path}: {size:,} bytes; a log may hold at most {MAX_LOG_BYTES:,} (MAX_LOG_BYTES)")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        data = _read_npz(path, robot)
    elif suffix == ".csv":
        data = _read_csv(path, robot)
    else:
        raise InputError(f"{path}: a log is a .csv or .npz file, not {suffix or 'a file without an extension'!r}")
    N = None
    for key in KEYS:
        arr = data[key]
        width = robot.nq if key == "q" else robot.nv
        what = "nq" if key == "q" else "nv"
        if arr.ndim != 2 or arr.shape[1] != width:
            raise InputError(f"{path}: key {key!r} has shape {arr.shape}; expected (N, {width}) ({what} of "
                             f"{robot.name!r})")
        if N is None:
            N = arr.shape[0]
        elif arr.shape[0] != N:
            raise InputError(f"{path}: key {key!r} has {arr.shape[0]} samples, key 'q' {N}")
        _finite(path, key, arr)
    if N == 0:
        raise InputError(f"{path}: no samples")
    return data["q"], data["qd"], data["qdd"], data["tau"]


def _model_link(robot, name: str) -> np.ndarray:
    i = robot.link_names.index(name)
    return inertial_parameters(robot)[10 * i:10 * i + 10]


def _physical_json(robot, result) -> dict:
    fit = result.consistent
    return {"method": "log-Cholesky (Rucker & Wensing 2022), scipy least_squares",
            "least_squares_physical": bool(fit.least_squares_physical), "physical": bool(fit.physical),
            "chi2_increase": fit.chi2_increase, "max_z": fit.max_z, "converged": bool(fit.success),
            "base_parameters": dict(zip(result.base.names, map(float, fit.estimate))),
            "links": {robot.link_names[i]: dict(zip(PARAMETER_NAMES, map(float, fit.parameters[10 * i:10 * i + 10])))
                      for i in fit.fitted_indices}}


def _print_physical(robot, fit) -> None:
    print("physically consistent estimate (log-Cholesky, every link a rigid body: mass > 0, inertia positive "
          "definite, the triangle inequality):")
    if fit.least_squares_physical:
        print(f"  the least-squares estimate is physical (the constrained fit reaches it: chi2 + {fit.chi2_increase:.3g})")
    else:
        print(f"  the least-squares estimate is NOT physically consistent: the best physical estimate found raises chi2 "
              f"by {fit.chi2_increase:.4g} and lies at most {fit.max_z:.3g} standard errors from it"
              + ("" if fit.success else " (the optimiser stopped at its evaluation limit, near the edge of the "
                                        "physical set)"))


def _cmd_identify(args) -> int:
    robot = robot_of(args)
    q, qd, qdd, tau = read_log(args.log, robot)
    try:
        result = identify(robot, q, qd, qdd, tau, alpha=args.alpha)
    except InputError as exc:
        raise InputError(f"{args.log}: {exc.one_line()}") from None
    if args.json:
        print(json.dumps({
            "robot": robot.name, "log": str(args.log), "samples": result.samples, "rank": result.base.rank,
            "differs": bool(result.differs), "p_value": result.p_value, "chi2": result.chi2, "alpha": result.alpha,
            "links": list(result.links), "sigma": result.sigma.tolist(),
            "base_parameters": [{"name": n, "model": float(m), "estimate": float(e), "standard_error": float(s)}
                                for n, m, e, s in zip(result.base.names, result.model, result.estimate,
                                                      result.standard_error)],
            "physical": result.physical,
            "physical_estimate": _physical_json(robot, result),
            "link_estimates": {name: {"model": dict(zip(PARAMETER_NAMES, map(float, _model_link(robot, name)))),
                                      "estimate": dict(zip(PARAMETER_NAMES, map(float, est)))}
                               for name, est in result.link_estimates.items()},
        }, indent=1))
    else:
        print(f"{robot.name}: {result.samples} samples of {args.log}, {result.base.rank} base parameters "
              "(each a parameter of its link plus what it cannot be told from: docs/derivatives.md)")
        rows = [[n, m, e, s, (e - m) / s] for n, m, e, s in zip(result.base.names, result.model, result.estimate,
                                                                  result.standard_error)]
        print(table(["base parameter", "model", "estimate", "std error", "z"], rows))
        print("torque noise per joint (estimated): " + ", ".join(f"{n} {s:.3g}" for n, s in
                                                                 zip(robot.velocity_names, result.sigma)))
        print(f"chi2 = {result.chi2:.4g} on {result.base.rank} degrees of freedom, p = {result.p_value:.3g} "
              f"(alpha {result.alpha:g})")
        _print_physical(robot, result.consistent)
        if result.differs:
            print("DIFFERS: the log is not the model; links whose parameters differ: "
                  + (", ".join(result.links) or "none singled out (a change spread over the links)"))
            for name, est in result.link_estimates.items():
                model = _model_link(robot, name)
                print(f"  {name}: mass {model[0]:.6g} kg in the model, {est[0]:.6g} kg estimated (the model plus the "
                      "smallest change that explains the log)")
                if result.physical[name]:
                    print(f"  {name}: the estimate is not physically consistent: {'; '.join(result.physical[name])}")
        else:
            print("SAME: the log agrees with the model's inertial parameters")
    return EXIT_FAIL if result.differs else EXIT_OK
