"""The rolling feet of :class:`~exuwalker.exudyn.system.ExudynWalker` as Exudyn items: one class per
representation of the sole, behind one interface (:class:`FootItems`).

- :class:`ArcFeet`: circular-arc and point feet (radius 0) from C++ items only. The shank node
  sits at the arc centre, so rolling (eq. 3-5) is linear in its coordinates: no sink is the
  CoordinateConstraint y = r, no slip the CoordinateConstraint x + r phi = X0.
- :class:`ArcChainFeet`: a non-circular sole as a chain of tangent-continuous arcs, C++ items
  only: per foot a massless hub node on a revolute joint at the centre of the rolling arc,
  rolling on the hub as above; the hub moves when the contact passes to the next arc (the
  ``arc`` guards of the step).
- :class:`CurveFeet`: any convex sole through an ObjectConnectorCoordinateVector with Python
  constraint and Jacobian user functions (see :mod:`exuwalker.walker.feet`).

Each is switched on in stance and off in swing (the paper's switching matrix W, eq. 4). The
multipliers of a foot are its (tangential, normal) rows; ``t_sign`` is d(no-slip row)/dx.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from exudyn import itemInterface as ei

__all__ = ["FootItems", "ArcFeet", "ArcChainFeet", "CurveFeet", "make_foot_items"]


class FootItems(ABC):
    """Interface of a foot representation (both feet of one walker)."""
    kind = ""
    t_sign = 1.0

    @abstractmethod
    def build(self, w):
        """Add the items of both feet to the walker's system (before Assemble)."""

    @abstractmethod
    def ae_rows(self, w, sd):
        """(tangential, normal) AE indices of each foot, after Assemble."""

    @abstractmethod
    def set_active(self, w, leg, active, q=None):
        """Switch foot ``leg`` on/off; switched on at body coordinates q, its no-slip
        reference X0 is set so that rolling holds there."""

    def contact_r(self, w, leg, q):
        """(r_x, r_y, S): contact point of foot ``leg`` relative to the shank node (ground
        frame) and the rolled arc length [m]."""
        i = w.shank_idx[leg]
        phi = q[i[2]]
        px, py, S = w.foot.contact(phi)
        px -= w.node_shank_frame[0]
        py -= w.node_shank_frame[1]
        c, s = math.cos(phi), math.sin(phi)
        return c * px - s * py, s * px + c * py, S

    def foot_point(self, w, leg, q):
        """Ground-frame (x, y) of the lowest point of foot ``leg`` (y = gap above the ground)."""
        ix, iy, _ = w.shank_idx[leg]
        rx, ry, _ = self.contact_r(w, leg, q)
        return q[ix] + rx, q[iy] + ry

    def extra_coordinates(self, w, q, v):
        """Body coordinates of the foot's own nodes appended to (q, v) of the five bodies."""
        return q, v

    def margins(self, w, q, double) -> dict:
        """Witness values of the foot's own guards (arc chains), else {}."""
        return {}

    def arc_legs(self):
        """Legs whose arc guards are watched."""
        return ()

    def roll_on_contact_arc(self, w, leg, q, v):
        """Arc chains: make the arc at the contact the rolling one; else (q, v) unchanged."""
        return q, v


