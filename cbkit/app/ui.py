"""The browser interface of ``cbkit app``, on viser (3-D scene and controls served to
the browser): it shows what :class:`cbkit.app.model.AppModel` computes and passes the
user's input to it; it computes nothing itself.

Screens (tabs of the control panel, beside the 3-D view): Robot (input data: load,
upload, the C-B table), Motion (a slider per variable, rates and accelerations, live
readouts and bars), Kinematics (the moving joint's trajectory, 2-D projections, the
thesis' kinematic-space curves), Dynamics (the sweep's force and moment plots),
Validate (the engines beside cbkit, with a badge), Output (save, export, figures and
tables). See ``docs/app.md``.
"""

from __future__ import annotations

import html
import json
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np

from cbkit.errors import CBKitError
from cbkit.robotfile import bundled_mechanisms, bundled_robots

from .model import EVERY_LEAF, TOP_KEYS, AppModel, ReplaceRefused, shown_name

__all__ = ["App", "serve"]

_UNITS = {"theta": "deg", "h": "m", "r": "m", "a": "m", "phi": "deg", "alpha": "deg", "beta": "deg",
          "limits": "deg, or m for P", "phi_limits": "deg", "mass": "kg", "mu": "0..1", "com": "m, body frame",
          "inertia": "kg m^2: Ixx Iyy Izz Ixy Iyz Ixz", "gravity": "m/s^2", "payload": "kg", "name": "",
          "link": "its link's name", "parent": "link name or number, 0 the base",
          "mimic": "leader joint, multiplier, offset"}
#: the bundled-robot list's entry while a file (robot file, URDF, upload) is loaded
_FROM_FILE = "(a file is loaded)"
#: the panels of the thesis' force and moment figures (a-d), and tau
_PANELS = {"force x (a)": ("forces", 0), "force y (b)": ("forces", 1), "force z (c)": ("forces", 2),
           "force resultant (d)": ("forces", None), "moment x (a)": ("moments", 0), "moment y (b)": ("moments", 1),
           "moment z (c)": ("moments", 2), "moment resultant (d)": ("moments", None), "tau": ("tau", None)}
_JOINT_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                 "#bcbd22", "#17becf"]


def _name(text) -> str:
    """A name from a file (robot, joint, link, frame, file name) for the page: control
    characters escaped (:func:`cbkit.app.model.shown_name`), then HTML."""
    return html.escape(shown_name(text))


#: the cookie that carries the access token after the first request (one a port: two
#: apps on one machine do not overwrite each other's)
TOKEN_COOKIE = "cbkit_app_token_{port}"
_SERVE_PATCH = threading.Lock()


def _token_of(request, port: int) -> tuple[str | None, bool]:
    """The token a request carries, and whether it came in the URL (then the page gets
    it as a cookie for the requests that follow: its scripts, its websocket)."""
    from http.cookies import SimpleCookie
    from urllib.parse import parse_qs, urlsplit

    query = parse_qs(urlsplit(request.path).query).get("token")
    if query:
        return query[0], True
    jar = SimpleCookie()
    try:
        jar.load(request.headers.get("Cookie", ""))
    except Exception:  # noqa: BLE001 - a malformed cookie header: no token
        return None, False
    morsel = jar.get(TOKEN_COOKIE.format(port=port))
    return (morsel.value if morsel is not None else None), False


def _guarded_viser(token: str, **kwargs):
    """A ``viser.ViserServer`` whose every request (the page, its files, the websocket)
    must carry ``token``, in the URL (``?token=``) or in the cookie the first such request
    sets, as Jupyter does; any other is answered 403 before viser sees it. viser has no
    hook for it: its websockets server is given a ``process_request`` that checks the
    token first, while the server starts (the patched name is restored at once)."""
    import hmac
    import http

    import viser
    import websockets.asyncio.server as wss

    original = wss.serve
    bound: dict = {}

    def serve(*args, process_request=None, **kw):
        inner = process_request

        def check(connection, request):
            port = connection.local_address[1]
            given, in_url = _token_of(request, port)
            if given is None or not hmac.compare_digest(given.encode("utf-8", "replace"), token.encode()):
                return connection.respond(http.HTTPStatus.FORBIDDEN,
                                          "cbkit app: this page needs its token: open the URL `cbkit app` printed\n")
            response = inner(connection, request) if inner is not None else None
            if in_url and response is not None:
                response.headers["Set-Cookie"] = (f"{TOKEN_COOKIE.format(port=port)}={token}; Path=/; HttpOnly; "
                                                  "SameSite=Strict")
            return response

        bound["serve"] = True
        return original(*args, process_request=check, **kw)

    import contextlib
    import io

    with _SERVE_PATCH, contextlib.redirect_stdout(io.StringIO()):  # viser's own box shows URLs without the token
        wss.serve = serve
        try:
            server = viser.ViserServer(**kwargs)
        finally:
            wss.serve = original
    if not bound:  # a viser that no longer serves through websockets.asyncio.server.serve: refuse to run open
        server.stop()
        raise RuntimeError("viser's server could not be guarded by a token (its websockets server changed)")
    return server


def _fmt(v) -> str:
    return f"{v:.6g}"


def _vec(x) -> str:
    return "(" + ", ".join(f"{v:.6g}" for v in x) + ")"


def _rgb(color, segments: np.ndarray) -> np.ndarray:
    """One colour for every segment end, shape (N, 2, 3), uint8."""
    return np.broadcast_to(np.array(color, dtype=np.uint8), segments.shape).copy()


