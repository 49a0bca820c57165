"""Meshcat viewer: a thin layer over Pinocchio's ``MeshcatVisualizer`` that makes the motion readable.

Imported lazily (``crusher_pin.view.viewer``), so nothing else needs meshcat or a
browser. The closed chain is shown by re-closing every leg on each mantle pose,
so the legs stay attached in every frame. What it adds for a person:

- a camera framed on the machine, with presets (:data:`CAMERAS`);
- ``exaggerate = N`` with ``about = "error"``: every pose is drawn as X_d + N·(X − X_d), the
  gyration true to scale and the tracking error magnified (the page says "error × N"); with
  ``about = "centre"``: centre + N·(X − centre) (the centre is the reference's mean pose), the
  whole motion magnified ("motion × N"). ``about = "auto"`` (the default) takes "error" when
  the run's position errors stay below a millimetre after the start-up, else "centre". Legs
  are re-closed on the drawn pose; a drawn pose outside the workspace is reported
  (:attr:`CrusherViewer.warning`);
- a translucent green ghost of the desired pose and the mantle apex's desired (green)
  and actual (red) paths, drawn in front of the translucent concave;
- each actuator cylinder coloured by its force, or on real drives by the drive's state (the
  piston chamber's pressure over tank … supply, the motor's current over ± its peak:
  :func:`leg_colouring`; the legend is in the side panel);
- in error mode, the run drawn from the end of its start-up on (:func:`start_up_end`, or
  ``t_from``), so that the steady error is what one sees; about the centre, the whole run;
- a run's events (docs/faults.md) on the error plot's timeline (onset dashed, detection solid)
  and listed beside it, a faulty leg red from its detection;
- for a run with the material bed (``crushing``), the chamber in sectors coloured by the
  bed's pressure (white: none, dark red: the run's highest);
- animations that loop with their controls open, showing the time; the HTML export
  has the run's tracking-error plot beside the 3-D view and needs no server.
"""

from __future__ import annotations

import base64
import contextlib
import html
import io as _io
import math
from pathlib import Path

import numpy as np

from .. import io
from ..errors import ConfigurationError
from ..machine.model import Crusher, load
from ..machine.rotations import rpy_matrix
from ..sim.result import SimulationResult
from .meshcat_backend import LocalServer, RecordingWindow

GHOST = "crusher/ghost_mantle"
PATH_ACTUAL = "crusher/path/actual"
PATH_DESIRED = "crusher/path/desired"
PRESSURE = "crusher/pressure"  # the chamber's sectors, coloured by the bed's pressure
PRESSURE_SECTORS = 24
PRESSURE_MAP = "Reds"
#: camera presets: direction from the target to the camera (base axes) and distance [m]
CAMERAS = {"iso": ((1.0, -0.9, 0.75), 1.05), "side": ((1.0, 0.0, 0.12), 1.0),
           "top": ((0.0, -0.02, 1.0), 1.15)}
TARGET = (0.0, 0.0, 0.3)  # [m] the point the camera looks at (mid-height of the machine)
FORCE_MAP = "cool"  # matplotlib colormap of the actuator forces (cyan → magenta)
COLORS = {"base_0": (0.25, 0.27, 0.3, 1.0), "base_1": (0.45, 0.55, 0.7, 0.3),
          "rod": (0.82, 0.82, 0.82, 1.0)}
GHOST_COLOR, ACTUAL_COLOR, DESIRED_COLOR = 0x33CC66, 0xCC2222, 0x22AA44