class ArcFeet(FootItems):
    """Circular-arc (or point, radius 0) feet from Exudyn's own C++ items."""
    kind = "arc"
    t_sign = 1.0

    def __init__(self, radius):
        self.radius = float(radius)

    def build(self, w):
        mgy = self._ground_y_marker(w)
        self.cy, self.cx = [], []
        for s_ in w.shank_nodes:
            self._add_rolling(w, mgy, s_, s_, self.radius)

    @staticmethod
    def _ground_y_marker(w):
        return w.mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=w.mbs.AddNode(ei.NodePointGround()), coordinate=1))

    def _add_rolling(self, w, mgy, centre_node, shank_node, r):
        """Rolling of an arc of radius r whose centre is ``centre_node`` on the shank of
        ``shank_node``: no sink y_c = r, no slip x_c + r phi = X0 (CoordinateConstraint:
        factor1 * q_m1 - q_m0 = offset, i.e. -r phi - x_c = -X0), both off until stance."""
        mbs = w.mbs
        self.cy.append(mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[
            mgy, mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=centre_node, coordinate=1))], offset=r,
            activeConnector=False)))
        self.cx.append(mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[
            mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=centre_node, coordinate=0)),
            mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=shank_node, coordinate=2))],
            factor1=-r, offset=0.0, activeConnector=False)))

    def ae_rows(self, w, sd):
        return [np.array([sd.GetObjectLTGAE(fx)[0], sd.GetObjectLTGAE(fy)[0]], dtype=int)
                for fx, fy in zip(self.cx, self.cy)]

    def rolling_centre(self, w, leg, q):
        """(x of the rolling arc's centre, radius) at body coordinates q."""
        return q[w.shank_idx[leg][0]], self.radius

    def set_no_slip_reference(self, w, leg, q):
        """X0 = x + r phi of the rolling arc's centre, so that no slip holds at q."""
        x, r = self.rolling_centre(w, leg, q)
        w.X0[leg] = x + r * q[w.shank_idx[leg][2]]
        w.mbs.SetObjectParameter(self.cx[leg], "offset", -w.X0[leg])

    def set_active(self, w, leg, active, q=None):
        if active and q is not None:
            self.set_no_slip_reference(w, leg, q)
        w.mbs.SetObjectParameter(self.cy[leg], "activeConnector", bool(active))
        w.mbs.SetObjectParameter(self.cx[leg], "activeConnector", bool(active))

    def foot_point(self, w, leg, q):
        # on its sole the lowest point is straight below the node (the arc centre); a point foot
        # is its node
        ix, iy, ip = w.shank_idx[leg]
        if self.radius == 0.0:
            return q[ix], q[iy]
        if w.foot.on_sole(q[ip]):
            return q[ix], q[iy] - self.radius
        return FootItems.foot_point(self, w, leg, q)


class ArcChainFeet(ArcFeet):
    """A non-circular sole as a chain of arcs, each rolling on a hub node (C++ items only)."""
    kind = "arcs"

    def __init__(self, chain):
        super().__init__(float(chain.radii[0]))
        self.chain = chain
        self.arc_k = [0, 0]                  # rolling arc of each foot

    def _arc_about_node(self, w, k):
        """Centre of arc k about the shank node (shank frame)."""
        c = self.chain.centers[k]
        return float(c[0] - w.node_shank_frame[0]), float(c[1] - w.node_shank_frame[1])

    def build(self, w):
        mbs, f = w.mbs, self.chain
        mgy = self._ground_y_marker(w)
        self.hubs, self.hub_markers, self.cy, self.cx = [], [], [], []
        for s_, b_ in zip(w.shank_nodes, w.shank_bodies):
            c, r = self._arc_about_node(w, 0), float(f.radii[0])
            nh = mbs.AddNode(ei.NodePoint2D(referenceCoordinates=[0.0, 0.0]))
            mbs.AddObject(ei.MassPoint2D(nodeNumber=nh, mass=0.0))
            mk = mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=b_, localPosition=[*c, 0.0]))
            w.joints.append(mbs.AddObject(ei.RevoluteJoint2D(
                markerNumbers=[mk, mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=nh))])))
            self._add_rolling(w, mgy, nh, s_, r)
            self.hubs.append(nh)
            self.hub_markers.append(mk)

    def ae_rows(self, w, sd):
        self.hub_idx = [tuple(int(k) for k in sd.GetNodeLTGODE2(n)) for n in self.hubs]
        return super().ae_rows(w, sd)

    def rolling_centre(self, w, leg, q):
        return q[self.hub_idx[leg][0]], float(self.chain.radii[self.arc_k[leg]])

    def foot_point(self, w, leg, q):
        return FootItems.foot_point(self, w, leg, q)

    def extra_coordinates(self, w, q, v):
        # hubs at the centres of the arcs in contact (this selects each foot's rolling arc)
        q, v = np.r_[q, np.zeros(4)], np.r_[v, np.zeros(4)]
        for leg in (0, 1):
            q, v = self.set_arc(w, leg, self.chain.arc_of(q[w.shank_idx[leg][2]]), q, v)
        return q, v

    def set_arc(self, w, leg, k, q, v):
        """Make arc k the rolling arc of foot ``leg``: moves its hub to the arc's centre in the
        state (q, v) and returns the new (q, v); an active foot keeps its contact point (X0
        reset so that no slip holds)."""
        q, v = np.array(q, dtype=float), np.array(v, dtype=float)
        self.arc_k[leg] = k
        c, r = self._arc_about_node(w, k), float(self.chain.radii[k])
        mbs = w.mbs
        mbs.SetMarkerParameter(self.hub_markers[leg], "localPosition", [*c, 0.0])
        mbs.SetObjectParameter(self.cy[leg], "offset", r)
        mbs.SetObjectParameter(self.cx[leg], "factor1", -r)
        ix, iy, ip = w.shank_idx[leg]
        hx, hy = self.hub_idx[leg]
        cs, sn = math.cos(q[ip]), math.sin(q[ip])
        rx, ry = cs * c[0] - sn * c[1], sn * c[0] + cs * c[1]
        q[hx], q[hy] = q[ix] + rx, q[iy] + ry
        v[hx], v[hy] = v[ix] - v[ip] * ry, v[iy] + v[ip] * rx
        if mbs.GetObjectParameter(self.cy[leg], "activeConnector"):
            self.set_no_slip_reference(w, leg, q)
        return q, v

    def arc_margin(self, w, leg, q):
        """How far (rad of normal angle) the contact of foot ``leg`` is inside its rolling arc;
        negative once it has passed to a neighbour (the heel and toe ends do not count: there
        the foot pivots on the end arc)."""
        f, k = self.chain, self.arc_k[leg]
        a = -math.pi / 2 - q[w.shank_idx[leg][2]]
        lo = a - f.bounds[k] if k > 0 else math.inf
        hi = f.bounds[k + 1] - a if k < len(f.radii) - 1 else math.inf
        return min(lo, hi)

    def margins(self, w, q, double):
        return {"arc1": self.arc_margin(w, 0, q), "arc2": self.arc_margin(w, 1, q) if double else math.inf}

    def arc_legs(self):
        return (0, 1)

    def roll_on_contact_arc(self, w, leg, q, v):
        return self.set_arc(w, leg, self.chain.arc_of(q[w.shank_idx[leg][2]]), q, v)


