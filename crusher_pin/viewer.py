"""Meshcat viewer: a thin layer over Pinocchio's ``MeshcatVisualizer``.

Imported lazily (``crusher_pin.viewer``), so nothing else needs meshcat or a
browser. The closed chain is shown by assembling the whole tree for each
mantle pose, so every leg stays attached to the mantle in every frame; the
desired pose is drawn as a translucent ghost mantle and the mantle's path is
traced.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import io
from .errors import ConfigurationError
from .model import Crusher, load
from .result import SimulationResult
from .rotations import rpy_matrix

GHOST = "crusher/ghost_mantle"
PATH_ACTUAL = "crusher/path/actual"
PATH_DESIRED = "crusher/path/desired"


def _pose_matrix(X: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rpy_matrix(X[3:]), X[:3]
    return T


class CrusherViewer:
    """Show and animate the crusher in Meshcat.

    ``zmq_url`` connects to a running meshcat-server; by default a new server
    is started on localhost (its page is :attr:`url`).
    """

    def __init__(self, crusher: Crusher | None = None, zmq_url: str | None = None,
                 open: bool = False) -> None:
        import meshcat
        from pinocchio.visualize import MeshcatVisualizer

        self.crusher = crusher or load()
        c = self.crusher
        if c.visual_model is None:
            raise ConfigurationError("the crusher was loaded without visuals (with_visuals=False)")
        self.viewer = meshcat.Visualizer(zmq_url=zmq_url)
        self.viz = MeshcatVisualizer(c.model, None, c.visual_model)
        self.viz.initViewer(viewer=self.viewer, open=open)
        self.viz.loadViewerModel(rootNodeName="crusher")
        self._add_ghost()
        self.viewer["/Cameras/default"].set_transform(
            meshcat.transformations.translation_matrix([0.0, 0.0, 0.25]))
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", [1.1, 0.5, 0.9])
        self.viewer["/Grid"].set_property("visible", False)
        self.show(c.params.home_pose)

    @property
    def url(self) -> str:
        """The page of the Meshcat server."""
        return self.viewer.url()

    def _add_ghost(self) -> None:
        import meshcat.geometry as g

        mesh = Path(self.crusher.chain.path).parent / "meshes" / "mantle.obj"
        self.viewer[GHOST].set_object(
            g.ObjMeshGeometry.from_file(str(mesh)),
            g.MeshLambertMaterial(color=0x33CC66, opacity=0.35, transparent=True))
        self.viewer[GHOST].set_property("visible", False)

    def node_transforms(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Homogeneous transforms of every visual node for mantle pose X (legs closed)."""
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

        c, viz = self.crusher, self.viz
        q = c.configuration(X)
        pin.forwardKinematics(c.model, viz.data, q)
        pin.updateGeometryPlacements(c.model, viz.data, c.visual_model, viz.visual_data)
        out = {}
        for k, geom in enumerate(c.visual_model.geometryObjects):
            T = viz.visual_data.oMg[k].homogeneous
            out[viz.getViewerNodeName(geom, pin.GeometryType.VISUAL)] = \
                applyScalingOnHomegeneousTransform(T, geom.meshScale)
        return out

    def show(self, X: np.ndarray, X_desired: np.ndarray | None = None) -> None:
        """Place the crusher at pose X [m, rad]; optionally the ghost at X_desired."""
        self.viz.display(self.crusher.configuration(X))
        if X_desired is not None:
            self.viewer[GHOST].set_property("visible", True)
            self.viewer[GHOST].set_transform(_pose_matrix(np.asarray(X_desired, float)))

    def trace(self, result: SimulationResult) -> None:
        """Draw the mantle's actual (orange) and desired (green) paths of O1."""
        import meshcat.geometry as g

        for name, X, color in ((PATH_ACTUAL, result.X, 0xDD6622), (PATH_DESIRED, result.X_d,
                                                                     0x33CC66)):
            pts = np.ascontiguousarray(X[:, :3].T, dtype=np.float32)
            self.viewer[name].set_object(g.Line(g.PointsGeometry(pts),
                                                g.LineBasicMaterial(color=color)))

    def _frames(self, result: SimulationResult, fps: float, speed: float) -> np.ndarray:
        if not (np.isfinite(fps) and fps > 0 and np.isfinite(speed) and speed > 0):
            raise ConfigurationError(f"fps = {fps!r} and speed = {speed!r} must be > 0")
        n = int(np.floor((result.t[-1] - result.t[0]) * fps / speed)) + 1
        times = result.t[0] + np.arange(n) * speed / fps
        return np.searchsorted(result.t, times - 1e-12).clip(0, len(result.t) - 1)

    def animate(self, result: SimulationResult, speed: float = 1.0, fps: float = 30.0,
                ghost: bool = True) -> None:
        """Play a result in the browser at ``speed`` × real time."""
        self.trace(result)
        frames = self._frames(result, fps, speed)
        start = time.perf_counter()
        for k, i in enumerate(frames):
            self.show(result.X[i], result.X_d[i] if ghost else None)
            delay = start + k / fps - time.perf_counter()
            if delay > 0:
                time.sleep(delay)

    def export_html(self, result: SimulationResult, path: str | Path, speed: float = 1.0,
                    fps: float = 30.0, ghost: bool = True) -> Path:
        """Write a self-contained HTML file of the animation (no server needed to open it)."""
        import meshcat.animation

        self.trace(result)
        frames = self._frames(result, fps, speed)
        anim = meshcat.animation.Animation(default_framerate=fps)
        if ghost:
            self.viewer[GHOST].set_property("visible", True)
        for k, i in enumerate(frames):
            with anim.at_frame(self.viewer, k) as frame:
                for node, T in self.node_transforms(result.X[i]).items():
                    frame[node].set_transform(T)
                if ghost:
                    frame[GHOST].set_transform(_pose_matrix(result.X_d[i]))
        self.viewer.set_animation(anim, play=True, repetitions=1)
        return io.write_text(path, self.viewer.static_html())
