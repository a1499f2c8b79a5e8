"""Mutation check: does the test suite catch deliberate bugs? (Not part of CI.)

Each mutant is one small edit of one library file (a sign, a dropped term, a swapped
index, a 1e-6 m shift). For each, the script applies the edit to a scratch copy of the
working tree, runs the tests that should see it (``pytest -x -m "not slow"`` on the
files listed with the mutant) against that copy, and reports ``caught`` (a test failed:
the first one is named) or ``survived``, with the run time. The working tree itself is
never edited.

The copy is laid out as the package is installed (``cbkit/converters``,
``cbkit/validation``, ``cbkit/robots`` inside ``cbkit/``) and put first on
``PYTHONPATH``, so the copy's modules are imported, not the editable install's. The
numba cache is copied along and restored after each kernel mutant, so only a mutant of
``cbkit/_kernels.py`` recompiles the kernels (about a minute on 2 cores).

Usage (from the repository root, in the environment the tests run in)::

    python benchmarks/mutations.py                 # every mutant, a table at the end
    python benchmarks/mutations.py --list          # the mutants and their tests
    python benchmarks/mutations.py -k thesis -k payload   # mutants whose name contains a word
    python benchmarks/mutations.py --check         # only check every edit applies

Exit status 0 when every mutant is caught, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: package directories of the source tree and where the installed layout puts them
LAYOUT = {"cbkit": "cbkit", "converters": "cbkit/converters", "validation": "cbkit/validation", "robots": "cbkit/robots"}


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str            # in the source tree (cbkit/..., converters/..., validation/...)
    old: str             # must occur exactly once in the file
    new: str
    tests: tuple[str, ...]


DYN = ("tests/test_dynamics.py", "tests/test_thesis_reference.py")
ENG = ("tests/test_engines.py", "tests/test_outside_models.py")
KIN = ("tests/test_kinematics.py", "tests/test_dynamics.py")

MUTANTS = [
    # -- the eight of issue 25 ------------------------------------------------------------
    Mutant("issue25: moment balance sign (numpy sweep)", "cbkit/dynamics.py",
           "+ np.cross(c[..., i, :] - Ji, f)", "- np.cross(c[..., i, :] - Ji, f)", DYN),
    Mutant("issue25: prismatic Coriolis term (kernel)", "cbkit/_kernels.py",
           "ab = _axpy(hdd, z, _axpy(2.0, wz,", "ab = _axpy(hdd, z, _axpy(1.0, wz,", KIN),
    Mutant("issue25: gravity on the payload (kernel)", "cbkit/_kernels.py",
           "mp * W[n, AF, 0], mp * W[n, AF, 1], mp * (W[n, AF, 2] + g)",
           "mp * W[n, AF, 0], mp * W[n, AF, 1], mp * W[n, AF, 2]", DYN),
    Mutant("issue25: S joint Jacobian column (kernel phi rate)", "cbkit/_kernels.py",
           "wbv = _axpy(phd, y, w1)", "wbv = _axpy(-phd, y, w1)", KIN),
    Mutant("issue25: 1e-6 m shift in the URDF exporter", "converters/urdf.py",
           "        attach.append(tip)\n",
           "        attach.append((tip[0], tip[1] @ shape_matrix(0.0, 1e-6, 0.0, 0.0, 0.0)))\n",
           ("tests/test_urdf.py", "tests/test_engines.py")),
    Mutant("issue25: thesis phi'' sign (_relative_rates)", "cbkit/dynamics.py",
           "alpha[..., i, :] += y * xdd[..., 1:2]", "alpha[..., i, :] -= y * xdd[..., 1:2]", DYN),
    Mutant("issue25: thesis payload drops - A_n", "cbkit/dynamics.py",
           "a_load = A[..., -1, :] - A[..., origin[-1], :]", "a_load = A[..., -1, :]", DYN),
    Mutant("issue25: Ixy <-> Iyz in inertia_tensor", "cbkit/model.py",
           "ixx, iyy, izz, ixy, iyz, ixz = np.moveaxis(p, -1, 0)", "ixx, iyy, izz, iyz, ixy, ixz = np.moveaxis(p, -1, 0)",
           ("tests/test_outside_models.py", "tests/test_notation.py")),
    # -- more of the thesis formulation ---------------------------------------------------
    Mutant("thesis: theta'' of an S joint dropped", "cbkit/dynamics.py",
           "alpha[..., i, :] = z * xdd[..., :1]", "alpha[..., i, :] = z * xdd[..., :1] * (joint.type is not JointType.S)",
           DYN),
    Mutant("thesis: P link C.G. not moved with h (eq. 3.9 ignored)", "cbkit/dynamics.py",
           "+ mu * (J[..., 1:, :] - J[..., origin, :])[..., mu_links, :])",
           "+ 0.0 * mu * (J[..., 1:, :] - J[..., origin, :])[..., mu_links, :])", DYN),
    # -- one per kernel -----------------------------------------------------------------
    Mutant("kernel _backward: moment of the link force", "cbkit/_kernels.py",
           "_cross(rc, f)", "_cross(f, rc)", DYN),
    Mutant("kernel _link_inertia: payload rotational inertia 1 % high", "cbkit/_kernels.py",
           "I[j, r, k] += mp * (", "I[j, r, k] += 1.01 * mp * (", ("tests/test_analysis.py", "tests/test_engines.py")),
    Mutant("kernel _mass_matrix: phi diagonal, translated links 1 % heavy", "cbkit/_kernels.py",
           "diag[j] = _pair(y, zero, La, pa) + _pair(wt, vt, Lb, pb)", "diag[j] = _pair(y, zero, La, pa) + 1.01 * _pair(wt, vt, Lb, pb)",
           ("tests/test_analysis.py", "tests/test_engines.py")),
    Mutant("kernel _cholesky_solve: back substitution sign", "cbkit/_kernels.py",
           "s -= A[k, i] * x[k]", "s += A[k, i] * x[k]", ("tests/test_aba.py", "tests/test_analysis.py")),
    Mutant("kernel _rnea_local_range: the bias force's w x (m v - h x w) sign", "cbkit/_kernels.py",
           "S[i, LF + 1, 0] = f0 + w1 * l2 - w2 * l1", "S[i, LF + 1, 0] = f0 + w1 * l2 + w2 * l1",
           ("tests/test_backends.py", "tests/test_dynamics.py")),
    Mutant("kernel _body_in_parent: a P joint slides the wrong way", "cbkit/_kernels.py",
           "else 0.0) + k2 * hh", "else 0.0) - k2 * hh", ("tests/test_aba.py", "tests/test_backends.py")),
    Mutant("kernel _rnea_parallel: last state of each chunk skipped", "cbkit/_kernels.py",
           "_rnea_range(c * N // chunks, (c + 1) * N // chunks,", "_rnea_range(c * N // chunks, (c + 1) * N // chunks - 1,",
           ("tests/test_backends.py", "tests/test_dynamics.py")),
    Mutant("kernel _poses_range: an S joint's tip offset a (cos phi, 0, sin phi)", "cbkit/_kernels.py",
           "t0, t1, t2 = a * T[0, at + k + 1], 0.0, a * T[1, at + k + 1]",
           "t0, t1, t2 = a * T[1, at + k + 1], 0.0, a * T[0, at + k + 1]",
           ("tests/test_batches.py", "tests/test_kinematics.py")),
    Mutant("kernel _block_trig: a block's last state keeps the previous block's angles", "cbkit/_kernels.py",
           "_trig_into(q.reshape(-1), b0 * dof, (b1 - b0) * dof, T)",
           "_trig_into(q.reshape(-1), b0 * dof, (b1 - b0 - 1) * dof, T)",
           ("tests/test_batches.py", "tests/test_backends.py")),
    Mutant("kernel _sincos: the cosine's sign in one quadrant", "cbkit/_kernels.py",
           "co = -co if ((n + 1) & 2) == 2 else co", "co = -co if (n & 2) == 2 else co",
           ("tests/test_batches.py", "tests/test_kinematics.py")),
    Mutant("numpy kinematics: Coriolis factor of the product rule", "cbkit/kinematics.py",
           "Hdd @ f.V + 2.0 * (Hd @ f.dV) * w", "Hdd @ f.V + 1.0 * (Hd @ f.dV) * w", ("tests/test_backends.py", *KIN)),
    # -- one per converter ----------------------------------------------------------------
    Mutant("converter urdf import: inertia rotated the wrong way", "converters/urdf_reader.py",
           "parts.setdefault(carrier, []).append((mass, T[:3, 3], R @ I @ R.T))",
           "parts.setdefault(carrier, []).append((mass, T[:3, 3], R.T @ I @ R))",
           ("tests/test_outside_models.py", "tests/test_converters.py")),
    Mutant("converter urdf export: inertia products not negated", "converters/urdf.py",
           "inertia=link.inertia_matrix)", "inertia=link.inertia_matrix * (2 * np.eye(3) - 1))",
           ("tests/test_outside_models.py", "tests/test_engines.py")),
    Mutant("converter dh: modified DH takes this row's a", "converters/dh.py",
           'a, alpha = nxt["a"], nxt["alpha"]', 'a, alpha = row["a"], nxt["alpha"]', ("tests/test_converters.py",)),
    # -- one per engine adapter -----------------------------------------------------------
    Mutant("engine pinocchio: crba's lower triangle not mirrored", "validation/engines/pinocchio_engine.py",
           "M = np.triu(M) + np.triu(M, 1).T", "M = np.triu(M) + np.triu(M, 1)", ENG),
    Mutant("engine mujoco: applied force halved in forward dynamics", "validation/engines/mujoco_engine.py",
           "d.qfrc_applied[self._vsel] = tau if", "d.qfrc_applied[self._vsel] = 0.5 * tau if", ENG),
    Mutant("engine drake: gravity forces' sign", "validation/engines/drake_engine.py",
           "g = -self.plant.CalcGravityGeneralizedForces(self.ctx)[self._vsel]",
           "g = self.plant.CalcGravityGeneralizedForces(self.ctx)[self._vsel]", ENG),
    Mutant("engine urdf_model: mimic multiplier ignored", "validation/engines/urdf_model.py",
           "out = (mult * gl, mult * cl + off)", "out = (gl, cl + off)", ENG),
    # -- issue 31/32: whole-robot URDF export and import --
    Mutant("converter urdf export: branch joints named so that urdfdom reorders them", "converters/urdf.py",
           'name=f"cb_branch{i:05d}"', 'name=f"cb_branch{i}"',
           ("tests/test_export.py::test_wide_trees_with_mimic_joints_export_and_reread_in_pinocchio",)),
    Mutant("converter urdf import: child joints in file order, not by name (q not Pinocchio's on Talos)",
           "converters/urdf_reader.py", "kids.sort(key=lambda j: j.name)", "kids.sort(key=lambda j: 0)",
           ("tests/test_converters.py::test_q_is_in_pinocchios_order_on_random_trees_named_out_of_document_order",)),
    Mutant("converter urdf import: a fixed origin folded into an R link drops its h", "converters/urdf_reader.py",
           "h=jf.h if jp.type is JointType.R else jp.h", "h=jp.h",
           ("tests/test_converters.py::test_whole_tree_imports_that_fold_origins_equal_pinocchio",)),
    Mutant("converter urdf export: origins' rpy by the usual atan2 formulas (gimbal lock)", "converters/urdf.py",
           "xyz, rpy = T[:3, 3], matrix_rpy(T[:3, :3])",
           "xyz, rpy = T[:3, 3], (np.arctan2(T[2, 1], T[2, 2]), np.arctan2(-T[2, 0], np.hypot(T[0, 0], T[1, 0])), "
           "np.arctan2(T[1, 0], T[0, 0]))",
           ("tests/test_export.py::test_tiagos_root_keeps_its_name_and_place",
            "tests/test_export.py::test_every_outside_model_exports_as_the_same_robot")),
    Mutant("converter urdf export: the root named base_link wherever the file's root is", "converters/urdf.py",
           "    base_name = _root_name(robot)", '    base_name = "base_link" if "base_link" not in taken else "cb_base"',
           ("tests/test_export.py::test_tiagos_root_keeps_its_name_and_place",)),
    Mutant("compare: a tree's Jacobians of the file's last link again (Tiago: fixed to the base)",
           "validation/compare.py", "jacobians, chosen = jacobian_frames(model, named) if (whole or floating)",
           "jacobians, chosen = ((links[-1],), 'last') if not named else jacobian_frames(model, named)\n"
           "    _unused = jacobian_frames(model, named) if (whole or floating)",
           ("tests/test_compare.py::test_a_trees_jacobians_default_to_its_moving_leaves_with_mass",)),
    Mutant("compare: a check zero for every party passes silently (no vacuous finding)", "validation/compare.py",
           "if values and all(np.all(v[key] == 0) for v in values.values()):",
           "if False and all(np.all(v[key] == 0) for v in values.values()):",
           ("tests/test_compare.py::test_a_trees_jacobians_default_to_its_moving_leaves_with_mass",)),
    Mutant("draw: every link label written, overprinting", "cbkit/drawing.py",
           "kept = _placed_labels(ax, fig, items, 6)", "kept = items",
           ("tests/test_drawing.py::test_draw_labels_a_tree_without_overprinting_and_stars_its_feet",)),
    # -- issue 31/32: verdicts (cbkit a party, non-finite errors, explanations, tolerances) --
    Mutant("verdict: a finding explains a disagreement of parties it does not move (MuJoCo's repair, cbkit vs "
           "Pinocchio)", "validation/compare.py",
           "return quantity in self.affects and bool({a, b} & self.parties)",
           "return quantity in self.affects and bool(self.parties)",
           ("tests/test_verdicts.py::test_a_repair_explains_only_disagreements_of_the_party_it_moves",
            "tests/test_verdicts.py::test_a_real_cbkit_vs_pinocchio_disagreement_stays_unexplained_beside_mujoco_s_repair")),
    Mutant("verdict: a tolerance compared with < at the boundary", "validation/tolerances.py",
           "(error <= np.asarray(tol, dtype=float))", "(error < np.asarray(tol, dtype=float))",
           ("tests/test_verdicts.py::test_within_is_finite_and_inclusive_at_the_boundary",
            "tests/test_verdicts.py::test_a_check_exactly_at_its_tolerance_passes_and_a_nan_fails")),
    Mutant("verdict: an infinite error within an infinite tolerance (FD at a singular M)", "validation/tolerances.py",
           "ok = np.isfinite(error) & (error <= np.asarray(tol, dtype=float))",
           "ok = error <= np.asarray(tol, dtype=float)",
           ("tests/test_verdicts.py::test_within_is_finite_and_inclusive_at_the_boundary",
            "tests/test_verdicts.py::test_an_infinite_error_disagrees_in_compare_and_its_table")),
    Mutant("verdict: cbkit refusing the file is not a refusal (the engines' agreement reported as agree)",
           "validation/compare.py",
           'if self.refused or len(self.parties) < 2 or "cbkit" not in self.parties:',
           'if [n for n in self.refused if n != "cbkit"] or len(self.parties) < 2:',
           ("tests/test_verdicts.py::test_a_file_cbkit_refuses_is_not_compared_however_the_engines_agree",)),
    Mutant("verdict: a many-file row that says agree beside a refusal", "validation/compare.py",
           'if verdict == AGREE and (row.get("refused") or not row.get("agree", False)):',
           'if verdict == AGREE and not row.get("agree", False):',
           ("tests/test_verdicts.py::test_the_many_files_exit_status_and_row_verdicts",)),
    Mutant("verdict: many files exit 1 on a not-compared file", "validation/compare.py",
           "return VERDICT_EXIT[NOT_COMPARED] if NOT_COMPARED in verdicts or not rows else VERDICT_EXIT[AGREE]",
           "return VERDICT_EXIT[DISAGREE] if NOT_COMPARED in verdicts or not rows else VERDICT_EXIT[AGREE]",
           ("tests/test_verdicts.py::test_the_many_files_exit_status_and_row_verdicts",)),
    Mutant("verdict: the zoo hides an unexplained quantity beside a named cause", "validation/compare.py",
           'causes = sorted({f.element for d in ds for f in d.causes}) + [f"unexplained {d.quantity}" for d in ds',
           'causes = sorted({f.element for d in ds for f in d.causes}) or [f"unexplained {d.quantity}" for d in ds',
           ("tests/test_verdicts.py::test_the_zoo_names_every_unexplained_quantity_beside_a_named_cause",)),
    Mutant("verdict: a zoo row cbkit refused while the engines agree counted as agree", "validation/zoo.py",
           "    verdict = row_verdict(row)\n    if verdict == AGREE:",
           '    verdict = row_verdict(row) if "cbkit" not in row.get("refused", {}) else AGREE\n    if verdict == AGREE:',
           ("tests/test_verdicts.py::test_the_zoo_names_every_unexplained_quantity_beside_a_named_cause",)),
    # -- issue 31/32: regression baselines, check and names --
    Mutant("baseline reader: a link's com not checked (a corrupt com read without error)", "validation/regression.py",
           'for key, size in (("mass", None), ("com", 3), ("inertia", 6)):',
           'for key, size in (("mass", None), ("inertia", 6)):',
           ("tests/test_regression.py::test_the_reader_checks_every_key_of_every_link_s_mass_properties",)),
    Mutant("check message: the forces row names the neighbouring link", "validation/regression.py",
           "return f\"joint {joints[index[0]]} (link {links[index[0]]}), {'xyz'[index[1]]}\"",
           "return f\"joint {joints[index[0]]} (link {links[index[0] - 1]}), {'xyz'[index[1]]}\"",
           ("tests/test_regression.py::test_the_check_names_the_culprit_not_its_neighbour",)),
    Mutant("check message: a changed link's note names the link after it", "validation/regression.py",
           "for i, (name, l) in enumerate(zip(robot.link_names, robot.links))]",
           "for i, (name, l) in enumerate(zip(robot.link_names[1:] + robot.link_names[:1], robot.links))]",
           ("tests/test_regression.py::test_the_check_names_the_culprit_not_its_neighbour",)),
    Mutant("check message: a fused link's note lists the URDF links of the C-B link before it",
           "validation/regression.py", 'now = {r["name"]: (i, r) for i, r in enumerate(_link_records(robot))}',
           'now = {r["name"]: (i - 1, r) for i, r in enumerate(_link_records(robot))}',
           ("tests/test_regression.py::test_check_of_a_fused_link_names_the_urdf_links_and_the_change",)),
    Mutant("model hash: names left out (a renamed joint or link hashes alike)", "validation/regression.py",
           "parts.append([j.type.value, robot.joint_names[i], robot.link_names[i], int(robot.parents[i]), mimic,",
           "parts.append([j.type.value, int(robot.parents[i]), mimic,",
           ("tests/test_regression.py::test_the_model_hash_covers_names_couplings_and_the_floating_root",
            "tests/test_regression.py::test_check_reports_a_rename_as_a_rename")),
    Mutant("model hash: 10 significant digits of a zero (a BLAS kernel's 1e-20 changes the hash)",
           "validation/regression.py", "0.0 if abs(v) <= 1e-12 * unit else float(", "0.0 if v == 0 else float(",
           ("tests/test_regression.py::test_the_model_hash_does_not_see_a_computation_s_noise",)),
    Mutant("check: the stored joints list ignored beside the structure record", "validation/regression.py",
           'for old_joints in ([e["joint"] for e in stored] if stored is not None else None, data.get("joints")):',
           'for old_joints in ([e["joint"] for e in stored] if stored is not None else data.get("joints"),):',
           ("tests/test_regression.py::test_check_refuses_or_reports_a_baseline_with_tampered_names",)),
    Mutant("check: a mimic multiplier not compared", "validation/regression.py",
           'renamed.get(a["leader"], a["leader"]) != b["leader"] or _differs(a["multiplier"], b["multiplier"])',
           'renamed.get(a["leader"], a["leader"]) != b["leader"]',
           ("tests/test_regression.py::test_check_refuses_or_reports_a_baseline_with_tampered_names",
            "tests/test_regression.py::test_check_reports_a_changed_mimic_multiplier")),
    Mutant("name rule: the C1 range taken as printable (only C0 refused)", "cbkit/model.py",
           'if unicodedata.category(ch) in ("Cc", "Cs", "Zl", "Zp") or ch in _BIDI:',
           'if ord(ch) < 32 or unicodedata.category(ch) in ("Cs", "Zl", "Zp") or ch in _BIDI:',
           ("tests/test_names.py",)),
    Mutant("mass check: the triangle inequality not checked", "cbkit/model.py",
           "if eig.sum() > 0 and 2 * eig.max() > eig.sum() * (1 + 1e-9):",
           "if eig.sum() > 0 and eig.max() > eig.sum() * (1 + 1e-9):",
           ("tests/test_model.py",)),
    # -- issue 31/32: named frames, the CRBA far along a prismatic joint, lean states, IK on C-B trees --
    Mutant("IK tree code: a joint's frame taken as the previous link's tip (parent = previous, as after a URDF "
           "import)", "cbkit/_ik_kernels.py", "            o = par[a] + 1", "            o = a",
           ("tests/test_ik.py::test_compiled_ik_reaches_every_leaf_of_a_native_cb_tree",
            "tests/test_kinematics.py::test_the_frame_kernel_equals_the_numpy_path_at_every_frame")),
    Mutant("IK tree code: the walk to the base steps to the previous link, not the parent", "cbkit/_ik_kernels.py",
           "        a = par[a]", "        a = a - 1",
           ("tests/test_ik.py::test_compiled_ik_reaches_every_leaf_of_a_native_cb_tree",
            "tests/test_kinematics.py::test_the_frame_kernel_equals_the_numpy_path_at_every_frame")),
    Mutant("frame kernel: a free root's angular columns with the lever arm reversed", "cbkit/_ik_kernels.py",
           "                    v = _cross(e, d)", "                    v = _cross(d, e)",
           ("tests/test_kinematics.py::test_the_frame_kernel_equals_the_numpy_path_at_every_frame",)),
    Mutant("frame kernel: a frame's path from the base without its first link", "cbkit/_ik_kernels.py",
           "    a = cb - 1 if cb is not None else link\n    path = []\n    while a >= 0:",
           "    a = cb - 1 if cb is not None else link\n    path = []\n    while a > 0:",
           ("tests/test_kinematics.py::test_the_frame_kernel_equals_the_numpy_path_at_every_frame",)),
    Mutant("external wrench: a C-B frame's moment taken about the link's joint centre, not its tip",
           "cbkit/dynamics.py", "link, P = cb - 1, k.frames[..., cb, :3, 3]", "link, P = cb - 1, k.frames[..., cb - 1, :3, 3]",
           ("tests/test_dynamics.py::test_an_external_wrench_is_the_transpose_of_its_frames_jacobian",)),
    Mutant("lean single state: the quaternion's norm squared within 2e-6 (the old rule, wider than the batch's)",
           "cbkit/_kernels.py", "- 1.0) > QUATERNION_LEAN:", "- 1.0) > 2e-6:",
           ("tests/test_dynamics.py::test_one_state_and_a_batch_accept_the_same_quaternions",)),
    Mutant("CRBA: a composite moved to its parent by the difference of positions from the base origin",
           "cbkit/_kernels.py", "            d = _get(W, i, FA)",
           "            d = (W[i, PB, 0] - W[p, PB, 0], W[i, PB, 1] - W[p, PB, 1], W[i, PB, 2] - W[p, PB, 2])",
           ("tests/test_backends.py::test_mass_matrix_does_not_depend_on_how_far_a_prismatic_joint_carried_the_robot",)),
    # -- issue 31/32: the app (exposure, hangs, frames, limits, meshes) --
    Mutant("app: a path outside the root taken", "cbkit/app/model.py",
           "if full != self.root and self.root not in full.parents:", "if False:",
           ("tests/test_app.py::test_a_path_outside_the_root_is_refused_before_anything_is_read_or_written",)),
    Mutant("app: any token accepted once one is given", "cbkit/app/ui.py",
           'if given is None or not hmac.compare_digest(given.encode("utf-8", "replace"), token.encode()):',
           "if given is None:",
           ("tests/test_app.py::test_every_request_needs_the_token_and_beyond_loopback_it_warns",)),
    Mutant("app: a save's target not checked to be a regular file (a FIFO blocks the mark's read)",
           "cbkit/app/model.py", "    if not stat.S_ISREG(st.st_mode):\n        from cbkit.files import file_kind",
           "    if stat.S_ISDIR(st.st_mode):\n        from cbkit.files import file_kind",
           ("tests/test_app.py::test_save_onto_a_pipe_or_a_device_is_refused_at_once_and_later_saves_work",)),
    Mutant("app: an upload's size checked after parsing", "cbkit/app/model.py",
           "        if len(data) > MAX_MODEL_BYTES:\n            raise InputError(f\"{label}: {len(data):,} bytes;",
           "        if False:\n            raise InputError(f\"{label}: {len(data):,} bytes;",
           ("tests/test_app.py::test_a_2000_deep_tree_and_a_huge_upload_are_refused_before_they_are_parsed",)),
    Mutant("app: a URDF's joints not counted before it is parsed", "cbkit/app/model.py",
           'count = data.count(b"<joint") if urdf else', 'count = 0 if urdf else',
           ("tests/test_app.py::test_a_2000_deep_tree_and_a_huge_upload_are_refused_before_they_are_parsed",)),
    Mutant("app: a tree's default frames include links fixed to the base", "cbkit/app/model.py",
           "if any(r.joints[j].type not in (JointType.F, JointType.X) for j in r.ancestors[i])]",
           "if True]",
           ("tests/test_app.py::test_a_link_fixed_to_the_base_is_never_a_default_frame",
            "tests/test_app.py::test_a_trees_readouts_follow_its_leaves_with_mass_or_the_frame_picked")),
    Mutant("app: the readouts follow the last link of a tree", "cbkit/app/model.py",
           "return [None] if self.robot.is_chain else self.default_frames()", "return [None]",
           ("tests/test_app.py::test_a_trees_readouts_follow_its_leaves_with_mass_or_the_frame_picked",)),
    Mutant("app: a continuous joint's slider at cbkit's +-pi, unlabelled", "cbkit/app/model.py",
           'return joint is not None and (joint.type == "continuous" or',
           'return joint is not None and (False or',
           ("tests/test_app.py::test_sliders_read_as_the_files_limits",)),
    Mutant("app: names put into the page unescaped", "cbkit/app/ui.py",
           "    return html.escape(shown_name(text))", "    return shown_name(text)",
           ("tests/test_app.py::test_names_from_a_file_are_escaped_in_the_page",)),
    Mutant("app: a visual's origin dropped", "cbkit/app/model.py",
           "return {v.name: poses[v.frame] @ v.origin for v in shown}", "return {v.name: poses[v.frame] for v in shown}",
           ("tests/test_app.py::test_a_missing_or_outside_mesh_is_named_and_package_uris_resolve",)),
    Mutant("app: a failed write names the temporary file", "cbkit/app/model.py",
           'raise InputError(f"{_short(str(self.path))}: cannot write: {exc.strerror or \'error\'}") from None',
           'raise InputError(f"{exc.filename}: cannot write: {exc.strerror or \'error\'}") from None',
           ("tests/test_app.py::test_an_error_while_writing_names_the_users_path_never_a_temporary_file",)),
    # -- issue 31/32: the command line's start, signals, extras and the compile notice --
    Mutant("cli: a Ctrl-C raised inside numba's or an engine's code", "cbkit/cli/__init__.py",
           "        if _inside_held_code(frame):\n            self.held = True",
           "        if False and _inside_held_code(frame):\n            self.held = True",
           ("tests/test_signals.py::test_a_ctrl_c_inside_a_held_package_waits_for_its_code_to_return",
            "tests/test_signals.py::test_a_ctrl_c_during_a_numba_compile_lets_the_compile_finish")),
    Mutant("cli: the URDF reader imported for --help", "cbkit/cli/common.py",
           "from ..state import check_magnitude, positive_int\n",
           "from ..state import check_magnitude, positive_int\nfrom ..loading import load_robot as _load  # noqa: F401\n",
           ("tests/test_cli.py::test_help_loads_no_urdf_library_no_kernels_and_no_engine",)),
    Mutant("cli: a command's extra not checked before it compiles", "cbkit/cli/common.py",
           "    extra, modules = EXTRAS.get(command, (None, ()))", "    extra, modules = EXTRAS.get('', (None, ()))",
           ("tests/test_cli.py::test_a_missing_extra_is_said_before_anything_compiles_or_loads",)),
    Mutant("cli: the compile notice into a caller's captured stderr", "cbkit/cli/first_run.py",
           "    return cli.CONSOLE or tty", "    return True",
           ("tests/test_first_run.py::test_the_compile_is_announced_by_the_command_not_to_a_captured_stderr",)),
    # -- issue 31/32: engines and inputs that take the run down --
    Mutant("engines: a joint without a name reaches PyBullet", "validation/engines/pybullet_engine.py",
           '        if not joint.get("name"):', "        if False:",
           ("tests/test_engine_isolation.py::test_pybullet_ends_the_process_on_a_joint_without_a_name_and_the_adapter_refuses_it",)),
    Mutant("engines: a non-finite mimic reaches the engines", "validation/engines/urdf_model.py",
           "if value is not None and not math.isfinite(float(value)):", "if False:",
           ("tests/test_engine_isolation.py::test_a_non_finite_mimic_is_refused_naming_the_file_and_the_joint",)),
    Mutant("engines: PyBullet's joint bound off by one", "validation/engines/pybullet_engine.py",
           "if joints >= PYBULLET_MAX_JOINTS:", "if joints > PYBULLET_MAX_JOINTS:",
           ("tests/test_engine_isolation.py::test_pybullet_frames_of_a_body_of_128_joints_are_one_engine_error_127_are_pinocchio_s",)),
    Mutant("engines: an engine's own exception escapes a query", "validation/engines/__init__.py",
           "        except (CBKitError, MemoryError):\n            raise", "        except Exception:\n            raise",
           ("tests/test_engine_isolation.py::test_an_engine_s_own_exception_in_a_query_is_an_engine_error_naming_engine_file_and_query",)),
    Mutant("engines: the worker's log left in the temporary folder", "validation/engines/isolated.py",
           "            theirs.close()\n            os.unlink(path)", "            theirs.close()",
           ("tests/test_engine_isolation.py::test_the_worker_s_log_has_no_name_in_the_temporary_folder_and_still_gives_the_crash_line",)),
    Mutant("engines: a worker outlives its killed caller", "validation/engines/isolated.py",
           "    if parent is not None:\n        _watch_parent(parent)", "    pass",
           ("tests/test_engine_isolation.py::test_a_worker_whose_caller_is_killed_ends_even_in_the_middle_of_a_call",)),
    Mutant("compare: pool workers outlive a killed parent", "validation/compare.py",
           "        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG", "        pass",
           ("tests/test_many_files.py::test_a_killed_parent_leaves_no_pool_worker",)),
    Mutant("compare: --jobs not capped at the cores", "validation/compare.py",
           "return max(1, min(int(jobs), files, usable_cores()))", "return max(1, min(int(jobs), files))",
           ("tests/test_many_files.py::test_the_pool_is_capped_at_files_and_cores_and_absurd_jobs_are_refused",)),
    Mutant("compare: the scheduler probe takes any first bytes", "validation/compare.py",
           'if len(head) < 8 or not 0 < struct.unpack("<Q", head)[0] < 2**20:', "if len(head) < 8:",
           ("tests/test_many_files.py::test_a_dask_scheduler_s_first_bytes_pass_the_probe_and_an_http_reply_does_not",)),
    Mutant("compare: a file name that is not UTF-8 kept raw", "validation/compare.py",
           'return value.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")', "return value",
           ("tests/test_many_files.py::test_a_folder_with_a_name_that_is_not_utf8_gives_every_row_the_name_escaped",)),
    Mutant("compare: cbkit's blocks of states given the rates as accelerations", "validation/compare.py",
           "fn(q[s:s + rows], qd[s:s + rows], qdd[s:s + rows])", "fn(q[s:s + rows], qd[s:s + rows], qd[s:s + rows])",
           ("tests/test_many_files.py::test_cbkit_s_answers_in_blocks_of_states_are_the_answers_at_once",)),
    Mutant("cli: --engines '' runs every engine", "validation/cli.py",
           "refused as \",\" is\n    engines = parse_engines(args.engines) if args.engines is not None else None",
           "refused as \",\" is\n    engines = parse_engines(args.engines) if args.engines else None",
           ("tests/test_many_files.py::test_empty_engines_is_refused_as_a_comma_is",)),
    # -- issue 35: two descriptions --
    Mutant("two descriptions: a parameter difference alone agrees", "validation/two_models.py",
           "if self.beyond or self.differences or any(self.unmatched):", "if self.beyond or any(self.unmatched):",
           ("tests/test_two_models.py::test_changed_limits_differ_though_the_dynamics_agree",)),
    Mutant("two descriptions: masses never compared", "validation/two_models.py",
           "if not _same(x.mass, y.mass, M):", "if False:",
           ("tests/test_two_models.py::test_one_percent_more_mass_on_one_link_is_found_named_and_its_effect_is_pinocchio_s",)),
    Mutant("two descriptions: a reversed axis not said flipped", "validation/two_models.py",
           "flip = float(np.dot(za, zb)) < -1 + 1e-9", "flip = False",
           ("tests/test_two_models.py::test_a_flipped_axis_is_named_flipped",)),
    Mutant("two descriptions: joint frames in the world, not the parent's", "validation/two_models.py",
           "Ta = np.linalg.solve(pa_[1], _frame_at_zero(a, frame))", "Ta = _frame_at_zero(a, frame)",
           ("tests/test_two_models.py::test_a_moved_joint_origin_is_that_joint_s_frame_and_nothing_below_it",)),
    Mutant("two descriptions: B given A's rates as accelerations", "validation/two_models.py",
           "Q[:, qb], Qd[:, vb], Qdd[:, vb] = q[:, qa], qd[:, va], qdd[:, va]",
           "Q[:, qb], Qd[:, vb], Qdd[:, vb] = q[:, qa], qd[:, va], qd[:, va]",
           ("tests/test_two_models.py::test_a_robot_file_against_its_own_urdf_export_is_the_same_robot",)),
    Mutant("two descriptions: a 1 % change taken for a rounding", "validation/two_models.py",
           "ROUNDING = 1e-5", "ROUNDING = 1e-1",
           ("tests/test_two_models.py::test_one_percent_more_mass_on_one_link_is_found_named_and_its_effect_is_pinocchio_s",)),
    Mutant("two descriptions: a dropped fixed body with mass called a fusion", "validation/two_models.py",
           "if any(not d.rounding for d in changed) and (missing_b or missing_a):",
           "if False and (missing_b or missing_a):",
           ("tests/test_two_models.py::test_a_dropped_fixed_body_with_mass_is_named_on_the_body_it_was_fixed_to",)),
    Mutant("two descriptions: a joint on one side only left moving", "validation/two_models.py",
           "qd[:, held_v] = qdd[:, held_v] = 0.0", "pass",
           ("tests/test_two_models.py::test_different_dof_names_the_joints_on_one_side_and_compares_the_rest",)),
    Mutant("two descriptions: a non-finite error's state skipped", "validation/two_models.py",
           "worst = int(np.argmax(np.where(np.isfinite(rel), rel, np.inf)))",
           "worst = int(np.argmax(np.where(np.isfinite(rel), rel, 0.0)))",
           ("tests/test_two_models.py::test_a_non_finite_answer_is_never_agreement",)),
    Mutant("two descriptions: centres of mass compared in the world", "validation/two_models.py",
           "ca, cb = Ra.T @ (x.com - Ta[:3, 3]), Rb.T @ (y.com - Tb[:3, 3])", "ca, cb = x.com, y.com",
           ("tests/test_two_models.py::test_a_moved_joint_origin_is_that_joint_s_frame_and_nothing_below_it",)),
    Mutant("cli: two URDFs taken for two descriptions", "validation/cli.py",
           "return len(args.urdf) == 2 and not all(is_urdf(x) or Path(x).is_dir() for x in args.urdf)",
           "return len(args.urdf) == 2",
           ("tests/test_two_models.py::test_two_urdfs_without_pair_stay_two_models_against_the_engines",)),
    Mutant("cli: a side not read printed as a report", "validation/cli.py",
           "        raise InputError(t.note)", "        pass",
           ("tests/test_two_models.py::test_a_side_that_cannot_be_read_is_not_compared_in_one_line_naming_the_side",)),
    Mutant("two descriptions: a frame placed elsewhere blamed on its joints", "validation/two_models.py",
           "if kids and all(same(ka, D @ kb) for _, _, ka, kb, _ in kids):", "if False:",
           ("tests/test_two_models.py::test_a_link_frame_placed_elsewhere_on_the_same_body_is_that_frame_not_its_joint_axis_or_mass",)),
    # -- issue 35: mjcf and sdf --
    Mutant("mjcf in: MuJoCo's quaternion read x, y, z, w", "converters/mjcf.py",
           "return quaternion_matrix((x, y, z, w))", "return quaternion_matrix((w, x, y, z))",
           ("tests/test_mjcf.py::test_the_compilers_rules_hold_as_in_mujoco",)),
    Mutant("mjcf in: a body's inertial frame (iquat) ignored", "converters/mjcf.py",
           "inertia=R @ np.diag(np.asarray(model.body_inertia[b], dtype=float)) @ R.T",
           "inertia=np.diag(np.asarray(model.body_inertia[b], dtype=float))", ("tests/test_mjcf.py::test_the_compilers_rules_hold_as_in_mujoco",)),
    Mutant("mjcf in: gravity's sign", "converters/mjcf.py", "gravity=float(-g[2])", "gravity=float(g[2])", ("tests/test_mjcf.py::test_the_compilers_rules_hold_as_in_mujoco",)),
    Mutant("mjcf in: a coupling's offset without the refs", "converters/mjcf.py",
           "(joint_names[j2], c[1], y0 + c[0] - c[1] * x0)", "(joint_names[j2], c[1], c[0])",
           ("tests/test_mjcf.py::test_a_joint_coupling_is_a_mimic_joint_and_agrees_with_mujoco_projected",)),
    Mutant("mjcf in: a NaN in the file let through", "converters/mjcf.py",
           "                if not math.isfinite(v):", "                if False:",
           ("tests/test_mjcf.py::test_hostile_files_are_one_clear_line_naming_file_and_element",)),
    Mutant("mjcf in: an include outside the folder read", "converters/mjcf.py",
           "            if not target.is_relative_to(folder):", "            if False:",
           ("tests/test_mjcf.py::test_an_include_is_compiled_and_one_outside_the_folder_refused",)),
    Mutant("bodies: a hinge's ref not undone", "converters/bodies.py",
           "cur = shape_matrix(-bj.ref, 0, 0, 0, 0) @ Ai", "cur = shape_matrix(0.0, 0, 0, 0, 0) @ Ai", ("tests/test_mjcf.py::test_the_compilers_rules_hold_as_in_mujoco",)),
    Mutant("bodies: a hinge's anchor ignored", "converters/bodies.py",
           'at = cur @ _translation(bj.anchor) if bj.kind == "hinge" else cur', "at = cur", ("tests/test_mjcf.py::test_the_compilers_rules_hold_as_in_mujoco",)),
    Mutant("mjcf out: fullinertia's products in the wrong order", "converters/mjcf.py",
           "I[0, 1], I[0, 2], I[1, 2]]", "I[0, 1], I[1, 2], I[0, 2]]",
           ("tests/test_mjcf.py::test_the_thesis_robots_round_trip_through_mjcf",)),
    Mutant("mjcf out: the S joint's -phi coupled as +phi", "converters/mjcf.py",
           "couple.append((names[2], names[1], -1.0, 0.0))", "couple.append((names[2], names[1], 1.0, 0.0))",
           ("tests/test_mjcf.py::test_the_thesis_robots_round_trip_through_mjcf",)),
    Mutant("mjcf out: a massive link merged into its child's body", "converters/mjcf.py",
           "if not ends and len(kids) == 1 and robot.joints[kids[0]].type is not JointType.X:",
           "if len(kids) == 1 and robot.joints[kids[0]].type is not JointType.X:",
           ("tests/test_mjcf.py::test_the_thesis_robots_round_trip_through_mjcf",)),
    Mutant("mjcf out: the payload left out", "converters/mjcf.py", "    if robot.payload:  # a point mass",
           "    if False:  # a point mass", ("tests/test_mjcf.py::test_the_thesis_robots_round_trip_through_mjcf",)),
    Mutant("sdf in: the joint's child frame (X_CM) ignored", "converters/sdf.py",
           "axis=X_CM[:3, :3] @ axis, anchor=X_CM[:3, 3].copy()", "axis=axis, anchor=np.zeros(3)",
           ("tests/test_sdf.py::test_pose_relative_to_frames_and_a_nested_model_as_drake",)),
    Mutant("sdf in: a loop not detected", "converters/sdf.py",
           "        if child in inboard or root(child) == root(parent):", "        if False:",
           ("tests/test_sdf_loops.py::test_joints_closing_a_cycle_are_a_loop_named_after_the_closing_joint",)),
    Mutant("mjcf in: a site's pose taken in the world, not on its body", "converters/bodies.py",
           "frame = Frame(name=site_name, link=carrier, pose=curU @ pose)",
           "frame = Frame(name=site_name, link=carrier, pose=pose)",
           ("tests/test_mjcf.py::test_the_compilers_rules_hold_as_in_mujoco",)),
    # -- issue 32: whole-body kernels --
    Mutant("whole-body kernel: an S joint's phi leaves the links after it where they are", "cbkit/_body_kernels.py",
           "O[i, c] = T[i, c] - O[i, c]", "O[i, c] = 0.0", ("tests/test_whole_body.py",)),
    Mutant("whole-body kernel: an S joint's phi turns its whole subtree", "cbkit/_body_kernels.py",
           "_column(out, k + 1, rows, scale, O, i, y0, y1, y2, v0, v1, v2, False)",
           "_column(out, k + 1, rows, scale, T, i, y0, y1, y2, v0, v1, v2, False)", ("tests/test_whole_body.py",)),
    Mutant("whole-body kernel: the parallel-axis term of the inertia about G with the wrong sign", "cbkit/_body_kernels.py",
           "T[i, 4] = M00 * R00 + M01 * R01 + M02 * R02 + m * (rr - r0 * r0)",
           "T[i, 4] = M00 * R00 + M01 * R01 + M02 * R02 + m * (rr + r0 * r0)", ("tests/test_whole_body.py",)),
    Mutant("whole-body kernel: the payload left out of the composites", "cbkit/_body_kernels.py",
           "    if mp != 0.0:  # the payload", "    if False:  # the payload", ("tests/test_whole_body.py",)),
    Mutant("whole-body kernel: the first joint's subtree without its children", "cbkit/_body_kernels.py",
           "for i in range(n - 1, 0, -1):  # a parent comes before its children",
           "for i in range(n - 1, 1, -1):  # a parent comes before its children", ("tests/test_whole_body.py",)),
    Mutant("whole-body kernel: a free root turns about its axes the wrong way round", "cbkit/_body_kernels.py",
           "v0, v1, v2 = _cross(e0, e1, e2, b0, b1, b2)", "v0, v1, v2 = _cross(b0, b1, b2, e0, e1, e2)",
           ("tests/test_whole_body.py",)),
    Mutant("whole-body kernel: mimic columns not projected by G_v", "cbkit/_body_kernels.py",
           "                A[r, c] = acc", "                A[r, c] = Ax[r, c]", ("tests/test_whole_body.py",)),
    Mutant("whole-body kernel: the last state of each thread's chunk skipped", "cbkit/_body_kernels.py",
           "body_range(c * N // chunks, (c + 1) * N // chunks, ints",
           "body_range(c * N // chunks, (c + 1) * N // chunks - 1, ints", ("tests/test_whole_body.py",)),
    Mutant("lean state (every compiled single state): a non-finite q not sent to the checked path", "cbkit/_kernels.py",
           "        if not np.isfinite(q[k]):\n            return False",
           "        if False:\n            return False", ("tests/test_whole_body.py",)),
    Mutant("lean state (every compiled single state): a free root's quaternion not checked", "cbkit/_kernels.py",
           "    if ints[0] == X_ and abs(q[3] * q[3]", "    if False and abs(q[3] * q[3]", ("tests/test_whole_body.py",)),
    Mutant("whole-body pose pass: an S joint's tip offset with sin and cos swapped", "cbkit/_body_kernels.py",
           "t0, t1, t2 = a * sp, 0.0, a * cp", "t0, t1, t2 = a * cp, 0.0, a * sp", ("tests/test_whole_body.py",)),
    Mutant("whole-body pose pass: a P joint's slide along the parent's x, not z", "cbkit/_body_kernels.py",
           "L[i, RZ0 + 2, c]\n                H[j, r, 3] = H[o, r, 3] + h * z",
           "L[i, RZ0 + 2, c]\n                H[j, r, 3] = H[o, r, 3] + h * a", ("tests/test_whole_body.py",)),
    Mutant("whole-body kernel: mimic tree coordinates without the offset b", "cbkit/_body_kernels.py",
           "            if coupled:  # the tree coordinates x = G q + b (a plain loop, each state's own)\n"
           "                for r in range(nx):\n                    acc = C[r, nq]",
           "            if coupled:  # the tree coordinates x = G q + b (a plain loop, each state's own)\n"
           "                for r in range(nx):\n                    acc = 0.0", ("tests/test_whole_body.py",)),
    Mutant("mass matrix kernel: every state of a mimic batch at the first state's q", "cbkit/_body_kernels.py",
           "acc += C[r, c] * q[start + s, c]", "acc += C[r, c] * q[start, c]",
           ("tests/test_whole_body.py::test_mass_matrix_in_one_call_matches_pinocchio",
            "tests/test_whole_body.py::test_mass_matrix_of_the_benchmark_robots_matches_pinocchio")),
    Mutant("mass matrix kernel: a mimic robot's M_x not projected on the left by G_v", "cbkit/_body_kernels.py",
           "acc += C[a, g + r] * W[a]", "acc += W[a] if a == r else 0.0",
           ("tests/test_whole_body.py::test_mass_matrix_in_one_call_matches_pinocchio",
            "tests/test_whole_body.py::test_mass_matrix_of_the_benchmark_robots_matches_pinocchio")),
    Mutant("mass matrix lean state: a non-finite q taken", "cbkit/rigid_body.py",
           "        if one(ints, links, mp, C, q, M):\n            return M",
           "        if one(ints, links, mp, C, np.nan_to_num(q), M):\n            return M",
           ("tests/test_whole_body.py", "tests/test_rigid_body.py", "tests/test_backends.py")),
    # -- issue 35: urdf importer and zoo --
    Mutant("urdf chain: the frozen links' masses left off the path link they ride on", "converters/urdf_reader.py",
           "        if moved:  # the frozen links' inertials", "        if False:  # the frozen links' inertials",
           ("tests/test_urdf.py::test_a_chain_is_the_tree_pruned_to_its_path_on_twenty_example_robot_data_arms",)),
    Mutant("urdf chain: a frozen link's pose composed in the wrong order", "converters/urdf_reader.py",
           "anchor[k], start = anchor[p], U[p] @ after_motion(tree.joints[p])",
           "anchor[k], start = anchor[p], after_motion(tree.joints[p]) @ U[p]",
           ("tests/test_urdf.py::test_a_chain_is_the_tree_pruned_to_its_path_on_twenty_example_robot_data_arms",)),
    Mutant("urdf chain: the path's links lose their URDF names (link6)", "converters/urdf_reader.py",
           "joints.append(replace(j, parent=None, mimic=mimic))",
           "joints.append(replace(j, parent=None, mimic=mimic, name=None))",
           ("tests/test_urdf.py::test_the_ur10_chain_check_and_diff_name_forearm_link",)),
    Mutant("urdf chain: no fixed link to the tip link's frame", "converters/urdf_reader.py",
           "    if not _is_identity(tail):", "    if False:",
           ("tests/test_urdf.py::test_a_chain_is_the_tree_pruned_to_its_path_on_twenty_example_robot_data_arms",)),
    Mutant("lenient urdf: a declaration in the prolog kept (strict XML refuses version 0.0)", "converters/urdf_reader.py",
           '            piece = b"\\n" * piece.count(b"\\n")', "            piece = piece",
           ("tests/test_urdf.py::test_the_files_urdfdom_reads_load_and_agree_with_pinocchio",)),
    Mutant("lenient urdf: a range no engine enforces kept (lower > upper, +-1e16 rad)", "converters/urdf_reader.py",
           "    lo, hi = UNLIMITED[jtype]\n", "    lo, hi = lo, hi\n",
           ("tests/test_urdf.py::test_the_files_urdfdom_reads_load_and_agree_with_pinocchio",)),
    Mutant("zoo: a model a party refused shown as agreeing", "validation/zoo.py",
           "    if verdict == AGREE:\n", "    if verdict != DISAGREE:\n",
           ("tests/test_zoo.py::test_no_model_a_party_refused_is_counted_as_agreeing",)),
    Mutant("zoo: the unexplained quantities hidden behind the named causes", "validation/zoo.py",
           "for q, v in by_quantity.items()] + named", "for q, v in by_quantity.items()][:0] + named",
           ("tests/test_zoo.py::test_every_unexplained_quantity_is_on_its_row",)),
    Mutant("zoo: the one-pool run files each mode's rows under the other", "validation/zoo.py",
           '["normalised" if isinstance(t, Path) else "as loaded"]', '["as loaded" if isinstance(t, Path) else "normalised"]',
           ("tests/test_zoo.py::test_no_model_a_party_refused_is_counted_as_agreeing",)),
    Mutant("mujoco as loaded: a static root fused into the world is 'no body' again", "validation/engines/mujoco_engine.py",
           "                    bid = 0  # the static root fused", "                    bid = -1  # the static root fused",
           ("tests/test_zoo.py::test_a_static_root_mujoco_fuses_as_loaded_is_a_named_normalisation_not_a_refusal",)),
    Mutant("pybullet: a link frame kept from the previous state", "validation/engines/pybullet_engine.py",
           "        self._frames = {}  # the link frames of the state set", "        pass  # the link frames of the state set",
           ("tests/test_layouts.py",)),
    # -- issue 33: one joint model in the kernels --
    Mutant("joint model _column: a rotation's lever arm reversed (the base-frame ABA's columns)", "cbkit/_kernels.py",
           "    v = _cross((j[0] - p0[0], j[1] - p0[1], j[2] - p0[2]), u)",
           "    v = _cross(u, (j[0] - p0[0], j[1] - p0[1], j[2] - p0[2]))",
           ("tests/test_aba.py", "tests/test_backends.py")),
    Mutant("joint model _project: an S joint's phi force without removing its children's moment", "cbkit/_kernels.py",
           "return _dot((Mi[0] - Mn[0], Mi[1] - Mn[1], Mi[2] - Mn[2]), u)", "return _dot(Mi, u)",
           ("tests/test_backends.py", "tests/test_dynamics.py")),
    Mutant("joint model _local_motion: a P joint's velocity product with the wrong sign", "cbkit/_kernels.py",
           "return w0, w1, w2, v0, v1, v2 + x, 0.0, 0.0, 0.0, w1 * x, -w0 * x, 0.0",
           "return w0, w1, w2, v0, v1, v2 + x, 0.0, 0.0, 0.0, w1 * x, w0 * x, 0.0",
           ("tests/test_backends.py", "tests/test_aba.py")),
    Mutant("joint model _tip_column: an S joint's tip twist y x d reversed", "cbkit/_kernels.py",
           "v = _cross(_get(W, i, YV), _tip_offset(ints, L, W, i))", "v = _cross(_tip_offset(ints, L, W, i), _get(W, i, YV))",
           ("tests/test_aba.py", "tests/test_backends.py")),
    Mutant("joint model _axis: a free joint's first rotation taken as a translation", "cbkit/_kernels.py",
           "return a >= 3, _col(W, i, RB, a % 3)", "return a > 3, _col(W, i, RB, a % 3)",
           ("tests/test_trees.py", "tests/test_backends.py")),
    Mutant("ABA _aba_s_articulate: the yaw body without its children's articulated inertia", "cbkit/_kernels.py",
           "I6[i, r, c] += IT[i, r, c] - U[i, r, 1] * U[i, c, 1] / dphi", "I6[i, r, c] += - U[i, r, 1] * U[i, c, 1] / dphi",
           ("tests/test_aba.py", "tests/test_backends.py")),
    Mutant("kernel _rnea_tau_parallel: last state of each chunk skipped", "cbkit/_kernels.py",
           "_rnea_tau_range(c * N // chunks, (c + 1) * N // chunks,", "_rnea_tau_range(c * N // chunks, (c + 1) * N // chunks - 1,",
           ("tests/test_batches.py", "tests/test_backends.py")),
    # -- issue 34: closed chains --
    Mutant("loops J_c: a loop's linear rows in world axes, not its first frame's", "cbkit/loops.py",
           "        lin = RAt @ dv\n", "        lin = dv\n", ("tests/test_loops.py", "tests/test_loops_pinocchio.py")),
    Mutant("loops Jdot_c qd: the first frame's rotation term dropped from the angular rows", "cbkit/loops.py",
           "aB[..., 3:] - aA[..., 3:] - np.cross(wA, dw))", "aB[..., 3:] - aA[..., 3:])", ("tests/test_loops.py", "tests/test_loops_pinocchio.py")),
    Mutant("loops KKT: the Schur complement's right side with -Jdot_c qd", "cbkit/loops.py",
           "np.einsum(\"...ij,...j->...i\", Jc, Minv_tau) + gamma)", "np.einsum(\"...ij,...j->...i\", Jc, Minv_tau) - gamma)",
           ("tests/test_loops.py", "tests/test_loops_pinocchio.py")),
    Mutant("loops parallel inverse dynamics: the constraint forces' sign", "cbkit/loops.py",
           "rcond=RCOND), tau - need)", "rcond=RCOND), need - tau)", ("tests/test_loops.py", "tests/test_loops_pinocchio.py")),
    Mutant("loops distance: the rod's force along -u in loop_forces", "cbkit/loops.py",
           "w[..., :3] = part * d /", "w[..., :3] = -part * d /", ("tests/test_loops.py", "tests/test_loops_pinocchio.py")),
    Mutant("model Loop: both frames on one link not refused", "cbkit/model.py",
           "if None not in links and links[0] == links[1]:", "if None not in links and links[0] == links[1] == -2:", ("tests/test_loops.py", "tests/test_loops_pinocchio.py")),
    Mutant("robotfile loops: a coupling's offset read in radians, not degrees", "cbkit/robotfile.py",
           "            args[\"offset\"] = _rad(args[\"offset\"])", "            args[\"offset\"] = args[\"offset\"]", ("tests/test_loops.py", "tests/test_loops_pinocchio.py")),
    Mutant("loops_check: a loop frame off the export lost its pose on its link (Delta)", "validation/loops_check.py",
           "m.frames[fid].placement * pin.SE3(pose)]", "m.frames[fid].placement]", ("tests/test_loops.py", "tests/test_loops_pinocchio.py")),
    Mutant("loops_check MuJoCo: a floating root's rates not turned into MuJoCo's layout", "validation/loops_check.py",
           "    return x, back.velocity(v), back.force_to_engine(t), back", "    return x, v, t, back",
           ("tests/test_loops_mujoco.py",)),
    Mutant("loops assemble: the residual's exact derivative replaced by J_c (no [d]x w_A term)", "cbkit/loops.py",
           "            lin = lin + RAt @ _skew(d) @ JA[..., 3:, :]\n", "            lin = lin + 0.0\n", ("tests/test_loops.py",)),
    # -- issue 35: MJCF through the engines --
    Mutant("mjcf engines: MuJoCo's constants not recomputed after the armature is zeroed", "validation/engines/mujoco_engine.py",
           "                mujoco.mj_setConst(m, mujoco.MjData(m))", "                pass", ("tests/test_engines_mjcf.py",)),
    Mutant("mjcf engines: Pinocchio's composite joint mapped in reverse order", "validation/engines/pinocchio_engine.py",
           "                names += list(subs)", "                names += list(subs)[::-1]", ("tests/test_engines_mjcf.py",)),
    Mutant("mjcf engines: a coordinate an engine lacks goes unnoticed", "validation/engines/__init__.py",
           "        if missing:  # a coordinate", "        if False:  # a coordinate", ("tests/test_engines_mjcf.py",)),
    Mutant("mjcf engines: an unnamed body not found by index in MuJoCo", "validation/engines/mujoco_engine.py",
           "                bid = self.model.body_id(link)  # a body", "                bid = -1  # a body", ("tests/test_engines_mjcf.py",)),
    Mutant("mjcf findings: drake_joint_order only for three joints in a body", "validation/compare.py",
           "if len(names) > 1\n", "if len(names) > 2\n", ("tests/test_engines_mjcf.py",)),
    Mutant("mjcf engines: armature left in Pinocchio's model", "validation/engines/pinocchio_engine.py",
           "        if not self.keep and np.any(m.armature):", "        if False:", ("tests/test_engines_mjcf.py",)),
    Mutant("urdf_reader: a re-imported chain's tip links renamed again", "converters/urdf_reader.py",
           "        own = _own_tail(tree, tip,", "        own = [] and _own_tail(tree, tip,", ("tests/test_regression.py",)),
    # -- issue 36: derivatives and the regressor --
    Mutant("derivatives: the sign of an inertia's tangent (T x* I a - I T x a)", "cbkit/derivatives.py",
           "dfb[:, :m] += _cross_f(Tq, Ia[:, None]) - _mv(", "dfb[:, :m] += _cross_f(Tq, Ia[:, None]) + _mv(",
           ("tests/test_derivatives.py",)),
    Mutant("derivatives: a joint's own rate direction with the wrong sign", "cbkit/derivatives.py",
           "dvJ[:, 2 * m - k:] += S", "dvJ[:, 2 * m - k:] -= S", ("tests/test_derivatives.py",)),
    Mutant("derivatives: the S mechanism's -phi taken as +phi", "cbkit/derivatives.py",
           "[(k0 + 1, -1.0)]", "[(k0 + 1, 1.0)]", ("tests/test_derivatives.py",)),
    Mutant("derivatives: the free root's angular axes without their moment p x R e", "cbkit/derivatives.py",
           "S[..., 3:, :3] = cross(p[..., None, :], Rt)", "S[..., 3:, :3] = 0.0", ("tests/test_derivatives.py",)),
    Mutant("forward-dynamics derivatives: dqdd/dq = +M^-1 dtau/dq", "cbkit/derivatives.py",
           "((-Minv @ dq).reshape(shape), (-Minv @ dqd)", "((Minv @ dq).reshape(shape), (-Minv @ dqd)",
           ("tests/test_derivative_kernels.py::test_compiled_equals_numpy_on_the_thesis_robots",)),
    Mutant("regressor: I_xy and I_yy swapped in the parameter order", "cbkit/regressor.py",
           "_ENTRIES = ((0, 0), (0, 1), (1, 1),", "_ENTRIES = ((0, 0), (1, 1), (0, 1),", ("tests/test_regressor.py",)),
    Mutant("regressor: the first moments' gyroscopic force term dropped", "cbkit/regressor.py",
           "cross(aw[:, None], e) + cross(w[:, None], we)", "cross(aw[:, None], e)", ("tests/test_regressor.py",)),
    Mutant("identify: the link that lowers the residual least is named", "cbkit/regressor.py",
           "if best is None or rss < best[1]:", "if best is None or rss > best[1]:", ("tests/test_identify.py",)),
    Mutant("identify: the per-joint weights dropped (ordinary least squares)", "cbkit/regressor.py",
           "        w = 1.0 / sigma\n    A = (Yb", "        w = 1.0 / sigma\n    w = np.ones(nv)\n    A = (Yb", ("tests/test_identify.py",)),
    Mutant("transition: dq'/dq without the exponential's Jacobian D1 on the rate term", "cbkit/derivatives.py",
           "[D0 + h * D1 @ vq, h * D1 @ vv]", "[D0 + h * vq, h * D1 @ vv]", ("tests/test_derivatives.py",)),
    Mutant("dintegrate: the right Jacobian's coupling block Q dropped", "cbkit/derivatives.py",
           "D1[..., :3, 3:6] = q_left(-Rh, -P, PP)", "D1[..., :3, 3:6] = 0.0", ("tests/test_derivatives.py",)),
    Mutant("jacobian_time_derivative: the axis' rotation acting on the moving point dropped", "cbkit/derivatives.py",
           " + cross(s[..., 3:], p_dot[:, None]),", ",", ("tests/test_derivatives.py",)),
    Mutant("loop singularities: the type II measure from the whole closure Jacobian, not its passive columns",
           "cbkit/loops.py", "sp = np.linalg.svd(Jc[:, passive], compute_uv=False)", "sp = np.linalg.svd(Jc, compute_uv=False)",
           ("tests/test_loops.py::test_four_bar_direct_kinematic_singularity_measure_is_the_transmission_angles_sine",)),
    # -- issue 34: export of loops, Drake --
    Mutant("urdf export: a ball constraint's p_BQ written as p_AP", "converters/urdf.py",
           'ball_constraint_p_BQ", value=" ".join(f"{v:.17g}" for v in pb)', 'ball_constraint_p_BQ", value=" ".join(f"{v:.17g}" for v in pa)',
           ("tests/test_loops_export.py", "tests/test_loops_drake.py")),
    Mutant("urdf export: a loop it cannot hold left out without a warning", "converters/urdf.py",
           "    if left:\n        warnings.warn(", "    if False:\n        warnings.warn(", ("tests/test_loops_export.py",)),
    Mutant("mjcf export: a weld loop written as a connect", "converters/mjcf.py",
           '("weld" if loop.type == "weld" else "connect"', '("connect"', ("tests/test_loops_export.py",)),
    Mutant("mjcf export: a coupling's polycoef with ratio and offset swapped", "converters/mjcf.py",
           '"polycoef": f"{_g(loop.offset)} {_g(loop.ratio)} 0 0 0"', '"polycoef": f"{_g(loop.ratio)} {_g(loop.offset)} 0 0 0"',
           ("tests/test_loops_export.py",)),
    Mutant("loops_check Drake: the step's velocity change over 2 dt", "validation/loops_check.py",
           "a = ((plant.GetVelocities(ctx) - V) / self.dt)", "a = ((plant.GetVelocities(ctx) - V) / (2 * self.dt))",
           ("tests/test_loops_drake.py",)),
    Mutant("Drake coupler: the follower and leader swapped (q_a = ratio q_b + offset)", "validation/loops_check.py",
           "plant.AddCouplerConstraint(b, a, float(loop.ratio), float(loop.offset))",
           "plant.AddCouplerConstraint(a, b, float(loop.ratio), float(loop.offset))",
           ("tests/test_loops_drake.py::test_drakes_weld_and_coupler_constraints_hold_within_their_softness",)),
    # -- issue 34: the commands on a mechanism --
    Mutant("draw: a loop's dashed line from its first frame to itself", "cbkit/drawing.py",
           "np.stack([frame_pose(robot, q, f)[:3, 3] for f in loop.frames])",
           "np.stack([frame_pose(robot, q, f)[:3, 3] for f in loop.frames[:1] * 2])", ("tests/test_drawing.py",)),
    Mutant("cli: a state that does not close the loops said to be the closed mechanism's", "cbkit/cli/common.py",
           "closed = all(v <= CLOSED for v in worst.values())", "closed = True", ("tests/test_cli_loops.py",)),
    Mutant("cli: dynamics at a closed state said to be the mechanism's", "cbkit/cli/common.py",
           "    elif tree:\n", "    elif False:\n", ("tests/test_cli_loops.py",)),
    Mutant("validate/compare: a mechanism's spanning tree checked without a word", "validation/cli.py",
           "        spanning_tree_note(robot, what, *([then] if then else []))\n", "        pass\n", ("tests/test_cli_loops.py",)),
    Mutant("cli dynamics: the tree's tau printed as the closed mechanism's actuated forces", "cbkit/cli/analysis.py",
           'mechanism = {"tau": tau_m,', 'mechanism = {"tau": d.tau,', ("tests/test_cli_loops.py",)),
    # -- issue 33: the universal joint (U) --
    Mutant("joint model _axis: a U joint's alpha about the body y axis, not x", "cbkit/_kernels.py",
           "            return True, _col(W, i, RB, 0)", "            return True, _col(W, i, RB, 1)",
           ("tests/test_universal_joint.py",)),
    Mutant("joint model _project: a U joint's alpha force from the moment about J_i, not the cross", "cbkit/_kernels.py",
           "            m = _axpy(-1.0, _cross((c[0] - j[0], c[1] - j[1], c[2] - j[2]), Fi), Mi)", "            m = Mi",
           ("tests/test_universal_joint.py",)),
    Mutant("kernel _aba_range: a U joint's theta' x alpha' velocity product left out (base-frame ABA)", "cbkit/_kernels.py",
           "                if typ == U_:  # alpha's axis turns with theta", "                if False:  # alpha's axis turns with theta",
           ("tests/test_universal_joint.py",)),
    Mutant("kernel _chain: a U joint's cross at J_i (h left out of the body origin)", "cbkit/_kernels.py",
           "dz = (L[i, SCALARS, 2] * z[0], L[i, SCALARS, 2] * z[1], L[i, SCALARS, 2] * z[2])  # h z",
           "dz = zero  # h z",
           ("tests/test_universal_joint.py",)),
    Mutant("kernel _poses_range: a U joint's alpha turns the poses the wrong way", "cbkit/_kernels.py",
           "H[s, j, r, 1] = c2 * y1 + s2 * z", "H[s, j, r, 1] = c2 * y1 - s2 * z",
           ("tests/test_universal_joint.py",)),
    Mutant("kernel _mass_matrix: the CRBA's lever arm without a U joint's h", "cbkit/_kernels.py",
           "e = _axpy(L[i, SCALARS, 2], _col(W, p + 1, RF, 2), e)", "e = _axpy(0.0, _col(W, p + 1, RF, 2), e)",
           ("tests/test_universal_joint.py",)),
    Mutant("frame kernel: a U joint's alpha column with its lever arm from J_i, not the cross", "cbkit/_ik_kernels.py",
           "v = _cross(e, (p[0] - W[a, PB, 0], p[1] - W[a, PB, 1], p[2] - W[a, PB, 2]))", "v = _cross(e, d)",
           ("tests/test_universal_joint.py",)),
    Mutant("numpy path: a U joint's alpha force from the moment about J_i, not the cross", "cbkit/dynamics.py",
           "            about = moments[..., i, :] - np.cross(d, forces[..., i, :])", "            about = moments[..., i, :]",
           ("tests/test_universal_joint.py",)),
    Mutant("notation: the derivative matrix of Rx with the wrong sign", "cbkit/notation.py",
           "_QX = np.array([[0.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 0]])",
           "_QX = np.array([[0.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 0]])",
           ("tests/test_universal_joint.py",)),
    Mutant("chain: a U joint's h not packed", "cbkit/chain.py",
           '"u_height": [j.h if j.type is JointType.U else 0.0 for j in robot.joints]',
           '"u_height": [0.0 for j in robot.joints]',
           ("tests/test_universal_joint.py",)),
    Mutant("whole-body kernels: a U joint's alpha column about an axis through J_a (h left out)", "cbkit/_body_kernels.py",
           "_cross(e0, e1, e2, b0 - h * z0, b1 - h * z1, b2 - h * z2)", "_cross(e0, e1, e2, b0, b1, b2)",
           ("tests/test_universal_joint.py::test_universal_joint_whole_body_compiled_equals_numpy",)),
    Mutant("whole-body kernels: a U joint's alpha column turned by theta's velocity index, not its coordinate",
           "cbkit/_body_kernels.py", "sg, c = _trig(x[ints[n + i]])  # theta", "sg, c = _trig(x[ints[3 * n + i]])  # theta",
           ("tests/test_universal_joint.py::test_universal_joint_whole_body_compiled_equals_numpy",)),
    Mutant("URDF export: a U joint's theta axis at J_i, not at (0, 0, h)", "converters/urdf.py",
           "origin @ shape_matrix(0.0, joint.h, 0.0, 0.0, 0.0), z, limit=_limit(*lim[0])))",
           "origin, z, limit=_limit(*lim[0])))",
           ("tests/test_universal_joint.py",)),
    # -- issue 34: the app on a mechanism --
    Mutant("loops.follow (the app's moves): each step assembled from the home pose, not warm-started (the mode lost)",
           "cbkit/loops.py", "            x = assemble(robot, start + delta * (s / steps), x)",
           "            x = assemble(robot, start + delta * (s / steps))",
           ("tests/test_loops.py::test_follow_keeps_the_assembly_mode_and_assembly_modes_finds_both_of_freudensteins",
            "tests/test_app_loops.py")),
    Mutant("loops.follow (the app's moves): one jump, not followed in steps", "cbkit/loops.py",
           "    steps = int(min(FOLLOW_STEPS, max(1,", "    steps = int(min(1, max(1,",
           ("tests/test_loops.py::test_follow_keeps_the_assembly_mode_and_assembly_modes_finds_both_of_freudensteins",
            "tests/test_app_loops.py")),
    Mutant("app: a pose out of reach shown as the tree pose (the last good pose not kept)", "cbkit/app/model.py",
           "        except AssemblyError as exc:\n            last = self.file_units(self.q)[k]",
           "        except AssemblyError as exc:\n            self.q[k] = target[held.index(k)]\n            last = self.file_units(self.q)[k]",
           ("tests/test_app_loops.py",)),
    Mutant("app: a mechanism's passive rates not completed by the velocity closure", "cbkit/app/model.py",
           "        self.qd = velocity_closure(r, self.q, np.asarray(qd_held, dtype=float))",
           "        self.qd = np.ones(r.nv); self.qd[_held_rates(r)] = qd_held",
           ("tests/test_app_loops.py",)),
    Mutant("app: a table edit whose mechanism cannot assemble at home taken", "cbkit/app/model.py",
           "        if problems:  # a mechanism whose home pose does not assemble", "        if False:  # a mechanism whose home pose does not assemble",
           ("tests/test_app_loops.py",)),
    Mutant("app: a parallel robot's readouts follow the loop anchors, not its platform", "cbkit/app/model.py",
           "    if ranked and ranked[0][1] >= 2 and", "    if False and", ("tests/test_app_loops.py",)),
    Mutant("app: a refused mechanism move leaves the slider at the value refused, not at the pose kept",
           "cbkit/app/ui.py", "if self.model.problem and k in self.model.slider_variables():", "if False:",
           ("tests/test_app_loops_browser.py::test_a_pose_out_of_reach_is_said_in_the_page",)),
    # -- issue 36: RK4 transition, frame and closed-chain derivatives, the physical estimate --
    Mutant("derivatives: an RK4 stage's tangent without its c_i (the step itself right)", "cbkit/derivatives.py",
           "dqi = D0 @ P0 + h * c * D1 @ dvs[-1]", "dqi = D0 @ P0 + h * D1 @ dvs[-1]",
           ("tests/test_derivatives.py::test_rk4_transition_and_its_jacobians_match_mujocos_rk4",)),
    Mutant("derivatives: a frame's LWA dv/dq without the origin's own motion w x dp", "cbkit/derivatives.py",
           "                lin = lin + cross(x[:, None, 3:], dp)", "                lin = lin",
           ("tests/test_derivatives.py::test_frame_velocity_and_acceleration_derivatives_match_pinocchio",)),
    Mutant("derivatives: a frame's LOCAL derivative without the frame's turn", "cbkit/derivatives.py",
           "                        d = d - cross(w_dir, yh[:, None])", "                        d = d",
           ("tests/test_derivatives.py::test_frame_velocity_and_acceleration_derivatives_match_pinocchio",)),
    Mutant("derivatives: a loop force's turn with frame A taken with the wrong sign", "cbkit/derivatives.py",
           "        dh += np.einsum(\"nri,njr->nij\", dJc[:, half], dF)", "        dh -= np.einsum(\"nri,njr->nij\", dJc[:, half], dF)",
           ("tests/test_derivatives.py::test_closed_forward_dynamics_derivatives_against_central_differences",)),
    Mutant("regressor: the pseudo-inertia's Sigma from tr(I), not tr(I)/2 (the triangle inequality lost)",
           "cbkit/regressor.py", "J[:3, :3] = 0.5 * np.trace(Io) * np.eye(3) - Io", "J[:3, :3] = np.trace(Io) * np.eye(3) - Io",
           ("tests/test_identify.py::test_log_cholesky_is_a_rigid_body_and_round_trips",)),
    Mutant("regressor: an unrealizable least squares reported physical", "cbkit/regressor.py",
           "increase <= REALIZABLE_CHI2,", "increase <= 1e6 * REALIZABLE_CHI2 * 1e6,",
           ("tests/test_identify.py::test_ill_posed_log_the_least_squares_is_not_physical_the_constrained_estimate_is",)),
    # -- issue 35: the zoo's speed, SDF rows, two models named otherwise --
    Mutant("compare --jobs: the pool's workers left their BLAS threads (the one-thread limit not asked)",
           "validation/compare.py", "        with one_thread_per_worker(workers):  # the workers fork",
           "        with one_thread_per_worker(1):  # the workers fork",
           ("tests/test_many_files.py::test_a_pool_of_workers_computes_on_one_thread_each",)),
    Mutant("many-file runs (compare --jobs, the zoo): a worker's loaded OpenBLAS left at two threads",
           "validation/compare.py",
           "                put(1)\n", "                put(2)\n",
           ("tests/test_zoo.py::test_each_worker_computes_on_one_thread_and_the_settings_come_back",)),
    Mutant("zoo: an SDF's free root compared without Drake's layout map on M", "validation/zoo.py",
           "out[\"M\"][s] = Tf.T @ M_e @ Tf", "out[\"M\"][s] = M_e",
           ("tests/test_zoo.py::test_the_sdf_rows_are_read_or_refused_with_a_reason_and_compared_with_drake",)),
    Mutant("two_models: a file's body of two slides left split at the other joint", "validation/two_models.py",
           "            if len(kids) != 1:\n                continue\n            child = bodies[kids[0]]",
           "            if len(kids) != 0:\n                continue\n            child = bodies[kids[0]]",
           ("tests/test_two_models.py::test_pybullet_datas_pusher_and_gymnasiums_are_one_robot_matched_by_structure",)),
    # -- issue 35: MJCF and SDF loop closures in --
    Mutant("mjcf: a weld's anchors read on the wrong bodies (eq_data[0:3] on body1)", "converters/mjcf.py",
           "ends = [(i1, _pose(data[3:6], quat)), (i2, _pose(data[0:3], (1, 0, 0, 0)))]",
           "ends = [(i1, _pose(data[0:3], quat)), (i2, _pose(data[3:6], (1, 0, 0, 0)))]",
           ("tests/test_mjcf_loops.py::test_each_closure_is_zero_exactly_where_mujocos_residual_is",)),
    Mutant("mjcf: an inactive connect or weld dropped without a note", "converters/mjcf.py",
           "                notes.append(f\"<equality><{kind}> {eq_name!r} is inactive",
           "                (lambda _: None)(f\"<equality><{kind}> {eq_name!r} is inactive",
           ("tests/test_mjcf_loops.py::test_torquescale_zero_weld_is_a_point_and_an_inactive_equality_is_a_note",)),
    Mutant("sdf: a revolute closing joint's hinge about the frames' z, not its axis", "converters/sdf.py",
           "Z[:3, :3] = frame_with_z(np.asarray(j.revolute_axis(), dtype=float))",
           "Z[:3, :3] = frame_with_z(np.array([0.0, 0.0, 1.0]))",
           ("tests/test_sdf_loops.py::test_the_closing_joint_becomes_its_closure_named_after_it",)),
    Mutant("sdf: the spanning tree takes joints in file order (a ball joint before a revolute one)", "converters/sdf.py",
           "key=lambda k: (joints[k].type_name() not in TREE_TYPES, k))", "key=lambda k: (False, k))",
           ("tests/test_sdf_loops.py::test_cassie_reads_as_its_spanning_tree_plus_a_point_loop_per_rod_ball_joint",)),
    # -- issue 34: closed chains in validate, compare, diff, baseline --
    Mutant("loops_check: a soft closure check judged by 1 instead of its softness bound", "validation/loops_check.py",
           "ok = within(error, bound) if basis != \"closure_soft\" else within(error / bound if bound > 0 else np.inf,",
           "ok = within(error, bound) if basis != \"closure_soft\" else within(error if bound > 0 else np.inf,",
           ("tests/test_loops_report.py::test_a_soft_check_passes_only_within_its_bound",)),
    Mutant("run: validate's exit code leaves out the closed chains", "validation/run.py",
           "return 0 if passed and all(r.passed for r in closures) else 1", "return 0 if passed else 1",
           ("tests/test_loops_report.py::test_validate_exits_1_when_a_closure_check_fails",)),
    Mutant("compare: a mechanism an engine refuses reported agree", "validation/compare.py",
           "if not run or any(r.status == \"not compared\" for r in run):", "if not run:",
           ("tests/test_cli_loops.py::test_compare_of_a_mechanism_an_engine_refuses_is_not_compared_exit_2",)),
    Mutant("diff: a changed loop closure not counted as a change", "validation/diff.py",
           "    changed += len(loop_lines)\n", "    changed += 0\n",
           ("tests/test_cli_loops.py::test_diff_names_a_changed_loop_and_the_actuated_set",)),
    Mutant("regression: a mechanism's constrained qdd recomputed but never compared", "validation/regression.py",
           "                if not rel.max() <= tol:\n                    s = int(np.nanargmax(np.where(np.isfinite(rel), rel, np.inf)))\n                    k = int(",
           "                if False:\n                    s = int(np.nanargmax(np.where(np.isfinite(rel), rel, np.inf)))\n                    k = int(",
           ("tests/test_cli_loops.py::test_a_mechanisms_baseline_records_and_checks_its_closed_dynamics",)),
    # -- issue 36: compiled derivatives of the dynamics --
    Mutant("numpy spatial tree: a U joint's alpha turns about the body y, not x", "cbkit/derivatives.py",
           "else R[..., :, 0] if kind == _RX else", "else R[..., :, 1] if kind == _RX else",
           ("tests/test_derivative_kernels.py::test_the_numpy_reference_takes_a_universal_joint",)),
    Mutant("derivative kernels: an S joint's tip velocity product without phi's own term", "cbkit/_deriv_kernels.py",
           "return ib, _ax(x0 * x1, _crm(B0, T1), _ax(x1 * x1, _crm(B1, T1), _Z6))",
           "return ib, _ax(x0 * x1, _crm(B0, T1), _Z6)",
           ("tests/test_derivative_kernels.py::test_compiled_equals_numpy_on_the_thesis_robots",)),
    Mutant("derivative kernels: an S joint's tip twist does not turn with its own variables", "cbkit/_deriv_kernels.py",
           "(a < b or (tip and typ == S_ and b == 1))", "(a < b)",
           ("tests/test_derivative_kernels.py::test_compiled_equals_numpy_on_the_thesis_robots",)),
    Mutant("derivative kernels: a free joint's columns do not ride on its body", "cbkit/_deriv_kernels.py",
           "if typ == X_ or ((typ == U_", "if ((typ == U_",
           ("tests/test_derivative_kernels.py::test_compiled_equals_numpy_on_random_trees_with_mimic_joints",)),
    Mutant("derivative kernels: the mimic projection G_v^T D G_v with G_v's column for its row", "cbkit/_deriv_kernels.py",
           "acc += C[a, gv + r] * tmp[a, c]", "acc += C[a, gv + c] * tmp[a, c]",
           ("tests/test_derivative_kernels.py::test_compiled_equals_numpy_on_random_trees_with_mimic_joints",)),
    Mutant("derivative kernels: the lean single state takes any q (the one lean rule not asked)", "cbkit/_deriv_kernels.py",
           "or not _lean_q(ints, q, nq):", "or False:",
           ("tests/test_derivative_kernels.py::test_a_quaternion_off_the_unit_sphere_is_refused_by_one_state_and_the_batch",)),
]


def scratch_copy() -> Path:
    """The working tree in the installed layout, numba cache included, in a temp dir."""
    tmp = Path(tempfile.mkdtemp(prefix="cbkit-mutants-"))
    ignore = shutil.ignore_patterns(".venv", ".git", "*.pyc", ".pytest_cache", ".hypothesis")
    for src, dst in LAYOUT.items():
        shutil.copytree(ROOT / src, tmp / dst, ignore=shutil.ignore_patterns("*.pyc", ".pytest_cache"),
                        dirs_exist_ok=True)
    for name in ("tests", "docs", "benchmarks"):
        if (ROOT / name).exists():
            shutil.copytree(ROOT / name, tmp / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, tmp / name)
    return tmp


def installed_path(path: str) -> str:
    top, _, rest = path.partition("/")
    return f"{LAYOUT[top]}/{rest}"


def apply(text: str, m: Mutant) -> str:
    count = text.count(m.old)
    if count != 1:
        raise SystemExit(f"mutant {m.name!r}: {m.path} has the text {count} times (needs exactly 1): {m.old!r}")
    return text.replace(m.old, m.new)


def run(tmp: Path, m: Mutant, log_dir: Path | None = None) -> tuple[bool, float, str]:
    """Apply ``m`` in the copy, run its tests, restore: (caught, seconds, first failing test)."""
    target = tmp / installed_path(m.path)
    cache = target.parent / "__pycache__"
    saved = None
    if m.path.endswith("_kernels.py"):  # keep the numba cache of the unmutated kernels
        saved = tmp / "_numba_cache"
        shutil.rmtree(saved, ignore_errors=True)
        shutil.copytree(cache, saved)
    target.write_text(apply(target.read_text(), m))
    env = dict(os.environ, PYTHONPATH=str(tmp), PYTHONDONTWRITEBYTECODE="1")
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-m", "not slow", "-p", "no:cacheprovider",
                            "--no-header", *m.tests], cwd=tmp, env=env, capture_output=True, text=True)
    finally:
        shutil.copy2(ROOT / m.path, target)  # restores the text and the time stamp
        if saved is not None:
            shutil.rmtree(cache)
            shutil.copytree(saved, cache)
    dt = time.perf_counter() - t0
    out = p.stdout + p.stderr
    if log_dir is not None:
        (log_dir / (re.sub(r"[^A-Za-z0-9]+", "_", m.name).strip("_") + ".txt")).write_text(out)
    # the short summary's line: "FAILED tests/x.py::test - AssertionError: ..."
    line = next((line for line in out.splitlines() if line.startswith(("FAILED ", "ERROR "))), "")
    kind, _, line = line.partition(" ")
    first, _, why = line.partition(" - ")
    if kind == "ERROR":  # a fixture or collection failed, not a test's assertion
        why = "error: " + (why or "in setup or collection")
    if why:
        first += f" ({why.split(':')[0][:40]})"
    if p.returncode not in (0, 1):
        first = first or f"pytest exit {p.returncode}: " + (out.strip().splitlines() or [""])[-1][:80]
    return p.returncode != 0, dt, first


def check_copy(tmp: Path) -> None:
    """The copy, not the editable install, is what the tests import."""
    code = "import cbkit, cbkit.converters.urdf as u, cbkit.validation.engines as e; print(cbkit.__file__, u.__file__, e.__file__)"
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp, env=dict(os.environ, PYTHONPATH=str(tmp)),
                         capture_output=True, text=True, check=True).stdout
    if out.count(str(tmp)) != 3:
        raise SystemExit(f"the scratch copy is not what Python imports: {out}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-k", action="append", default=[], help="only mutants whose name contains this (repeatable)")
    ap.add_argument("--list", action="store_true", help="list the mutants and their tests")
    ap.add_argument("--check", action="store_true", help="only check that every edit applies")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copy")
    ap.add_argument("--logs", type=Path, metavar="DIR", help="write each mutant's pytest output to DIR")
    ap.add_argument("--tests", nargs="+", metavar="PATH", help="run these tests for every mutant instead of its own")
    args = ap.parse_args(argv)
    mutants = [m for m in MUTANTS if not args.k or any(k.lower() in m.name.lower() for k in args.k)]
    if args.list:
        for m in mutants:
            print(f"{m.name}\n    {m.path}: {m.old!r} -> {m.new!r}\n    tests: {' '.join(m.tests)}")
        return 0
    for m in mutants:
        apply((ROOT / m.path).read_text(), m)
    if args.check:
        print(f"{len(mutants)} mutants apply")
        return 0
    tmp = scratch_copy()
    rows = []
    try:
        check_copy(tmp)
        if args.logs:
            args.logs.mkdir(parents=True, exist_ok=True)
        for m in mutants:
            if args.tests:
                m = Mutant(m.name, m.path, m.old, m.new, tuple(args.tests))
            caught, dt, first = run(tmp, m, args.logs)
            rows.append((m.name, "caught" if caught else "SURVIVED", dt, first))
            print(f"{rows[-1][1]:8s} {dt:6.1f} s  {m.name}  {first}", flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    w = max(len(r[0]) for r in rows)
    print(f"\n| {'mutant':{w}s} | result   |  time  | first failing test |")
    print(f"|{'-' * (w + 2)}|----------|--------|--------------------|")
    for name, result, dt, first in rows:
        print(f"| {name:{w}s} | {result:8s} | {dt:5.1f} s | {first} |")
    survived = sum(r[1] != "caught" for r in rows)
    print(f"\n{len(rows) - survived} of {len(rows)} caught" + (f", {survived} survived" if survived else ""))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
