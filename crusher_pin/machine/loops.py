"""Generic loader for closed-chain URDFs: a spanning tree plus ``<loop_joint>`` cuts.

Pinocchio's (and yourdfpy's) URDF parsers build the tree and ignore unknown
top-level elements. Here we read the ``<loop_joint>`` elements ourselves::

    <loop_joint name="leg1_top" type="spherical">
      <link1 link="leg1_rod" xyz="0 0 0" rpy="0 0 0"/>
      <link2 link="mantle" xyz="0.18 -0.21 0" rpy="0 0 0"/>
    </loop_joint>

and turn each into Pinocchio constraint models between the two links' parent
joints: a ``RigidConstraintModel`` (CONTACT_3D, LOCAL) for constrained
dynamics and a ``PointAnchorConstraintModel`` for kinematics (docs/integration.md).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .. import io
from ..errors import ConvergenceError, URDFError
from .urdf_values import check_urdf_values

SUPPORTED_LOOP_TYPES = ("spherical",)


@dataclass(frozen=True)
class LoopJoint:
    """One loop closure: frame 1 on ``link1`` coincides with frame 2 on ``link2``.

    ``joint1``/``joint2`` are Pinocchio joint indices; ``placement1``/``placement2``
    place the closure frames in those joints' frames [m].
    """

    name: str
    type: str
    link1: str
    link2: str
    joint1: int
    joint2: int
    placement1: pin.SE3
    placement2: pin.SE3


def _floats(text: str | None, what: str, default: str = "0 0 0") -> np.ndarray:
    try:
        values = np.array([float(x) for x in (text if text is not None else default).split()])
    except ValueError:
        raise URDFError(f"{what}: {text!r} is not three numbers") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise URDFError(f"{what}: {text!r} is not three finite numbers")
    return values


def parse_loop_joints(urdf_text: str, model: pin.Model) -> list[LoopJoint]:
    """Read every top-level ``<loop_joint>`` of a URDF and map it onto ``model``.

    Links merged into their parent by fixed joints are found through their
    Pinocchio BODY frames, so the placement includes the fixed offsets.
    """
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise URDFError(f"malformed URDF XML: {exc}") from exc
    loops: list[LoopJoint] = []
    seen: set[str] = set()
    for k, elem in enumerate(root.findall("loop_joint"), start=1):
        name = elem.get("name")
        if not name:
            raise URDFError(f"<loop_joint> number {k} has no name attribute")
        where = f"<loop_joint name={name!r}>"
        if name in seen:
            raise URDFError(f"{where}: duplicate loop joint name")
        seen.add(name)
        jtype = elem.get("type")
        if jtype is None:
            raise URDFError(f"{where}: missing type attribute")
        if jtype not in SUPPORTED_LOOP_TYPES:
            raise URDFError(
                f"{where}: unsupported type {jtype!r} (supported: {', '.join(SUPPORTED_LOOP_TYPES)})"
            )
        ends = []
        for tag in ("link1", "link2"):
            child = elem.find(tag)
            if child is None:
                raise URDFError(f"{where}: missing <{tag}> element")
            link = child.get("link")
            if not link:
                raise URDFError(f"{where}: <{tag}> has no link attribute")
            if not model.existFrame(link, pin.FrameType.BODY):
                raise URDFError(f"{where}: <{tag}> names unknown link {link!r}")
            frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
            xyz = _floats(child.get("xyz"), f"{where} <{tag}> xyz")
            rpy = _floats(child.get("rpy"), f"{where} <{tag}> rpy")
            local = pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)
            ends.append((link, frame.parentJoint, frame.placement * local))
        (l1, j1, m1), (l2, j2, m2) = ends
        if j1 == j2:
            raise URDFError(f"{where}: links {l1!r} and {l2!r} move with the same joint")
        loops.append(LoopJoint(name, jtype, l1, l2, j1, j2, m1, m2))
    return loops


class ClosedChainModel:
    """A Pinocchio tree model with its loop closures and prebuilt constraint containers.

    Attributes: ``model``/``data`` (the tree), ``visual_model`` (or None),
    ``loops`` (list of :class:`LoopJoint`), ``rigid_models``/``rigid_datas``
    (``StdVec_RigidConstraint*`` for ``pin.constraintDynamics``, built once),
    ``anchor_models``/``anchor_datas`` (point-anchor constraints for kinematics).
    """

    def __init__(self, path: str | Path, with_visuals: bool = True, text: str | None = None) -> None:
        """Read ``path``; or, with ``text``, take the URDF from memory (``path`` then only names
        it and locates meshes)."""
        path = Path(path)
        if text is None:
            if not path.is_file():
                raise URDFError(f"URDF file not found: {path}")
            text = io.read_text(path, "URDF", URDFError)
        check_urdf_values(text, str(path))  # what a parser would drop or take silently
        try:
            self.model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as exc:
            raise URDFError(f"Pinocchio cannot parse {path}: {exc}") from exc
        self.path = path
        self.loops = parse_loop_joints(text, self.model)
        self.n_constraints = 3 * len(self.loops)
        self.data = self.model.createData()
        self.visual_model = None
        if with_visuals:
            self.visual_model = pin.buildGeomFromUrdfString(
                self.model, text, pin.GeometryType.VISUAL, package_dirs=[str(path.parent)]
            )
        self.rigid_models, self.rigid_datas = self.rigid_constraints()
        self.anchor_models = [
            pin.PointAnchorConstraintModel(self.model, lj.joint1, lj.placement1,
                                           lj.joint2, lj.placement2)
            for lj in self.loops
        ]
        self.anchor_datas = [cm.createData() for cm in self.anchor_models]

    def rigid_constraints(self, baumgarte: tuple[float, float] | None = None):
        """New (models, datas) containers of 3-D rigid loop constraints for constraintDynamics.

        ``baumgarte`` = (Kp [1/s²], Kd [1/s]) sets the drift corrector
        a_err + Kd·v_err + Kp·p_err = 0; None leaves it off.
        """
        models = pin.StdVec_RigidConstraintModel()
        for lj in self.loops:
            cm = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D, self.model, lj.joint1, lj.placement1,
                lj.joint2, lj.placement2, pin.ReferenceFrame.LOCAL,
            )
            cm.name = lj.name
            if baumgarte is not None:
                cm.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(*baumgarte))
            models.append(cm)
        datas = pin.StdVec_RigidConstraintData()
        for cm in models:
            datas.append(cm.createData())
        return models, datas

    def loop_residuals(self, q: np.ndarray) -> np.ndarray:
        """(n_loops, 3) position error of each closure at q, world axes [m]."""
        pin.forwardKinematics(self.model, self.data, q)
        out = np.empty((len(self.loops), 3))
        for k, lj in enumerate(self.loops):
            p1 = self.data.oMi[lj.joint1].act(lj.placement1.translation)
            p2 = self.data.oMi[lj.joint2].act(lj.placement2.translation)
            out[k] = p1 - p2
        return out

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(3·n_loops, nv) Jacobian of the closure position errors (constraint frames)."""
        pin.computeJointJacobians(self.model, self.data, q)
        out = np.empty((self.n_constraints, self.model.nv))
        for k, (cm, cd) in enumerate(zip(self.anchor_models, self.anchor_datas)):
            cm.calc(self.model, self.data, cd)
            out[3 * k:3 * k + 3] = cm.jacobian(self.model, self.data, cd)
        return out

    def constraint_errors(self, q: np.ndarray, v: np.ndarray, a: np.ndarray | None = None):
        """Position, velocity and acceleration errors of the closures, stacked (3·n_loops,).

        Computed by Pinocchio's point-anchor constraints in their constraint
        frames; the acceleration error is the drift J·a + J̇·v.
        """
        a = np.zeros(self.model.nv) if a is None else a
        pin.forwardKinematics(self.model, self.data, q, v, a)
        out = np.empty((3, self.n_constraints))
        for k, (cm, cd) in enumerate(zip(self.anchor_models, self.anchor_datas)):
            cm.calc(self.model, self.data, cd)
            rows = slice(3 * k, 3 * k + 3)
            out[0, rows] = cd.constraint_position_error
            out[1, rows] = cd.constraint_velocity_error
            out[2, rows] = cd.constraint_acceleration_error
        return out[0], out[1], out[2]

    def assemble(self, q0: np.ndarray, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
        """Close every loop starting from ``q0`` by Gauss-Newton (least-norm steps) [m].

        Returns q with every closure residual <= ``tol``; raises
        :class:`ConvergenceError` when that is not reached in ``max_iter`` steps.
        """
        q = np.array(q0, dtype=float)
        for _ in range(max_iter):
            r = self.loop_residuals(q)
            err = float(np.abs(r).max()) if r.size else 0.0
            if err <= tol:
                return q
            pos, _, _ = self.constraint_errors(q, np.zeros(self.model.nv))
            J = self.constraint_jacobian(q)
            dq = -np.linalg.lstsq(J, pos, rcond=None)[0]
            q = pin.integrate(self.model, q, dq)
        raise ConvergenceError(
            f"loop closure did not converge: residual {err:.3g} m after {max_iter} "
            f"iterations (tolerance {tol:.3g} m)"
        )