def _same(a, b) -> bool:
    """Whether a scene node's prop would be sent unchanged."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and bool(np.array_equal(a, b))
    return a == b


def _reported(method):
    """A callback that never fails silently nor stops the app: an unexpected error (a bug,
    not bad input, which the model reports as messages) is shown in the page, one line."""
    import functools

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - the server must go on serving
            text = f"internal error in {method.__name__}: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
            try:
                self.status.content = f"<span style='color:#c00'>{html.escape(text)} (please report it)</span>"
            except Exception:  # noqa: BLE001
                pass
            print(f"cbkit app: {text}", file=sys.stderr)

    return guarded


class App:
    """The viser server and its controls over one :class:`AppModel`.

    Parameters
    ----------
    model : AppModel
    host, port : str, int
        Where to serve (loopback unless the user asks for another host).
    """

    def __init__(self, model: AppModel, host: str = "127.0.0.1", port: int = 8080, token: str | None = None):
        from . import new_token

        self.model = model
        self.lock = threading.RLock()
        self._snapping = False  # a slider set back by the server (its callback is not a move)
        #: the access token every request carries (:func:`_guarded_viser`); in :attr:`url`
        self.token = token or new_token()
        self.server = _guarded_viser(self.token, host=host, port=port, label="cbkit app", verbose=False)
        # no share URL (viser's relay would publish the app beyond this machine): the
        # button is hidden below, and a request a client sends anyway does nothing
        self.server.request_share_url = lambda *args, **kwargs: None
        self.server.scene.set_up_direction("+z")
        self.server.gui.configure_theme(control_width="large", show_share_button=False, show_logo=False,
                                        brand_color=(40, 90, 160))
        self.updates = 0  # readout updates sent (the browser test counts them)
        self._meshes: dict = {}  # mesh file -> trimesh.Trimesh, or why it cannot be read
        self._form: list = []
        self._motion: list = []
        self._nodes: dict = {}
        self._sent: dict = {}  # per node, the props last sent (only changes are sent again)
        self._validation_wanted = threading.Event()
        self._validation_thread: threading.Thread | None = None
        self.server.scene.configure_default_lights(cast_shadow=False)
        self.server.scene.configure_environment_map(None)
        self._build()
        self.float_in.value = self._freed()  # `cbkit app ROBOT --floating`: the box says so
        self._robot_changed()

    def _freed(self) -> bool:
        """Whether the robot loaded is a URDF with its base freed (the checkbox's meaning; a
        robot file whose base floats, as the Cassie-like knee's, leaves it unticked)."""
        return bool(self.model.robot.floating and self.model.urdf is not None)

    @staticmethod
    def _bundled_names() -> list[str]:
        """The bundled list: the thesis' robots, then the closed-chain mechanisms."""
        return list(bundled_robots()) + list(bundled_mechanisms())

    @property
    def url(self) -> str:
        """The page's address with its token (a wildcard host as this machine's loopback)."""
        host = self.server.get_host()
        host = {"0.0.0.0": "127.0.0.1", "": "127.0.0.1", "::": "::1"}.get(host, host)
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.server.get_port()}/?token={self.token}"

    def stop(self) -> None:
        self._stopped = True  # the engines' thread, still loading, then shows nothing
        self.server.stop()

    # ---------------------------------------------------------------- layout
    def _build(self) -> None:
        gui = self.server.gui
        self.title = gui.add_markdown("")
        self.status = gui.add_html("")
        tabs = gui.add_tab_group()
        self._tabs_of: dict = {}  # a folder rebuilt whole (see _fresh_folder): its tab
        robot_tab = tabs.add_tab("Robot", icon=None)
        with robot_tab:
            names = self._bundled_names()
            self.bundled = gui.add_dropdown("Bundled robot", [_FROM_FILE] + names, initial_value=_FROM_FILE)
            gui.add_button("Load bundled robot").on_click(lambda _: self._load_bundled())
            self.path_in = gui.add_text("Robot file or URDF", "")
            self.tip_in = gui.add_text("URDF tip link (to cut one chain; empty: the whole tree)", "")
            self.float_in = gui.add_checkbox("Free the URDF's base (floating)", False)
            gui.add_button("Load file").on_click(lambda _: self._load(self.path_in.value))
            self.upload = gui.add_upload_button("Upload robot file or URDF", mime_type="*/*")
            self.upload.on_upload(lambda _: self._uploaded())
            self.load_msg = gui.add_markdown("")
            self.table_msg = gui.add_markdown("")
            self.form_folder = gui.add_folder("C-B table (robot-file units)")
        motion_tab = tabs.add_tab("Motion")
        self._tabs_of.update({"C-B table (robot-file units)": robot_tab, "Joint variables (deg, m)": motion_tab,
                              "Rates and accelerations (deg/s, deg/s^2; m/s, m/s^2)": motion_tab})
        with motion_tab:
            self.follow_in = gui.add_dropdown("Readouts follow", ["end effector"])
            self.follow_in.on_update(lambda e: self._follow(e.target.value))
            self.show_stick = gui.add_checkbox("C-B stick figure", True)
            self.show_meshes = gui.add_checkbox("The URDF's visual meshes", True)
            self.show_stick.on_update(lambda _: self._redraw())
            self.show_meshes.on_update(lambda _: self._redraw())
            self.mesh_msg = gui.add_markdown("")
            self.assembly_html = gui.add_html("")  # a mechanism's loops: closed, or why a move was refused
            self.reset_button = gui.add_button("Reset to the home pose (assembled)", visible=False)
            self.reset_button.on_click(lambda _: self._mechanism("reset"))
            self.mode_button = gui.add_button("Next assembly mode (same actuated values)", visible=False)
            self.mode_button.on_click(lambda _: self._mechanism("mode"))
            self.readout_html = gui.add_html("")
            self.motion_folder = gui.add_folder("Joint variables (deg, m)")
            self.rates_folder = gui.add_folder("Rates and accelerations (deg/s, deg/s^2; m/s, m/s^2)",
                                               expand_by_default=False)
            self.bars_html = gui.add_html("")
        with tabs.add_tab("Kinematics"):
            self.kin_var = gui.add_dropdown("Moving joint", ["theta1"])
            self.kin_show = gui.add_checkbox("Trajectory in the 3-D view", True)
            self.kin_var.on_update(lambda _: self._refresh_kinematics())
            self.kin_show.on_update(lambda _: self._update_live())
            self.kin_plane = gui.add_dropdown("2-D projection", ["XZ", "YZ", "XY"])
            self.kin_plane.on_update(lambda _: self._refresh_kinematics())
            gui.add_button("Redraw the plots at the current pose").on_click(lambda _: self._refresh_kinematics())
            self.kin_plot = gui.add_plotly(self._empty_figure(), aspect=1.0)
            self.kin_rates = gui.add_plotly(self._empty_figure(), aspect=1.1)
            self.spaces_space = gui.add_dropdown("Kinematic space (thesis curve table)",
                                                 ["workspace", "velocity", "acceleration"])
            self.spaces_space.on_update(lambda _: self._refresh_spaces())
            self.spaces_plot = gui.add_plotly(self._empty_figure(), aspect=1.3)
        with tabs.add_tab("Dynamics"):
            self.dyn_var = gui.add_dropdown("Swept variable", ["theta1"])
            self.dyn_steps = gui.add_number("Steps", 61, min=2, max=2001, step=1)
            gui.add_button("Solve the sweep").on_click(lambda _: self._refresh_dynamics())
            self.dyn_panel = gui.add_dropdown("Panel", list(_PANELS))
            self.dyn_panel.on_update(lambda _: self._plot_dynamics())
            self.dyn_msg = gui.add_markdown("")
            self.dyn_plot = gui.add_plotly(self._empty_figure(), aspect=0.95)
        with tabs.add_tab("Validate"):
            self.val_live = gui.add_checkbox("Live (at every change of the state)", True)
            gui.add_button("Check now").on_click(lambda _: self._refresh_validation(force=True))
            self.val_html = gui.add_html("<p>engines load in the background...</p>")
        with tabs.add_tab("Output"):
            self.save_path = gui.add_text("Robot file to write (.toml)", "robot.toml")
            gui.add_button("Save robot file").on_click(lambda _: self._write("save", self.save_path.value))
            self.autosave = gui.add_checkbox("Save every valid edit of the table there (as RaMIP saved typed data)",
                                             False)
            self.urdf_path = gui.add_text("URDF to write", "robot.urdf")
            gui.add_button("Export URDF").on_click(lambda _: self._write("urdf", self.urdf_path.value))
            self.out_dir = gui.add_text("Folder for figures (PNG, SVG) and tables (CSV)", "cbkit-app-output")
            gui.add_button("Write figures and tables").on_click(lambda _: self._write("outputs", self.out_dir.value))
            self.out_msg = gui.add_markdown("")

    @staticmethod
    def _empty_figure():
        import plotly.graph_objects as go

        return go.Figure()

    # ---------------------------------------------------------------- input data
    @_reported
    def _load(self, spec: str) -> None:
        with self.lock:
            try:
                self.model.load(spec.strip(), self.tip_in.value.strip() or None, floating=self.float_in.value)
                self.float_in.value = self._freed()
            except CBKitError as exc:
                self.load_msg.content = f"**Not loaded:** {html.escape(exc.one_line())}"
                return
            self.load_msg.content = f"Loaded {_name(spec)}."
            self.status.content = ""
            self._robot_changed()

    def _load_bundled(self) -> None:
        if self.bundled.value == _FROM_FILE:
            self.load_msg.content = "Choose a bundled robot in the list first."
            return
        self._load(self.bundled.value)

    def _show_source(self) -> None:
        """The bundled-robot list names the robot loaded, or says a file is (it used to keep
        showing cincinnati_t3 under a loaded URDF)."""
        names = self._bundled_names()
        name = getattr(self.model, "bundled", None)
        self.bundled.options = names if name else [_FROM_FILE] + names
        self.bundled.value = name if name else _FROM_FILE

    @_reported
    def _uploaded(self) -> None:
        f = self.upload.value
        with self.lock:
            try:
                self.model.load_text(f.content, f.name, self.tip_in.value.strip() or None,
                                     floating=self.float_in.value)
            except CBKitError as exc:
                self.load_msg.content = f"**Not loaded:** {html.escape(exc.one_line())}"
                return
            self.load_msg.content = f"Loaded the uploaded {_name(f.name)}."
            self.status.content = ""
            self._robot_changed()

    def _robot_changed(self) -> None:
        """A new robot (loaded, or a table edit that changed the variables): rebuild the
        form, the sliders and every view."""
        self._show_source()
        self._build_form()
        self._build_motion()
        self._clear_scene()
        self._aim_camera()
        self._update_live()
        self._refresh_kinematics()
        self._refresh_spaces()
        self._refresh_dynamics()

    def _aim_camera(self) -> None:
        """Look at the robot from the front right, above, at a distance that shows it whole."""
        sc = self.model.scene()
        pts = np.concatenate(sc.links + [sc.frames[:, :3, 3]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre, span = (lo + hi) / 2, max(float((hi - lo).max()), 1e-3)
        position = centre + span * np.array([1.3, -1.5, 0.8])
        self._grid(centre, span)
        cam = self.server.initial_camera
        cam.look_at, cam.position, cam.up = centre, position, (0.0, 0.0, 1.0)
        for client in self.server.get_clients().values():
            client.camera.look_at, client.camera.position = centre, position

    def _grid(self, centre: np.ndarray, span: float) -> None:
        """The floor grid (z = 0 under the robot, 3 spans wide, a line every span/8) as
        one node of thin line segments: viser's shader grid is drawn over every pixel it
        covers, the costliest part of a frame where the browser renders without a GPU."""
        half, cell = 1.5 * span, span / 8
        ticks = np.arange(-12, 13) * cell
        cx, cy = centre[0], centre[1]
        segs = [((cx + t, cy - half, 0.0), (cx + t, cy + half, 0.0)) for t in ticks]
        segs += [((cx - half, cy + t, 0.0), (cx + half, cy + t, 0.0)) for t in ticks]
        segs = np.array(segs, dtype=np.float32)
        major = np.concatenate([np.abs(ticks) % (4 * cell) < 1e-9 * span] * 2)
        colors = np.where(major[:, None, None], 150, 210).astype(np.uint8) * np.ones((1, 2, 3), dtype=np.uint8)
        self._node("/grid", self.server.scene.add_line_segments, points=segs, colors=colors, thickness=1.0,
                   thickness_units="screen")

    def _fresh_folder(self, old, label: str, expand: bool):
        """A new, empty folder in the old one's place: its content is replaced whole (a
        folder whose children are removed and added again may stay drawn at its emptied
        height in the page, the new controls hidden until it is folded and unfolded)."""
        order = old.order
        with self._tabs_of[label]:
            new = self.server.gui.add_folder(label, order=order, expand_by_default=expand)
        old.remove()
        return new

    def _build_form(self) -> None:
        gui = self.server.gui
        for h in self._form:
            h.remove()
        self._form = []
        self._field_errors: dict = {}
        doc = self.model.document
        self.form_folder = self._fresh_folder(self.form_folder, "C-B table (robot-file units)", True)
        with self.form_folder:
            for key in TOP_KEYS:
                self._field(None, key, f"{key} [{_UNITS[key]}]" if _UNITS[key] else key)
            names = self.model.robot.link_names
            for i, entry in enumerate(doc["joints"], start=1):
                jtype = str(entry.get("type", "R"))
                title = f"Joint {i} ({jtype})"
                if self.model.is_tree:
                    parent = self.model.robot.joints[i - 1].parent if i <= self.model.robot.n else None
                    above = "base" if parent == -1 or (parent is None and i == 1) else names[
                        (i - 2) if parent is None else parent]
                    title += (f" {shown_name(entry.get('name', ''))} on {shown_name(above)}"
                              + (" (mimic)" if "mimic" in entry else ""))
                folder = gui.add_folder(title, expand_by_default=(i == 1))
                self._form.append(folder)
                with folder:
                    kinds = ["R", "P", "S", "F"] + (["X"] if jtype == "X" else [])
                    t = gui.add_dropdown("type", kinds, initial_value=jtype, disabled=not self.model.editable)
                    t.on_update(lambda e, i=i: self._edit_type(i, e.target.value))
                    for key in self.model.joint_keys(i):
                        self._field(i, key, f"{key} [{_UNITS[key]}]" if _UNITS.get(key) else key)
                    if self.model.editable:
                        gui.add_button(f"Remove joint {i}").on_click(lambda _, i=i: self._edit_rows("remove", i))
            if self.model.editable:
                add = gui.add_button("Add a joint (a copy of the last)")
                add.on_click(lambda _: self._edit_rows("add", 0))
                self._form.append(add)
        self._show_errors()

    def _field(self, joint, key, label) -> None:
        gui = self.server.gui
        text = gui.add_text(label, self.model.field_text(joint, key), disabled=not self.model.editable)
        err = gui.add_markdown("", visible=False)
        text.on_update(lambda e, joint=joint, key=key: self._edit(joint, key, e.target.value))
        self._field_errors[(joint, key)] = err
        if joint is None:
            self._form += [text, err]

    @_reported
    def _edit(self, joint, key, value: str) -> None:
        with self.lock:
            dof = self.model.robot.dof
            ok = self.model.set_field(joint, key, value)
            self._show_errors()
            if ok:
                if self.model.robot.dof != dof or key in ("limits", "phi_limits", "theta", "h", "phi", "name"):
                    self._build_motion()
                self._update_live()
                if self.autosave.value:
                    self._write("save", self.save_path.value)

    @_reported
    def _edit_type(self, joint: int, jtype: str) -> None:
        with self.lock:
            ok = self.model.set_joint_type(joint, jtype)
            self._robot_changed()
            if ok and self.autosave.value:
                self._write("save", self.save_path.value)

    @_reported
    def _edit_rows(self, what: str, joint: int) -> None:
        with self.lock:
            ok = self.model.add_joint() if what == "add" else self.model.remove_joint(joint)
            self._robot_changed()
            if ok and self.autosave.value:
                self._write("save", self.save_path.value)

    def _show_errors(self) -> None:
        errors = self.model.errors
        for where, handle in self._field_errors.items():
            msg = errors.get(where)
            handle.content = f"<span style='color:#c00'>&#9888; {html.escape(msg)}</span>" if msg else ""
            handle.visible = msg is not None
        other = [m if k.startswith("problem ") else f"{'' if j is None else f'joint {j}, '}{k}: {m}"
                 for (j, k), m in errors.items() if (j, k) not in self._field_errors]
        if not self.model.editable:
            self.table_msg.content = ("A floating base: the table is shown, not edited (robot files hold fixed bases; "
                                      "load the URDF without freeing its base to edit it). Export URDF writes it.")
        elif errors:
            self.table_msg.content = ("<span style='color:#c00'>**The table has problems; the drawing shows the last "
                                      "valid robot.**</span>" + "".join(f"<br>&#9888; {html.escape(o)}" for o in other))
        elif self.model.is_mechanism:
            r = self.model.robot
            self.table_msg.content = (f"A mechanism: its {len(r.loops)} loop closure{'s' if len(r.loops) > 1 else ''} ("
                                      + ", ".join(_name(loop.name) for loop in r.loops)
                                      + "), named frames and actuated joints are kept from the file (not edited here); "
                                        "every edit is assembled again.")
        else:
            self.table_msg.content = ""

    # ---------------------------------------------------------------- motion
    def _build_motion(self) -> None:
        gui = self.server.gui
        for h in self._motion:
            h.remove()
        self._motion = []
        m = self.model
        r = m.robot
        self._sliders = []
        shown = m.file_units(m.q)
        qd, qdd = m.rate_file_units(m.qd), m.rate_file_units(m.qdd)
        units = m.variable_units()
        self.motion_folder = self._fresh_folder(self.motion_folder, "Joint variables (deg, m)", True)
        self.rates_folder = self._fresh_folder(self.rates_folder, "Rates and accelerations (deg/s, deg/s^2; m/s, m/s^2)",
                                               False)
        with self.motion_folder:
            for k in m.slider_variables():
                unit = units[k]
                lo, hi = m.slider_limits(k)
                step = 0.1 if unit == "deg" else max((hi - lo) / 1000, 1e-6)
                s = gui.add_slider(m.slider_label(k), min=round(lo, 9), max=round(hi, 9), step=step,
                                   initial_value=round(float(min(max(shown[k], lo), hi)), 9))
                s.on_update(lambda e, k=k: self._move(k, e.target.value))
                self._sliders.append(s)
                self._motion.append(s)
        with self.rates_folder:
            for k in m.rate_variables():
                name, unit = r.velocity_names[k], m.rate_units()[k]
                v = gui.add_vector2(f"{shown_name(name)} [{unit}/s, {unit}/s^2]", (round(float(qd[k]), 6), round(float(qdd[k]), 6)),
                                    step=0.1)
                v.on_update(lambda e, k=k: self._rates(k, e.target.value))
                self._motion.append(v)
        kind = ("a tree, " if not r.is_chain else "") + ("mimic joints, " if r.coupled else "") + (
            "floating base, " if r.floating else "")
        types = "".join(t.value for t in r.joint_types)
        if m.is_mechanism:
            dof = m.closure().dof
            loops = f"{len(r.loops)} loop closure{'s' if len(r.loops) > 1 else ''}, "
            self.title.content = (f"**{_name(r.name)}** ({kind}a mechanism: {loops}{types if len(types) <= 12 else f'{r.n} joints'}, "
                                  f"{len(m.rate_variables())} actuated of {r.dof} tree rates, mobility {dof.mobility})")
        else:
            self.title.content = (f"**{_name(r.name)}** ({kind}{types if len(types) <= 12 else f'{r.n} joints'}, "
                                  f"{r.dof} degrees of freedom)")
        self.reset_button.visible = self.mode_button.visible = m.is_mechanism
        choices = m.frame_choices()
        self.follow_in.options = choices
        self.follow_in.value = m.follow if m.follow in choices else choices[0]
        names = [r.variable_names[k] for k in m.slider_variables()]
        sweep_var = r.settings.sweep.variable if r.settings.sweep is not None else names[0]
        joints = [v for v in names if not (r.floating and v in r.variable_names[:7])]  # a sweep moves joints
        for dd, initial, options in ((self.kin_var, sweep_var, names), (self.dyn_var, sweep_var, joints or names)):
            dd.options = options
            dd.value = initial if initial in options else options[0]

    @_reported
    def _follow(self, choice: str) -> None:
        """The frame picker: the readouts and the trajectory follow ``choice``."""
        with self.lock:
            if choice == (self.model.follow or self.model.frame_choices()[0]):
                return
            try:
                self.model.set_follow(choice)
            except CBKitError as exc:
                self.readout_html.content = f"<p style='color:#c00'>{html.escape(exc.one_line())}</p>"
                return
            self._update_live()
        self._refresh_kinematics()

    @_reported
    def _redraw(self) -> None:
        with self.lock:
            self._update_live()

    @_reported
    def _move(self, k: int, value: float) -> None:
        if self._snapping:
            return
        with self.lock:
            try:
                self.model.set_variable(k, float(value))
            except CBKitError as exc:  # a value the slider should not send (non-finite, out of range)
                self.assembly_html.content = f"<p style='color:#c00'>{html.escape(exc.one_line())}</p>"
                return
            if self.model.problem and k in self.model.slider_variables():  # refused: the slider back at the pose
                lo, hi = self.model.slider_limits(k)
                slider = self._sliders[self.model.slider_variables().index(k)]
                self._snapping = True
                try:
                    slider.value = round(float(min(max(self.model.file_units(self.model.q)[k], lo), hi)), 9)
                finally:
                    self._snapping = False
            self._update_live()

    @_reported
    def _mechanism(self, what: str) -> None:
        """Reset the mechanism to its home pose, or switch to its next assembly mode; the
        sliders follow."""
        with self.lock:
            note = ""
            if what == "reset":
                self.model.reset_pose()
            elif not self.model.next_mode():
                note = "No other assembly mode found at these actuated values."
            self._build_motion()
            self._update_live()
            if note:
                self.assembly_html.content += f"<p style='font-size:0.85em'>{html.escape(note)}</p>"
        self._refresh_kinematics()

    @_reported
    def _rates(self, k: int, value) -> None:
        with self.lock:
            try:
                self.model.set_rate(k, float(value[0]), float(value[1]))
            except CBKitError as exc:
                self.readout_html.content = f"<p style='color:#c00'>{html.escape(exc.one_line())}</p>"
                return
            self._update_live()

    def _update_live(self) -> None:
        """The readouts, the bars and the 3-D view at the current state, sent as one
        batch (viser's atomic block, then flushed at once rather than at the end of its
        1/60 s window), which the page applies in one frame: the readouts never show a
        state the view does not. The engines' check follows on its own thread."""
        with self.server.atomic():
            self._send_live()
        self.server.flush()
        self._validation_due()

    def _send_live(self) -> None:
        m = self.model
        r = m.robot
        out = m.readouts()
        self._draw_scene()
        data = {"q": out.q.tolist(), "qd": out.qd.tolist(), "qdd": out.qdd.tolist(), "position": out.position.tolist(),
                "velocity": out.velocity.tolist(), "acceleration": out.acceleration.tolist(),
                "tau_exact": out.exact.tau.tolist(),
                "tau_thesis": None if out.thesis is None else out.thesis.tau.tolist(), "robot": r.name,
                "update": self.updates + 1}
        cells = [("q [rad, m]", out.q)]
        for frame, (p, v, a) in out.points.items():
            cells += [(f"{_name(frame)} p [m]", p), ("v [m/s]", v), ("a [m/s^2]", a)]
        data["frames"] = {f: [x.tolist() for x in pva] for f, pva in out.points.items()}
        c = out.closure
        if c is not None:
            units = dict(zip(r.variable_names, m.variable_units()))
            data["closure"] = {"residual": c.residual, "loops": c.loops, "mobility": c.dof.mobility,
                               "grubler": c.dof.grubler, "redundant": list(c.dof.redundant), "passive": c.passive,
                               "problem": c.problem}
            shown = {n: (math.degrees(v) if units[n] == "deg" else v) for n, v in c.passive.items()}
            cells += [(f"passive {_name(n)} [{units[n]}]", (v,)) for n, v in shown.items()]
            self.assembly_html.content = self._assembly(c)
        else:
            self.assembly_html.content = ""
        rows = "".join(f"<tr><td>{label}</td><td style='font-family:monospace'>{_vec(v)}</td></tr>"
                       for label, v in cells)
        self.readout_html.content = (
            f"<div id='cbkit-readouts' data-values='{html.escape(json.dumps(data))}'>"
            f"<table style='font-size:0.85em'>{rows}</table></div>")
        self.bars_html.content = self._bars(out)
        self.updates += 1

    def _assembly(self, c) -> str:
        """A mechanism's loops in the page: closed (the residual, the DOF count), or the
        refused move in red (the loop and its residual; the view keeps the last pose)."""
        s = c.dof.singular_values  # the smallest that counts (the rank's): the distance to a singularity
        ratio = f"{s[c.dof.rank - 1] / s[0]:.3g}" if c.dof.rank and s[0] > 0 else "n/a"
        redundant = f"; redundant: {', '.join(_name(e) for e in c.dof.redundant)}" if c.dof.redundant else ""
        parts = [f"<p id='cbkit-assembly' data-problem='{html.escape(c.problem or '')}' style='font-size:0.85em;"
                 f"margin:2px 0'>Loops closed: residual {c.residual:.2e} (m or rad; "
                 + ", ".join(f"{_name(n)} {v:.1e}" for n, v in c.loops.items())
                 + f"). DOF: mobility {c.dof.mobility} (Grübler {c.dof.grubler}{redundant}); J_c smallest/largest "
                 f"singular value {ratio}. The passive joints follow (read-only, below).</p>"]
        if c.problem:
            parts.insert(0, f"<p id='cbkit-assembly-problem' style='color:#c00;font-weight:bold;margin:2px 0'>"
                            f"&#9888; {html.escape(c.problem)}</p>")
        return "".join(parts)

    def _bars(self, out) -> str:
        """tau of both formulations, and |F|, |M| of every joint, as bars (HTML)."""
        r = self.model.robot

        def block(title, labels, exact, thesis, unit):
            thesis = np.zeros_like(exact) if thesis is None else thesis
            top = max(float(np.max(np.abs(exact))), float(np.max(np.abs(thesis))), 1e-12)
            rows = []
            for label, e, t, u in zip(labels, exact, thesis, unit):
                bar = lambda v, c: (f"<div style='background:{c};height:7px;width:{100 * abs(v) / top:.1f}%;"  # noqa: E731
                                    f"margin:1px 0'></div>")
                rows.append(f"<tr><td style='width:20%'>{label}</td><td style='width:44%'>{bar(e, '#2860a0')}"
                            f"{bar(t, '#e08020')}</td><td style='font-family:monospace;font-size:0.8em'>"
                            f"{_fmt(e)}<br>{_fmt(t)} {u}</td></tr>")
            return f"<p style='margin:6px 0 2px'><b>{title}</b></p><table style='width:100%'>{''.join(rows)}</table>"

        units = ["N m" if a else "N" for a in r.is_angular_velocity]
        joints = [f"J{i + 1}" for i in range(r.n)]
        legend = ("<p style='font-size:0.8em'><span style='color:#2860a0'>&#9632; exact</span> &nbsp; "
                  "<span style='color:#e08020'>&#9632; thesis formulation</span> (inverse dynamics at this state)</p>")
        if r.loops:
            legend += ("<p style='font-size:0.8em'>A mechanism: these are its spanning tree's (loops cut open) at the "
                       "assembled state; <code>cbkit dynamics</code> gives the closed mechanism's actuated forces.</p>")
        th = out.thesis
        if th is None:
            legend += "<p style='font-size:0.8em'>A floating base: the thesis formulation describes fixed bases.</p>"
        return legend + "".join([
            block("tau", [_name(v) for v in r.velocity_names], out.exact.tau, None if th is None else th.tau, units),
            block("|F_i| joint force on link i from link i-1", joints, np.linalg.norm(out.exact.forces, axis=-1),
                  None if th is None else np.linalg.norm(th.forces, axis=-1), ["N"] * r.n),
            block("|M_i| joint moment about J_i", joints, np.linalg.norm(out.exact.moments, axis=-1),
                  None if th is None else np.linalg.norm(th.moments, axis=-1), ["N m"] * r.n)])

    def _node(self, name: str, make, **props):
        """A scene node, created once and then updated in place (a few numbers to the
        browser, not a new object): ``make(**props)`` when it is new or its shape
        changed, else only the changed props are set."""
        handle = self._nodes.get(name)
        if handle is not None:
            sent = self._sent[name]
            if all(np.shape(sent[k]) == np.shape(v) for k, v in props.items()):
                for key, value in props.items():
                    if not _same(sent[key], value):
                        setattr(handle, key, value)
                        sent[key] = value
                return handle
            handle.remove()
        handle = self._nodes[name] = make(name, **props)
        self._sent[name] = dict(props)
        return handle

    def _clear_scene(self) -> None:
        for handle in self._nodes.values():
            handle.remove()
        self._nodes.clear()
        self._sent.clear()

    def _show_nodes(self, prefix: str, visible: bool) -> None:
        """Show or hide every scene node under ``prefix`` (the stick figure, the meshes)."""
        for name, handle in self._nodes.items():
            if name.startswith(prefix) and self._sent[name].get("__visible", True) != visible:
                handle.visible = visible
                self._sent[name]["__visible"] = visible

    def _mesh(self, visual):
        """The trimesh of a visual, read once per file (a box, cylinder or sphere made),
        scaled and coloured; or a sentence saying why it cannot be read."""
        import trimesh

        if visual.kind == "box":
            mesh = trimesh.creation.box(extents=visual.size)
        elif visual.kind == "cylinder":
            mesh = trimesh.creation.cylinder(radius=visual.size[0], height=visual.size[1], sections=24)
        elif visual.kind == "sphere":
            mesh = trimesh.creation.icosphere(subdivisions=2, radius=visual.size[0])
        else:
            if visual.file not in self._meshes:
                try:
                    loaded = trimesh.load(str(visual.file), force="mesh")
                    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
                        raise ValueError("no triangles in it")
                    self._meshes[visual.file] = loaded
                except Exception as exc:  # noqa: BLE001 - trimesh raises assorted types for a bad file
                    self._meshes[visual.file] = f"cannot be read ({type(exc).__name__}: {' '.join(str(exc).split())[:120]})"
            mesh = self._meshes[visual.file]
            if isinstance(mesh, str):
                return mesh
            mesh = mesh.copy()
            if visual.size != (1.0, 1.0, 1.0):
                mesh.apply_scale(visual.size)
        if visual.kind != "mesh" or getattr(mesh.visual, "kind", None) is None:
            mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.round(np.array(visual.color) * 255))
        return mesh

    def _draw_meshes(self) -> None:
        """The URDF's visuals at the current state, each placed on its link's frame by
        the model (:meth:`AppModel.visual_poses`); a file that cannot be read is named."""
        import viser.transforms as vtf

        visuals, problems = self.model.visuals()
        show = bool(self.show_meshes.value)
        notes = list(problems)
        if visuals and show:
            poses = self.model.visual_poses()
            for i, v in enumerate(visuals):
                mesh = self._mesh(v)
                if isinstance(mesh, str):
                    notes.append(f"{shown_name(v.frame)}: mesh {shown_name(v.file.name)} {mesh}; the stick figure shows it")
                    continue
                H = poses[v.name]
                self._node(f"/meshes/{i}", lambda name, mesh=mesh, **p: self.server.scene.add_mesh_trimesh(name, mesh, **p),
                           position=H[:3, 3].astype(float), wxyz=vtf.SO3.from_matrix(H[:3, :3]).wxyz)
        self._show_nodes("/meshes/", show)
        if not visuals:
            text = "" if self.model.urdf is None else "This URDF has no visuals the app can draw."
        else:
            text = f"{len(visuals)} visuals from the URDF."
        if notes:
            text += " " + "; ".join(notes[:4]) + (f"; and {len(notes) - 4} more" if len(notes) > 4 else "")
        if self.mesh_msg.content != html.escape(text):
            self.mesh_msg.content = html.escape(text)

    def _draw_scene(self) -> None:
        scene = self.server.scene
        self._draw_meshes()
        self._show_nodes("/robot/", bool(self.show_stick.value))
        sc = self.model.scene()
        if self.show_stick.value:
            self._draw_stick(sc)
        self._draw_trajectory(sc.size)

    def _draw_stick(self, sc) -> None:
        """The C-B stick figure (``cbkit draw``'s elements) at the current state."""
        scene = self.server.scene
        size = sc.size
        span = size / 0.12
        segs = []
        for line in sc.links:
            segs += [np.stack([line[j], line[j + 1]]) for j in range(len(line) - 1)]
        node = self._node
        segs = np.array(segs, dtype=np.float32)
        node("/robot/links", scene.add_line_segments, points=segs, colors=_rgb((70, 70, 70), segs),
             thickness=0.012 * span)
        F = sc.frames
        # the C-B frames' triads (x red, y green, z blue) as line segments: updating them is
        # new numbers in one buffer (viser's batched axes rebuild their shader program at
        # every update, which costs a browser without a GPU a frame or more)
        # a tree's fixed links (an imported URDF's joint origins) draw no triad nor number
        # of their own, as in `cbkit draw`: frame i+1 is shown unless joint i is fixed
        tree = not self.model.robot.is_chain
        shown = [0] + [i + 1 for i, t in enumerate(sc.joint_types) if not (tree and t == "F")]
        o = F[shown, None, :3, 3]
        tips = o + size * np.swapaxes(F[shown, :3, :3], 1, 2)  # (frames shown, 3 axes, 3)
        triads = np.stack([np.broadcast_to(o, tips.shape), tips], axis=2).reshape(-1, 2, 3).astype(np.float32)
        rgb = np.tile(np.repeat(np.array([[204, 0, 0], [0, 204, 0], [0, 0, 204]], dtype=np.uint8)[:, None], 2, 1),
                      (len(shown), 1, 1))
        node("/robot/frames", scene.add_line_segments, points=triads, colors=rgb, thickness=0.08 * size)
        axes, colors = [], []
        for i, t in enumerate(sc.joint_types):
            if t in ("R", "P"):
                o, z = F[i, :3, 3], F[i, :3, 2]
                axes.append(np.stack([o - 0.8 * size * z, o + 1.6 * size * z]))
                colors.append((148, 103, 189) if t == "R" else (255, 127, 14))
        if axes:
            node("/robot/joint_axes", scene.add_line_segments, points=np.array(axes, dtype=np.float32),
                 colors=np.repeat(np.array(colors, dtype=np.uint8)[:, None], 2, 1), thickness=0.03 * size)
        node("/robot/coms", scene.add_point_cloud, points=sc.coms.astype(np.float32),
             colors=np.full((len(sc.coms), 3), 30, dtype=np.uint8), point_size=0.25 * size, point_shape="circle")
        node("/robot/followed", scene.add_point_cloud, points=sc.followed.astype(np.float32),
             colors=np.tile(np.array([[240, 200, 0]], dtype=np.uint8), (len(sc.followed), 1)), point_size=0.36 * size,
             point_shape="circle")
        for k in shown:
            node(f"/robot/labels/{k + 1}", scene.add_label, text=str(k + 1), position=F[k, :3, 3] + 0.3 * size)
        if sc.loops:
            self._draw_loops(sc)

    #: a loop closure's colour (``cbkit draw``'s tab:cyan), and its dashes a segment
    LOOP_COLOR = (23, 190, 207)
    LOOP_DASHES = 12

    def _draw_loops(self, sc) -> None:
        """Each loop closure as ``cbkit draw`` draws it: a dashed cyan line between its two
        frames' origins (a gap, or a distance loop's rod) and a cyan ring at each end (one
        place when a point loop is closed)."""
        scene, node = self.server.scene, self._node
        ends = np.array([seg for seg in sc.loops.values()], dtype=np.float32)  # (loops, 2, 3)
        t = np.linspace(0.0, 1.0, 2 * self.LOOP_DASHES + 1, dtype=np.float32)
        a, b = t[0:-1:2], t[1::2]  # every other piece of the line: the dashes
        dashes = np.concatenate([np.stack([e[0] + np.outer(a, e[1] - e[0]), e[0] + np.outer(b, e[1] - e[0])], 1)
                                 for e in ends]).astype(np.float32)
        node("/robot/loops/dashes", scene.add_line_segments, points=dashes, colors=_rgb(self.LOOP_COLOR, dashes),
             thickness=0.06 * sc.size)
        rings = ends.reshape(-1, 3)
        node("/robot/loops/ends", scene.add_point_cloud, points=rings,
             colors=np.tile(np.array([self.LOOP_COLOR], dtype=np.uint8), (len(rings), 1)), point_size=0.45 * sc.size,
             point_shape="circle")
        for name, seg in sc.loops.items():
            node(f"/robot/loops/labels/{name}", scene.add_label, text=f"loop {shown_name(name)}",
                 position=seg.mean(axis=0) + 0.5 * sc.size)

    def _draw_trajectory(self, size: float) -> None:
        """The followed frame's path while the moving joint runs through its range."""
        scene, node = self.server.scene, self._node
        span = size / 0.12
        show = self.kin_show.value and self.kin_var.value in self.model.robot.variable_names
        if show:
            tr = self.model.trajectory(self.kin_var.value)
            p = tr.positions
            path = np.stack([p[:-1], p[1:]], axis=1).astype(np.float32)
            path = path[np.isfinite(path).all(axis=(1, 2))]  # a mechanism: where it assembles
            if not len(path):
                path = np.zeros((1, 2, 3), dtype=np.float32)
            finite = np.isfinite(p).all(axis=1)
            p, vels, accs = p[finite], tr.velocities[finite], tr.accelerations[finite]
            node("/trajectory/path", scene.add_line_segments, points=path, colors=_rgb((40, 90, 200), path),
                 thickness=0.005 * span, visible=True)
            every = slice(None, None, max(1, len(p) // 10))
            for name, vec, color in (("velocity", vels, (20, 160, 60)), ("acceleration", accs, (200, 40, 40))):
                if not len(p):
                    continue
                big = max(float(np.linalg.norm(vec, axis=1).max()), 1e-12)
                ends = p[every] + vec[every] * (1.5 * size / big)
                arrows = np.stack([p[every], ends], axis=1).astype(np.float32)
                node(f"/trajectory/{name}", scene.add_line_segments, points=arrows, colors=_rgb(color, arrows),
                     thickness=0.003 * span, visible=True)
        else:
            for name in ("path", "velocity", "acceleration"):
                if f"/trajectory/{name}" in self._nodes:
                    self._nodes[f"/trajectory/{name}"].visible = False

    # ---------------------------------------------------------------- analysis screens
    @_reported
    def _refresh_kinematics(self) -> None:
        import plotly.graph_objects as go

        with self.lock:
            r = self.model.robot
            if self.kin_var.value not in r.variable_names:
                return
            tr = self.model.trajectory(self.kin_var.value)
            with self.server.atomic():
                self._draw_scene()
            self.server.flush()
        k = r.variable_names.index(tr.variable)
        x = np.rad2deg(tr.values) if r.is_revolute_variable[k] else tr.values
        xl = f"{tr.variable} [{'deg' if r.is_revolute_variable[k] else 'm'}]"
        plane = self.kin_plane.value
        a, b = "XYZ".index(plane[0]), "XYZ".index(plane[1])
        p, v, acc = tr.positions, tr.velocities, tr.accelerations
        hover = np.column_stack([x, np.linalg.norm(v, axis=1), np.linalg.norm(acc, axis=1)])
        fig = go.Figure()
        fig.add_trace(go.Scatter(x=p[:, a], y=p[:, b], mode="lines+markers", marker=dict(size=4), name="path",
                                 customdata=hover, line=dict(color="#2860a0"),
                                 hovertemplate=(f"{xl} %{{customdata[0]:.4g}}<br>{plane[0]} %{{x:.4g}} m, {plane[1]} "
                                                "%{y:.4g} m<br>|v| %{customdata[1]:.4g} m/s<br>|a| %{customdata[2]:.4g} "
                                                "m/s^2<extra></extra>")))
        finite = np.isfinite(p).all(axis=1)  # a mechanism: the values where it assembles (NaN: a gap)
        pf, vf, af = p[finite], v[finite], acc[finite]
        span = max(float(np.ptp(pf[:, [a, b]], axis=0).max()) if len(pf) else 0.0, 1e-9)
        every = slice(None, None, max(1, len(pf) // 10))
        for name, vec, color in (("velocity", vf, "#2ca02c"), ("acceleration", af, "#d62728")):
            big = max(float(np.linalg.norm(vec[:, [a, b]], axis=1).max()) if len(vec) else 0.0, 1e-12)
            ends = pf[every] + vec[every] * (0.15 * span / big)
            xs, ys = [], []
            for s0, s1 in zip(pf[every], ends):
                xs += [s0[a], s1[a], None]
                ys += [s0[b], s1[b], None]
            fig.add_trace(go.Scatter(x=xs, y=ys, mode="lines", name=f"{name} (scaled)", line=dict(color=color),
                                     hoverinfo="skip"))
        fig.update_layout(title=f"End effector, {tr.variable} through its range: {plane}", margin=dict(l=50, r=10, t=50, b=40),
                          legend=dict(orientation="h", y=-0.15), xaxis_title=f"{plane[0]} [m]", yaxis_title=f"{plane[1]} [m]")
        fig.update_yaxes(scaleanchor="x")
        self.kin_plot.figure = fig
        fig2 = go.Figure()
        for name, vec, dash in (("v", v, "solid"), ("a", acc, "dash")):
            unit = "m/s" if name == "v" else "m/s^2"
            for c, comp in enumerate("xyz"):
                fig2.add_trace(go.Scatter(x=x, y=vec[:, c], name=f"{name}{comp} [{unit}]",
                                          line=dict(dash=dash, color=["#d62728", "#2ca02c", "#1f77b4"][c])))
        fig2.update_layout(title="Velocity and acceleration (base frame)", xaxis_title=xl,
                           margin=dict(l=50, r=10, t=50, b=40), legend=dict(orientation="h", y=-0.2),
                           hovermode="x unified")
        self.kin_rates.figure = fig2

    @_reported
    def _refresh_spaces(self) -> None:
        import plotly.graph_objects as go
        from plotly.subplots import make_subplots

        with self.lock:
            spaces = self.model.spaces()
        if spaces is None:
            fig = go.Figure()
            fig.update_layout(title="This robot's file has no [spaces] table (the thesis' curve tables are for "
                                    "the five thesis robots)", height=200)
            self.spaces_plot.figure = fig
            return
        space = self.spaces_space.value
        attr, unit = {"workspace": ("positions", "m"), "velocity": ("velocities", "m/s"),
                      "acceleration": ("accelerations", "m/s^2")}[space]
        planes = list(spaces.projections)
        fig = make_subplots(rows=1, cols=len(planes), subplot_titles=[p.upper() for p in planes])
        for c, plane in enumerate(planes, start=1):
            a, b = "xyz".index(plane[0]), "xyz".index(plane[1])
            for curve in spaces.curves:
                v = getattr(curve, attr)
                fig.add_trace(go.Scatter(x=v[:, a], y=v[:, b], mode="lines", name=f"curve {curve.number}",
                                         legendgroup=str(curve.number), showlegend=(c == 1),
                                         hovertemplate=f"curve {curve.number} ({curve.variable})<br>%{{x:.4g}}, "
                                                       f"%{{y:.4g}} {unit}"), row=1, col=c)
            fig.update_xaxes(title_text=f"{plane[0].upper()} [{unit}]", row=1, col=c)
            fig.update_yaxes(title_text=f"{plane[1].upper()} [{unit}]", row=1, col=c)
        number = spaces.figures.get(space, "")
        fig.update_layout(title=f"{space} curves{f' (thesis figure {number})' if number else ''}",
                          margin=dict(l=40, r=10, t=60, b=40), legend=dict(orientation="h", y=-0.2))
        self.spaces_plot.figure = fig

    @_reported
    def _refresh_dynamics(self) -> None:
        with self.lock:
            try:
                self._sweeps = self.model.sweep(self.dyn_var.value, int(self.dyn_steps.value))
            except CBKitError as exc:
                self._sweeps = None
                self.dyn_msg.content = f"**Not solved:** {html.escape(exc.one_line())}"
                return
        self.dyn_msg.content = (f"{self._sweeps['exact'].variable} from its lower to its upper limit, the others at "
                                "the sweep pose, every rate and acceleration 1 (the thesis' unity). Solid: thesis "
                                "formulation; dashed: exact. Hover for values."
                                + (" A mechanism: its spanning tree is swept, the loops cut open (as `cbkit sweep` "
                                   "does)." if self.model.robot.loops else ""))
        self._plot_dynamics()

    @_reported
    def _plot_dynamics(self) -> None:
        """One panel of the thesis' force or moment figure (or tau), both formulations."""
        import plotly.graph_objects as go

        sweeps = getattr(self, "_sweeps", None)
        if not sweeps:
            return
        r = sweeps["exact"].robot
        first = sweeps["exact"]
        x = np.rad2deg(first.values) if first.is_angle else first.values
        xl = f"{first.variable} [{'deg' if first.is_angle else 'm'}]"
        kind, comp = _PANELS[self.dyn_panel.value]
        from cbkit.sweep import sweep_figure_numbers

        number = dict(zip(("forces", "moments"), sweep_figure_numbers(r))).get(kind, "")
        fig = go.Figure()
        for f, dash in (("thesis", "solid"), ("exact", "dash")):
            if f not in sweeps:  # a floating base: the exact formulation only
                continue
            d = sweeps[f].dynamics
            if kind == "tau":
                series = [(v, d.tau[:, k]) for k, v in enumerate(r.velocity_names)]
            else:
                arr = getattr(d, kind)
                y = np.linalg.norm(arr, axis=-1) if comp is None else arr[..., comp]
                series = [(f"J{i + 1}", y[:, i]) for i in range(r.n)]
            for i, (label, y) in enumerate(series):
                fig.add_trace(go.Scatter(x=x, y=y, name=f"{label} {f}", legendgroup=label,
                                         line=dict(dash=dash, width=1.6, color=_JOINT_COLORS[i % len(_JOINT_COLORS)])))
        unit = {"forces": "N", "moments": "N m", "tau": "N m or N"}[kind]
        title = f"{self.dyn_panel.value} [{unit}]" + (f", thesis figure {number}" if number else "")
        fig.update_layout(title=title, xaxis_title=xl, margin=dict(l=50, r=10, t=50, b=40), hovermode="x unified",
                          legend=dict(orientation="h", y=-0.18))
        self.dyn_plot.figure = fig

    #: seconds between a change of the state and the engines' check of it (a drag's
    #: moves within it are checked once, at its end)
    VALIDATION_DELAY = 0.1

    def _validation_due(self) -> None:
        """Ask for the engines' check of the current state, on a thread of its own (so a
        slider's update never waits for the engines); a burst of moves is checked once."""
        if not (self.val_live.value and getattr(self, "_engines_ready", False)):
            return
        self._validation_wanted.set()
        if self._validation_thread is None:
            self._validation_thread = threading.Thread(target=self._validation_loop, daemon=True,
                                                       name="cbkit-app-validation")
            self._validation_thread.start()

    def _validation_loop(self) -> None:
        while True:
            self._validation_wanted.wait()
            time.sleep(self.VALIDATION_DELAY)
            self._validation_wanted.clear()
            self._checked_validation()

    @_reported
    def _checked_validation(self) -> None:
        self._refresh_validation()

    def _refresh_validation(self, force: bool = False) -> None:
        """The engines' check of the current state. The state is taken under the lock and
        checked outside it (loading a new robot in the engines takes seconds, which the
        sliders do not wait for); a check of a robot replaced meanwhile is not shown."""
        if not (force or self.val_live.value) or not getattr(self, "_engines_ready", False) or getattr(
                self, "_stopped", False):
            return
        with self.lock:
            state = self.model.state()
        try:
            c = self.model.cross_check(state=state)
        except CBKitError as exc:
            self.val_html.content = f"<p style='color:#c00'>{html.escape(exc.one_line())}</p>"
            return
        color = "#1a7f37" if c.agree else "#c00"
        parts = [f"<p id='cbkit-badge' data-agree='{str(c.agree).lower()}' style='background:{color};color:white;"
                 f"padding:4px 8px;border-radius:4px'>{html.escape(c.badge)}</p>"]
        names = list(c.tau)
        head = "".join(f"<th>{_name(n)}</th>" for n in names)
        r = state[0]
        rows = "".join(f"<tr><td>tau {_name(v)}</td>" + "".join(f"<td style='font-family:monospace'>{_fmt(c.tau[n][i])}</td>"
                                                          for n in names) + "</tr>"
                       for i, v in enumerate(r.variable_names))
        err = "".join(f"<tr><td>{_name(n)}</td><td>{e['tau']:.1e}</td><td>{e['mass_matrix']:.1e}</td></tr>"
                      for n, e in c.errors.items())
        parts.append(f"<table style='font-size:0.8em'><tr><th></th>{head}</tr>{rows}</table>")
        parts.append("<p style='font-size:0.8em;margin-top:6px'>error against cbkit (validation metric; tolerance "
                     f"{c.tolerance['tau']:g})</p><table style='font-size:0.8em'><tr><th>engine</th><th>tau</th>"
                     f"<th>M</th></tr>{err}</table>")
        parts += [f"<p style='font-size:0.8em'>{html.escape(n)}: not loaded ({html.escape(m)})</p>"
                  for n, m in c.refused.items()]
        if r.loops:
            parts.append("<p style='font-size:0.8em'>A mechanism: the engines check its spanning tree (the loops cut "
                         "open) at this assembled state; its closures are checked by <code>validation/loops_check.py"
                         "</code> (<code>cbkit validate</code>).</p>")
        with self.lock:
            if self.model.robot == state[0] and not getattr(self, "_stopped", False):
                self.val_html.content = "".join(parts)

    @_reported
    def load_engines(self) -> None:
        """Import the engines (seconds: Drake's import) on a model of their own, so the
        controls stay free meanwhile; then show the first check of the user's robot."""
        try:
            AppModel("cincinnati_t3").cross_check()
        except CBKitError:
            pass
        self._engines_ready = True
        self._refresh_validation(force=True)

    # ---------------------------------------------------------------- output
    @_reported
    def _write(self, what: str, target: str, replace: bool = False) -> None:
        with self.lock:
            try:
                if what == "save":
                    path = self.model.save(target, replace=replace)
                    msg = f"Wrote the robot file {path}."
                elif what == "urdf":
                    path = self.model.export_urdf(target, replace=replace)
                    msg = f"Wrote the URDF {path}."
                else:
                    files = self.model.write_outputs(target, self.dyn_var.value)
                    msg = f"Wrote {len(files)} files in {files[0].parent if files else target}."
            except ReplaceRefused as exc:
                self._ask_replace(what, target, exc)
                return
            except (CBKitError, OSError) as exc:
                # the user's path and the cause: never a temporary file's name (the OS error's filename)
                text = exc.one_line() if isinstance(exc, CBKitError) else f"{shown_name(target)[:200]}: {exc.strerror or 'error'}"
                self.out_msg.content = f"<span style='color:#c00'>**Not written:** {html.escape(text)}</span>"
                return
            self.out_msg.content = html.escape(shown_name(msg))

    def _ask_replace(self, what: str, target: str, exc: ReplaceRefused) -> None:
        gui = self.server.gui
        with gui.add_modal("Replace a file cbkit did not write?") as modal:
            gui.add_markdown(f"{_name(exc.path)} exists and was not written by cbkit. Replace it?")
            yes = gui.add_button("Replace", color="red")
            no = gui.add_button("Cancel")
            yes.on_click(lambda _: (modal.close(), self._write(what, target, replace=True)))
            no.on_click(lambda _: (modal.close(), setattr(self.out_msg, "content", "Not written (cancelled).")))


#: JavaScript for Playwright's ``page.evaluate``: records, in the page, the time from each
#: keydown or pointerdown to the next change of the readouts (``window.__lat``, ms) and to the start of
#: the animation frame after it (``window.__paint``, ms). The readouts and the 3-D view
#: arrive in one batch that the page applies in one frame (:meth:`App._update_live`), so
#: ``__paint`` is the moment that frame, the new view in it, has been handed to the
#: screen. The browser test and ``benchmarks/app_latency.py`` measure with it.
LATENCY_PROBE = """() => {
    window.__lat = []; window.__paint = []; window.__t0 = null;
    const seen = () => { const e = document.querySelector('#cbkit-readouts');
        return e ? JSON.parse(e.dataset.values).update : -1; };
    window.__last = seen();
    new MutationObserver(() => { const u = seen();
        if (u !== window.__last) { window.__last = u;
            if (window.__t0 !== null) { const t0 = window.__t0; window.__t0 = null;
                window.__lat.push(performance.now() - t0);
                requestAnimationFrame(() => window.__paint.push(performance.now() - t0)); } } })
        .observe(document.body, {subtree: true, childList: true, attributes: true, characterData: true});
    const start = () => { window.__t0 = performance.now(); };
    document.addEventListener('keydown', start, true);
    document.addEventListener('pointerdown', start, true);
}"""


def serve(robot: str | None = None, host: str = "127.0.0.1", port: int = 8080, open_browser: bool = True,
          ready=None, *, root=None, token: str | None = None, base_link: str | None = None,
          tip_link: str | None = None, floating: bool = False, interrupted=None) -> None:
    """Run the app until Ctrl-C (which stops the server and returns by KeyboardInterrupt).

    Parameters
    ----------
    robot : str, optional
        Bundled name, robot file or URDF to start with.
    ready : callable, optional
        Called with the :class:`App` once it serves (tests use it).
    interrupted : threading.Event, optional
        Set by the Ctrl-C handler (:func:`cbkit.app.run`): the loop then stops, by
        KeyboardInterrupt, even if the interrupt itself was swallowed on the way.
    """
    model = AppModel(robot, root=root, base_link=base_link, tip_link=tip_link, floating=floating)
    app = App(model, host=host, port=port, token=token)
    try:
        print(f"cbkit app: {shown_name(model.robot.name)} at {app.url} (Ctrl-C stops it)", flush=True)
        if open_browser:
            import webbrowser

            webbrowser.open(app.url)
        threading.Thread(target=app.load_engines, daemon=True).start()
        if ready is not None:
            ready(app)
        while interrupted is None or not interrupted.is_set():
            time.sleep(0.2)
        raise KeyboardInterrupt  # a Ctrl-C that a library swallowed while the app started
    finally:
        app.stop()