class CurveFeet(FootItems):
    """Any convex sole: ObjectConnectorCoordinateVector with Python constraint and Jacobian
    user functions on the shank node."""
    kind = "general"
    t_sign = -1.0

    def build(self, w):
        mbs = w.mbs
        mg = mbs.AddMarker(ei.MarkerNodeCoordinates(nodeNumber=mbs.AddNode(ei.NodePointGround())))
        self.co = []
        for leg, s_ in enumerate(w.shank_nodes):
            ufs = self._user_functions(w, leg)
            w.keep.append(ufs)
            self.co.append(mbs.AddObject(ei.ObjectConnectorCoordinateVector(
                markerNumbers=[mg, mbs.AddMarker(ei.MarkerNodeCoordinates(nodeNumber=s_))],
                scalingMarker0=np.zeros((2, 3)), constraintUserFunction=ufs[0], jacobianUserFunction=ufs[1],
                activeConnector=False)))

    def _user_functions(self, w, leg):
        """Constraint g(q) (or J q_t at velocity level) and Jacobian J(q) of foot ``leg`` for
        shank node coordinates q = [x, y, phi] (ground frame): see :mod:`exuwalker.walker.feet`."""
        contact, (cx, cy) = w.foot.contact, w.node_shank_frame
        X0 = w.X0
        cos, sin = math.cos, math.sin

        def r_and_S(q):
            px, py, S = contact(q[2])
            px -= cx
            py -= cy
            c, s = cos(q[2]), sin(q[2])
            return c * px - s * py, s * px + c * py, S

        def g(mbs, t, itemNumber, q, q_t, velocityLevel):
            w.n_foot_calls += 1
            rx, ry, S = r_and_S(q)
            if velocityLevel:
                return [q_t[0] - ry * q_t[2], q_t[1] + rx * q_t[2]]
            return [q[0] + rx - S - X0[leg], q[1] + ry]

        def jac(mbs, t, itemNumber, q, q_t, velocityLevel):
            rx, ry, _ = r_and_S(q)
            return np.array([[1.0, 0.0, -ry], [0.0, 1.0, rx]])

        return w.callbacks.wrap(g), w.callbacks.wrap(jac)

    def ae_rows(self, w, sd):
        return [np.array(sd.GetObjectLTGAE(f), dtype=int) for f in self.co]

    def set_active(self, w, leg, active, q=None):
        if active and q is not None:
            w.X0[leg] = 0.0
            rx, ry, S = self.contact_r(w, leg, q)
            w.X0[leg] = q[w.shank_idx[leg][0]] + rx - S
        w.mbs.SetObjectParameter(self.co[leg], "activeConnector", bool(active))


def make_foot_items(foot, arc, constraint) -> FootItems:
    """The representation for a rolled sole ``foot`` (``arc`` = foot.as_arc() of the sole as
    given) under ``solver.foot_constraint``."""
    from ..walker.feet import ArcChainFoot
    if isinstance(foot, ArcChainFoot):
        return ArcChainFeet(foot)
    if arc is not None and constraint != "general":
        return ArcFeet(arc[1])
    return CurveFeet()