def _pose_matrix(X: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rpy_matrix(X[3:]), X[:3]
    return T


def _rgb(color) -> list[float]:
    return [float(c) for c in color]


class CrusherViewer:
    """Show and animate the crusher in Meshcat.

    ``server=True`` starts a Meshcat server bound to ``host`` (its page is
    :attr:`url`; :meth:`close` ends it); ``server=False`` records the scene for
    :meth:`export_html` only. ``zmq_url`` connects to a server already running.
    ``camera`` is a preset of :data:`CAMERAS`.
    """

    def __init__(self, crusher: Crusher | None = None, *, server: bool = True,
                 host: str = "127.0.0.1", zmq_url: str | None = None, camera: str = "iso",
                 open: bool = False) -> None:
        import meshcat
        from pinocchio.visualize import MeshcatVisualizer

        if camera not in CAMERAS:
            raise ConfigurationError(f"unknown camera {camera!r} (choose from "
                                     f"{', '.join(CAMERAS)})")
        self.crusher = crusher or load()
        c = self.crusher
        if c.visual_model is None:
            raise ConfigurationError("the crusher was loaded without visuals (with_visuals=False)")
        self.server = None
        if zmq_url is None and server:
            self.server = LocalServer(host)
            zmq_url = self.server.zmq_url
        with contextlib.redirect_stdout(_io.StringIO()):  # meshcat prints its URL: we do once
            self.viewer = (meshcat.Visualizer(zmq_url=zmq_url) if zmq_url is not None
                           else meshcat.Visualizer(window=RecordingWindow()))
        self.viz = MeshcatVisualizer(c.model, None, c.visual_model)
        self.viz.initViewer(viewer=self.viewer, open=False)
        self.viz.loadViewerModel(rootNodeName="crusher")
        self._nodes = {g.name: self.viz.getViewerNodeName(g, self._visual_type())
                       for g in c.visual_model.geometryObjects}
        self._style()
        self.camera = camera
        self.set_camera(camera)
        self.centre = c.params.home_pose.copy()
        self.exaggerate = 1.0
        self.about = "centre"  # what the exaggeration magnifies (prepare sets it)
        self.t_from = 0.0  # [s] the run is drawn from this time on (prepare sets it)
        self.warning: str | None = None  # drawn poses outside the workspace (prepare)
        self.side = self.script = ""  # the live page's side panel (animate)
        if open and self.url:
            import webbrowser

            webbrowser.open(self.url, new=2)
        self.show(c.params.home_pose)

    @staticmethod
    def _visual_type():
        import pinocchio as pin

        return pin.GeometryType.VISUAL

    @property
    def url(self) -> str | None:
        """The page of the live server (None when recording for HTML only)."""
        return self.server.web_url if self.server else (
            None if isinstance(self.viewer.window, RecordingWindow) else self.viewer.url())

    def close(self) -> None:
        """End the server this viewer started (if any)."""
        if self.server is not None:
            self.server.close()
            self.server = None

    def __enter__(self) -> CrusherViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the scene ------------------------------------------------------------------------
    def _style(self) -> None:
        """Colours a person can tell apart on a white background, the concave not hiding what
        is inside it, the ghost and the paths."""
        import meshcat.geometry as g

        v = self.viewer
        v["/Background"].set_property("visible", False)  # white
        v["/Grid"].set_property("visible", False)
        v["/Axes"].set_property("visible", False)
        for name, node in self._nodes.items():
            if name in COLORS:
                v[node].set_property("color", _rgb(COLORS[name]))
            elif name.endswith("rod_0"):
                v[node].set_property("color", _rgb(COLORS["rod"]))
        concave = next(o for o in self.crusher.visual_model.geometryObjects if o.name == "base_1")
        v[self._nodes["base_1"]].set_object(
            g.ObjMeshGeometry.from_file(concave.meshPath),
            g.MeshLambertMaterial(color=0x7388B3, opacity=0.3, transparent=True,
                                  depthWrite=False))
        mesh = Path(self.crusher.chain.path).parent / "meshes" / "mantle.obj"
        v[GHOST].set_object(g.ObjMeshGeometry.from_file(str(mesh)),
                            g.MeshBasicMaterial(color=GHOST_COLOR, wireframe=True, opacity=0.9,
                                                transparent=True, depthWrite=False))
        v[GHOST].set_property("visible", False)

    def set_camera(self, preset: str) -> None:
        """Frame the machine from a preset of :data:`CAMERAS` (iso, side, top)."""
        import meshcat.transformations as tf

        if preset not in CAMERAS:
            raise ConfigurationError(f"unknown camera {preset!r} (choose from "
                                     f"{', '.join(CAMERAS)})")
        direction, distance = CAMERAS[preset]
        d = np.array(direction) / np.linalg.norm(direction) * distance
        self.viewer["/Cameras/default"].set_transform(tf.translation_matrix(TARGET))
        # the camera object lives in Meshcat's y-up frame: base (x, y, z) is (x, z, -y) there
        self.viewer["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(d[0]), float(d[2]), float(-d[1])])
        self.camera = preset

    def _shown(self, X: np.ndarray, X_d: np.ndarray | None = None) -> np.ndarray:
        """The pose drawn for X (and its desired pose X_d): X_d + N·(X − X_d) about the error,
        centre + N·(X − centre) about the centre (the error mode without X_d draws X)."""
        X = np.asarray(X, dtype=float)
        if self.about == "error":
            return X if X_d is None else X_d + self.exaggerate * (X - np.asarray(X_d, float))
        return self.centre + self.exaggerate * (X - self.centre)

    def _shown_desired(self, X_d: np.ndarray) -> np.ndarray:
        """The desired pose as drawn: true to scale about the error, magnified about the
        centre."""
        return np.asarray(X_d, dtype=float) if self.about == "error" else self._shown(X_d)

    def node_transforms(self, X: np.ndarray, X_d: np.ndarray | None = None
                        ) -> dict[str, np.ndarray]:
        """Homogeneous transforms of every visual node for mantle pose X (desired X_d) as
        drawn (legs re-closed on the drawn pose; no workspace limits apply to a picture)."""
        import pinocchio as pin
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

        c, viz = self.crusher, self.viz
        Xs = self._shown(X, X_d)
        q = c.tree_state(Xs[:3], rpy_matrix(Xs[3:]))[0]
        pin.forwardKinematics(c.model, viz.data, q)
        pin.updateGeometryPlacements(c.model, viz.data, c.visual_model, viz.visual_data)
        out = {}
        for k, geom in enumerate(c.visual_model.geometryObjects):
            out[self._nodes[geom.name]] = applyScalingOnHomegeneousTransform(
                viz.visual_data.oMg[k].homogeneous, geom.meshScale)
        return out

    def _force_colors(self, tau: np.ndarray, lo: float, hi: float) -> np.ndarray:
        """(6, 3) RGB of the six forces on the force colormap over [lo, hi] N."""
        import matplotlib

        cmap = matplotlib.colormaps[FORCE_MAP]
        span = max(hi - lo, 1e-9)
        return np.array([cmap(float(np.clip((f - lo) / span, 0, 1)))[:3] for f in tau])

    def show(self, X: np.ndarray, X_desired: np.ndarray | None = None,
             forces: np.ndarray | None = None, force_range: tuple[float, float] | None = None
             ) -> None:
        """Place the crusher at pose X [m, rad] (drawn exaggerated, see :attr:`exaggerate`);
        the ghost at X_desired; the cylinders coloured by ``forces`` [N] over ``force_range``."""
        X = np.asarray(X, dtype=float)
        self.crusher.check_workspace(X)
        for node, T in self.node_transforms(X, X_desired).items():
            self.viewer[node].set_transform(T)
        if X_desired is not None:
            self.viewer[GHOST].set_property("visible", True)
            self.viewer[GHOST].set_transform(_pose_matrix(self._shown_desired(X_desired)))
        if forces is not None:
            lo, hi = force_range or (float(np.min(forces)), float(np.max(forces)))
            for i, rgb in enumerate(self._force_colors(forces, lo, hi)):
                self.viewer[self._nodes[f"leg{i + 1}_cylinder_0"]].set_property(
                    "color", [*map(float, rgb), 1.0])

    # -- the material bed's pressure ------------------------------------------------------------
    def pressure_field(self, result: SimulationResult) -> np.ndarray | None:
        """(N, PRESSURE_SECTORS) largest bed pressure [Pa] in each azimuth sector of the chamber
        at every recorded sample, or None for a run without a material bed."""
        if result.material_load is None or not np.any(result.material_load):
            return None
        from ..control.trajectory import PrecessionTrajectory
        from ..loads import MaterialLoad

        m, p = result.meta, self.crusher.params
        traj = PrecessionTrajectory(m["d"], m["theta"], m["omega"], params=p)
        bed = MaterialLoad.for_trajectory(p.chamber, p.bed, traj, m.get("material_scale") or 1.0)
        ch = p.chamber
        out = np.zeros((len(result.t), PRESSURE_SECTORS))
        for k in range(len(result.t)):
            pts, _, _ = ch.surface(result.X[k])
            pres = bed.pressures(result.X[k], result.Xd[k]) * bed.feed(float(result.t[k]))
            az = np.arctan2(pts[..., 1], pts[..., 0]) % (2 * np.pi)
            sector = (az / (2 * np.pi) * PRESSURE_SECTORS).astype(int) % PRESSURE_SECTORS
            np.maximum.at(out[k], sector.ravel(), pres.ravel())
        return out

    def _pressure_sectors(self) -> None:
        """The chamber's inner face from its bottom to the fill level, in sectors just inside
        the concave liner (their colour is the pressure)."""
        import meshcat.geometry as g

        p = self.crusher.params
        prof = np.asarray(p.concave_profile)
        z = np.linspace(prof[0, 0], min(p.fill_height, prof[-1, 0]), 6)
        r = np.interp(z, prof[:, 0], prof[:, 1]) - 0.002
        for k in range(PRESSURE_SECTORS):
            a = np.linspace(2 * np.pi * k / PRESSURE_SECTORS, 2 * np.pi * (k + 1) / PRESSURE_SECTORS,
                            4)
            verts = np.array([[ri * np.cos(ai), ri * np.sin(ai), zi]
                              for zi, ri in zip(z, r) for ai in a], dtype=np.float32)
            faces = []
            for i in range(len(z) - 1):
                for j in range(len(a) - 1):
                    v0 = i * len(a) + j
                    faces += [[v0, v0 + 1, v0 + len(a)], [v0 + 1, v0 + len(a) + 1, v0 + len(a)]]
            self.viewer[f"{PRESSURE}/s{k}"].set_object(
                g.TriangularMeshGeometry(verts, np.array(faces, dtype=np.uint32)),
                g.MeshLambertMaterial(color=0xFFFFFF, opacity=0.85, transparent=True,
                                      side=2, depthWrite=False))

    @staticmethod
    def _pressure_colors(values: np.ndarray, top: float) -> np.ndarray:
        """RGB of sector pressures [Pa] on the pressure colormap over [0, top]."""
        import matplotlib

        cmap = matplotlib.colormaps[PRESSURE_MAP]
        return np.array([cmap(float(np.clip(v / max(top, 1e-9), 0, 1)))[:3] for v in values])

    def show_pressure(self, sectors: np.ndarray, top: float) -> None:
        """Colour the chamber's sectors by their pressures [Pa] (live)."""
        for k, rgb in enumerate(self._pressure_colors(sectors, top)):
            self.viewer[f"{PRESSURE}/s{k}"].set_property("color", [*map(float, rgb), 0.85])

    def _apex(self, Xs: np.ndarray) -> np.ndarray:
        """(N, 3) positions of the mantle apex for drawn poses Xs."""
        top = np.array([0.0, 0.0, self.crusher.params.mantle_profile[-1][0]])
        return Xs[:, :3] + (rpy_matrix(Xs[:, 3:]) @ top)

    def trace(self, result: SimulationResult) -> None:
        """Draw the mantle apex's actual (red) and desired (green) paths from :attr:`t_from`
        on, always in front."""
        import meshcat.geometry as g

        late = result.t >= self.t_from
        X, X_d = result.X[late], result.X_d[late]
        for name, Xs, color in ((PATH_ACTUAL, self._shown(X, X_d), ACTUAL_COLOR),
                                (PATH_DESIRED, self._shown_desired(X_d), DESIRED_COLOR)):
            pts = np.ascontiguousarray(self._apex(Xs).T, dtype=np.float32)
            self.viewer[name].set_object(g.Line(g.PointsGeometry(pts),
                                                g.LineBasicMaterial(color=color, linewidth=2,
                                                                    depthTest=False)))

    def prepare(self, result: SimulationResult, exaggerate: float = 1.0, about: str = "auto",
                t_from: float | None = None) -> tuple[float, float]:
        """Set the centre (the reference's mean pose), the exaggeration, what it is about
        (``about``: "error", "centre" or "auto", see the module docstring), the time the
        drawing starts (``t_from`` [s]; None: :func:`start_up_end` in error mode, the start
        about the centre) and the traces; return the range of the cylinders' colours
        (:func:`leg_colouring`: the forces' 1st to 99th percentile of the drawn span [N], or a
        real drive's shown state over its limits). Sets :attr:`warning` when drawn poses
        leave the workspace."""
        check_exaggeration(exaggerate)
        self.centre = result.X_d.mean(axis=0)
        self.exaggerate = float(exaggerate)
        self.about = resolve_about(about, result, self.exaggerate)
        self.t_from = check_t_from(t_from, result) if t_from is not None else (
            start_up_end(result) if self.about == "error" else float(result.t[0]))
        self.trace(result)
        late = result.t >= self.t_from
        drawn = self._shown(result.X[late], result.X_d[late])[:: max(1, int(late.sum()) // 400)]
        outside = sum(not self.crusher.in_workspace(x) for x in drawn)
        self.warning = None if not outside else (
            f"{outside} of {len(drawn)} sampled poses as drawn (× {self.exaggerate:g} about "
            f"the {self.about}) lie outside the workspace: the picture is not a pose the "
            f"machine can take" + (" (try --about error)" if self.about == "centre" else
                                   " (try a smaller --exaggerate)"))
        self.legs = leg_colouring(result, late)
        return self.legs[1], self.legs[2]

    def _frames(self, result: SimulationResult, fps: float, speed: float) -> np.ndarray:
        if not (np.isfinite(fps) and fps > 0 and np.isfinite(speed) and speed > 0):
            raise ConfigurationError(f"fps = {fps!r} and speed = {speed!r} must be > 0")
        n = int(np.floor((result.t[-1] - self.t_from) * fps / speed)) + 1
        times = self.t_from + np.arange(n) * speed / fps
        return np.searchsorted(result.t, times - 1e-12).clip(0, len(result.t) - 1)

    def _animation(self, result: SimulationResult, speed: float, fps: float, ghost: bool,
                   lo: float, hi: float):
        """The looping Meshcat animation of a prepared result and the top of its pressure
        scale (None without a bed): one frame per 1/fps s of the page at ``speed``."""
        import meshcat.animation

        frames = self._frames(result, fps, speed)
        anim = meshcat.animation.Animation(default_framerate=fps)
        self.viewer[GHOST].set_property("visible", bool(ghost))
        pressure = self.pressure_field(result)
        top = None
        if pressure is not None:
            self._pressure_sectors()
            top = float(np.percentile(pressure, 99.5))
        for k, i in enumerate(frames):
            with anim.at_frame(self.viewer, k) as frame:
                for node, T in self.node_transforms(result.X[i], result.X_d[i]).items():
                    frame[node].set_transform(T)
                if ghost:
                    frame[GHOST].set_transform(_pose_matrix(self._shown_desired(result.X_d[i])))
                colours = self._force_colors(self.legs[0][i], lo, hi)
                for j, t_seen in faulty_legs(result):
                    if result.t[i] >= t_seen:
                        colours[j] = FAULTY_LEG
                for j, rgb in enumerate(colours):
                    # the mesh is the node's "<object>" child (Meshcat keeps the node a group)
                    frame[self._nodes[f"leg{j + 1}_cylinder_0"] + "/<object>"].set_property(
                        "material.color", "color", [*map(float, rgb)])
                if pressure is not None:
                    for j, rgb in enumerate(self._pressure_colors(pressure[i], top)):
                        frame[f"{PRESSURE}/s{j}/<object>"].set_property(
                            "material.color", "color", [*map(float, rgb)])
        return anim, top

    def animate(self, result: SimulationResult, speed: float = 1.0, fps: float = 30.0,
                ghost: bool = True, exaggerate: float = 1.0, about: str = "auto",
                t_from: float | None = None) -> None:
        """Play a result in the live page at ``speed`` × real time, looping: the animation is
        handed to the Meshcat server, which plays it in every page, also ones opened later,
        and :meth:`page` (``/crusher`` of the live server) shows it with the side panel."""
        lo, hi = self.prepare(result, exaggerate, about=about, t_from=t_from)
        anim, top = self._animation(result, speed, fps, ghost, lo, hi)
        self.viewer.set_animation(anim, play=True, repetitions=1e9)
        self.side = _side_panel(result, self.exaggerate, lo, hi, top, self.about, self.t_from,
                                self.legs[3])
        self.script = _page_script(self.t_from, speed)
        if self.server is not None:
            self.server.write_page(self.side, self.script)

    def export_html(self, result: SimulationResult, path: str | Path, speed: float = 1.0,
                    fps: float = 30.0, ghost: bool = True, exaggerate: float = 1.0,
                    legs: bool = True, about: str = "auto", t_from: float | None = None) -> Path:
        """Write a self-contained HTML page: the looping animation (controls closed, the time
        shown, "error × N" or "motion × N"), the force legend and the run's tracking-error
        plot. Needs no server. ``legs=False`` hides the legs (a negative control for tests)."""
        lo, hi = self.prepare(result, exaggerate, about=about, t_from=t_from)
        anim, top = self._animation(result, speed, fps, ghost, lo, hi)
        if not legs:
            for name, node in self._nodes.items():
                if name.startswith("leg"):
                    self.viewer[node].set_property("visible", False)
        self.viewer.set_animation(anim, play=True, repetitions=1e9)
        window = self.viewer.window
        if not isinstance(window, RecordingWindow):  # a live viewer: record the same scene
            raise ConfigurationError("export_html needs a viewer made with server=False")
        page = window.html(side=_side_panel(result, self.exaggerate, lo, hi, top, self.about,
                                            self.t_from, self.legs[3]),
                           script=_page_script(self.t_from, speed))
        return io.write_text(path, page)


ABOUT = ("auto", "error", "centre")
ERROR_MODE_LIMIT = 1e-3  # [m] "auto" magnifies the error when every position error is below


def resolve_about(about: str, result: SimulationResult, exaggerate: float) -> str:
    """What an exaggeration magnifies: "error" or "centre" ("auto": the error when the run's
    position errors stay below ERROR_MODE_LIMIT after the start-up, t >= 1 s or the second
    half of a shorter run, else the whole motion)."""
    if about not in ABOUT:
        raise ConfigurationError(f"about = {about!r}: choose from {', '.join(ABOUT)}")
    if about != "auto":
        return about
    late = result.t >= start_up_end(result)
    small = float(np.abs(result.error[late, :3]).max()) < ERROR_MODE_LIMIT
    return "error" if small and exaggerate > 1 else "centre"


def start_up_end(result: SimulationResult) -> float:
    """[s] where a run's start-up is taken to end: 1 s after its start (the paper's metrics
    start there), or the middle of a shorter run."""
    t = result.t
    return float(min(t[0] + 1.0, 0.5 * (t[0] + t[-1])))


def check_t_from(t_from: float, result: SimulationResult) -> float:
    """[s] a time to draw from: a number inside the run, before its last sample."""
    t = result.t
    if isinstance(t_from, bool) or not isinstance(t_from, (int, float)) or not (
            math.isfinite(t_from) and t[0] <= t_from < t[-1]):
        raise ConfigurationError(f"t_from = {t_from!r} s must lie in the run, [{t[0]:g}, "
                                 f"{t[-1]:g}) s")
    return float(t_from)


MAX_EXAGGERATION = 1e4  # beyond, a micrometre error is drawn tens of metres long


def check_exaggeration(exaggerate: float) -> float:
    """The motion magnification: a number in [1, MAX_EXAGGERATION]."""
    if isinstance(exaggerate, bool) or not isinstance(exaggerate, (int, float)) or not (
            math.isfinite(exaggerate) and 1 <= exaggerate <= MAX_EXAGGERATION):
        raise ConfigurationError(f"exaggerate = {exaggerate!r} must be a number in [1, "
                                 f"{MAX_EXAGGERATION:g}]")
    return float(exaggerate)


def legend_png(lo: float, hi: float, unit: str = "N", scale: float = 1.0) -> bytes:
    """A small PNG colour bar over [lo, hi] (SI), its axis in ``unit`` (the SI value × ``scale``):
    the actuator forces [N] by default, or a real drive's shown state."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(3.2, 0.8), dpi=200)
    ax.imshow(np.linspace(0, 1, 256)[None, :], aspect="auto", cmap=FORCE_MAP,
              extent=(scale * lo, scale * hi, 0, 1))
    ax.set_yticks([])
    ax.set_xlabel("actuator force [N]" if unit == "N" else f"[{unit}]", fontsize=8)
    ax.tick_params(labelsize=7)
    fig.tight_layout(pad=0.2)
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", transparent=True)
    plt.close(fig)
    return buf.getvalue()


def _png_data(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode()


def leg_colouring(result: SimulationResult, late: np.ndarray | None = None):
    """What colours the cylinders: (values (N, 6), lo, hi, drive) — the actuator forces [N]
    over the 1st to 99th percentile of the samples ``late`` (so a transient does not wash out
    the rest), or, for a run on real drives, the drive's shown state (the piston chamber's
    pressure [Pa] over tank … supply, the motor's current [A] over ± its peak:
    ``meta["drive"]["shown"]``) over its limits; ``drive`` that record (None: forces)."""
    shown = result.meta.get("drive", {}).get("shown") if isinstance(
        result.meta.get("drive"), dict) else None
    if shown and result.drive_states and shown.get("state") in result.drive_states:
        return (result.drive_states[shown["state"]], float(shown["low"]),
                float(shown["high"]), shown)
    late = np.ones(len(result.t), dtype=bool) if late is None else late
    lo, hi = (float(x) for x in np.percentile(result.tau[late], [1, 99]))
    return result.tau, lo, hi, None


def _side_panel(result: SimulationResult, exaggerate: float, lo: float, hi: float,
                pressure_top: float | None = None, about: str = "centre",
                t_from: float | None = None, drive: dict | None = None) -> str:
    """The HTML beside the 3-D view: what is shown, the legends and the tracking errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    css = result.css  # a run with a material bed: its closed-side setting too
    fig, axes = plt.subplots(2 if css is None else 3, 1,
                             figsize=(4.0, 4.4 if css is None else 6.0), sharex=True)
    if css is not None:
        ax = axes[2]
        ax.plot(result.t, 1e6 * (css[:, 0] - css[:, 1]), lw=0.8, color="tab:purple")
        ax.set_ylabel("CSS − CSS_d [µm]")
        ax.grid(alpha=0.3)
    for ax, cols, unit, names in ((axes[0], slice(0, 3), "µm", ("x", "y", "z")),
                                  (axes[1], slice(3, 6), "µrad", ("α", "β", "γ"))):
        e = np.abs(result.error[:, cols]) * 1e6
        for k, name in enumerate(names):
            ax.semilogy(result.t, np.maximum(e[:, k], 1e-6), lw=0.8, label=f"|e_{name}|")
        ax.set_ylabel(f"[{unit}]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, ncol=3, loc="lower center", bbox_to_anchor=(0.5, 1.0),
                  frameon=False)  # above the axes: it covers no curve
    for e in result.events:  # the events on the timeline: onset dashed, detection solid
        for ax in axes:
            if e.get("time") is not None:
                ax.axvline(e["time"], color="tab:red", lw=0.8, ls="--")
            if e.get("detected_at") is not None:
                ax.axvline(e["detected_at"], color="tab:red", lw=0.8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("tracking error |X − X_d|", fontsize=10)
    fig.tight_layout()
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    meta = result.meta
    m = result.metrics()
    return (f"<h3 style='margin:4px 0'>{meta.get('controller', '')} / "
            f"{meta.get('scenario', '')}</h3>"
            f"<div id='motion' style='font-size:20px;color:#c22'>"
            + (f"error × {exaggerate:g} (the gyration true to scale)" if about == "error"
               else f"motion × {exaggerate:g}") + "</div>"
            "<div id='time' style='font-size:18px'>t = 0.00 s</div>"
            + ("" if t_from is None or t_from <= result.t[0] else
               f"<div id='from' style='font-size:12px'>drawn from t = {t_from:.2f} s on (after "
               f"the start-up; <code>--from</code> to change)</div>")
            +
            "<p style='font-size:12px'>mantle orange, desired pose green wireframe; apex paths: "
            "actual <span style='color:#c22'>red</span>, desired "
            "<span style='color:#2a4'>green</span>; cylinders coloured by "
            + ("force</p>" if drive is None else f"the {meta['drive'].get('name', '')} drive's "
               f"state</p>") + _legs_legend(result, lo, hi, drive)
            + ("" if pressure_top is None else
               "<p id='pressure' style='font-size:12px'>chamber sectors coloured by the material "
               f"bed's pressure: white none, dark red {pressure_top / 1e3:.3g} kPa</p>")
            + f"<p style='font-size:12px'>RMS error for t ≥ 1 s: z {_length(m['z']['rms'])}, "
            f"α {_angle(m['alpha']['rms'])}</p>"
            + ("" if css is None else
               f"<p id='css' style='font-size:12px'>closed-side setting (the smallest discharge "
               f"gap) {1e3 * m['css']['reference']:.2f} mm by the reference; the run's deviation "
               f"for t ≥ 1 s: RMS {_length(m['css']['rms'])}, max {_length(m['css']['max'])}"
               f"</p>")
            + _events_html(result)
            + f"<img alt='tracking error' src='{_png_data(buf.getvalue())}' width='400'>")


def _events_html(result: SimulationResult) -> str:
    """The side panel's list of a run's events (docs/faults.md); empty for a clean run."""
    if not result.events:
        return ""
    from ..sim.events import describe

    items = [f"<li>{html.escape(describe(e))}</li>" for e in result.events]
    return ("<div id='events' style='font-size:12px'>events (red lines: onset dashed, "
            "detection solid; a faulty leg red from its detection):<ul>" + "".join(items)
            + "</ul></div>")


FAULTY_LEG = (1.0, 0.0, 0.0)  # the colour of a leg from its fault's detection


def faulty_legs(result: SimulationResult) -> list[tuple[int, float]]:
    """(leg index 0..5, detection time [s]) of each detected leg or encoder fault."""
    return [(int(e["leg"]) - 1, float(e["detected_at"])) for e in result.events
            if e.get("leg") is not None and e.get("detected_at") is not None]


def _legs_legend(result: SimulationResult, lo: float, hi: float, drive: dict | None) -> str:
    """The side panel's legend of the cylinders' colours (:func:`leg_colouring`)."""
    if drive is None:
        return ("<div style='font-size:12px'>actuator force [N], cylinder colours "
                f"({lo:.0f} … {hi:.0f} N, the drawn span's 1st–99th percentile; the whole run's "
                f"forces, {result.tau.min():.0f} … {result.tau.max():.0f} N, are clipped):</div>"
                f"<img alt='force legend' src='{_png_data(legend_png(lo, hi))}' width='320'>")
    v = result.drive_states[drive["state"]]
    bar = drive["state"].endswith("_pa")
    k, unit = (1e-5, "bar") if bar else (1.0, "A" if drive["state"].endswith("_a") else "")
    return (f"<div id='drive' style='font-size:12px'>{drive['label']}, cylinder colours over "
            f"{k * lo:.4g} … {k * hi:.4g} {unit}; the whole run's {k * v.min():.4g} … "
            f"{k * v.max():.4g} {unit}:</div>"
            f"<img alt='drive legend' src='{_png_data(legend_png(lo, hi, unit, k))}' "
            f"width='320'>")


def _length(v: float) -> str:
    """A length [m] in the unit that reads: µm below a millimetre, mm below a metre."""
    a = abs(v)
    return f"{1e6 * v:.3g} µm" if a < 1e-3 else f"{1e3 * v:.3g} mm" if a < 1 else f"{v:.3g} m"


def _angle(v: float) -> str:
    """An angle [rad] in µrad below a milliradian, else mrad."""
    return f"{1e6 * v:.3g} µrad" if abs(v) < 1e-3 else f"{1e3 * v:.3g} mrad"


def _page_script(t0: float, speed: float) -> str:
    """Start Meshcat's control panel closed (open, it covers the right of the scene), show the
    simulated time, and honour ?t=SECONDS (seek and pause there, the slider with it: for
    screenshots)."""
    return f"""
(function () {{
  const t0 = {t0!r}, speed = {speed!r};
  function action() {{ return viewer.animator && viewer.animator.actions.length
                       ? viewer.animator.actions[0] : null; }}
  function tick() {{
    const a = action();
    if (a) {{
      const clip = a.getClip().duration;
      const t = clip > 0 ? (a.time % clip) : a.time;
      document.getElementById("time").textContent = "t = " + (t0 + t * speed).toFixed(2) + " s";
    }}
    requestAnimationFrame(tick);
  }}
  const want = new URLSearchParams(window.location.search).get("t");
  function settle() {{
    const a = action();
    if (!a) {{ setTimeout(settle, 50); return; }}
    if (viewer.gui) {{ viewer.gui.close(); }}  // closed: it would cover the concave
    if (want !== null) {{
      viewer.animator.seek((parseFloat(want) - t0) / speed);
      viewer.animator.pause();
      const f = viewer.animator.folder;  // the slider's time box follows the seek
      if (f && f.__controllers) {{ f.__controllers.forEach(c => c.updateDisplay()); }}
    }}
  }}
  settle();
  tick();
}})();
"""
