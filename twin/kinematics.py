"""Kinematics of the robotic phantom: probe position <-> three cylinder lengths.

Geometry (world frame, m; the same numbers are in ``models/phantom.xml``)
-------------------------------------------------------------------------
x points superior-inferior (SI, along the scanner bore and the rod at rest), y
left-right (LR), z anterior-posterior (AP, up). The universal joint (UJ) centre is
the origin O. The rod slides through the UJ: its actuation end A sits at distance
``a`` behind O, the radiation probe P at ``b = L_rod - a`` in front of it, on one
straight line through O with unit direction n (from A towards P)::

    P = O + b n,       A = O - (L_rod - b) n                      (1)

so the probe has three degrees of freedom: two UJ rotations (n) and the slide (b).
Three slave cylinders run from base anchors B_i to A; cylinder i has length
(joint centre to joint centre)::

    l_i = |A - B_i| = l0 + x_i,      |x_i| <= stroke/2            (2)

with x_i the slave piston position from mid-stroke (positive extends it).

Inverse kinematics is closed form: n = (P - O)/|P - O|, b = |P - O|, A from (1),
l_i from (2). Forward kinematics is the intersection of three spheres |A - B_i| = l_i
(trilateration, closed form, two mirror solutions about the anchor plane; the one on
the UJ side is kept), then n = (O - A)/|O - A| and P from (1).

Default geometry (``PhantomGeometry()``): L_rod = 0.60 m, rest a0 = b0 = 0.30 m
(probe at (0.30, 0, 0)), l0 = 0.50 m, cylinders tilted beta = 50 deg off the rod axis
at azimuths 90, 210, 330 deg around it, so B_i = A0 + l0 (-cos beta, sin beta cos phi_i,
sin beta sin phi_i). The probe workspace is the 10 x 10 x 10 cm cube centred on the
rest position; over it the strokes stay within +-100 mm (checked in the tests) and the
Jacobian dl/dP stays well conditioned.

Marker-to-probe: the 9x6 chessboard sits on the rod's end face, its centre C on the
rod axis a distance ``marker_offset_m`` behind A. The tracker averages all corners to
C, and n = (O - C)/|O - C|, a = |O - C| - c, P = O + (L_rod - a) n
(:meth:`PhantomKinematics.probe_from_marker`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import TwinInputError, TwinLimitError


@dataclass(frozen=True)
class PhantomGeometry:
    """Geometry of the phantom, SI units.

    Attributes
    ----------
    L_rod_m : float, m
        Distance from the rod's actuation-end joint A to the probe centre P.
    a0_m : float, m
        Rest distance from the UJ centre O to A (rest probe distance b0 = L_rod - a0).
    l0_m : float, m
        Cylinder length (joint to joint) at mid-stroke.
    beta_rad : float, rad
        Tilt of the cylinders off the rod axis at rest.
    phi_rad : tuple of 3 float, rad
        Azimuths of the three cylinders around the rod axis.
    stroke_m : float, m
        Cylinder stroke (the axis' 200 mm); |x_i| <= stroke/2.
    stroke_margin_m : float, m
        Margin kept from each stroke end for learning corrections.
    slide_range_m : tuple of 2 float, m
        Allowed probe distance b from O (the rod's slide travel through the UJ).
    uj_max_rad : float, rad
        Largest rod tilt from the x axis the UJ allows.
    marker_offset_m : float, m
        Chessboard centre C behind A, on the rod axis.
    cond_max : float
        Largest condition number of dl/dP accepted (singularity check).
    """

    L_rod_m: float = 0.60
    a0_m: float = 0.30
    l0_m: float = 0.50
    beta_rad: float = float(np.deg2rad(50.0))
    phi_rad: tuple = tuple(np.deg2rad([90.0, 210.0, 330.0]).tolist())
    stroke_m: float = 0.20
    stroke_margin_m: float = 0.005
    slide_range_m: tuple = (0.20, 0.40)
    uj_max_rad: float = float(np.deg2rad(25.0))
    marker_offset_m: float = 0.08
    cond_max: float = 20.0
    workspace_half_m: float = 0.05
    """half edge of the specified probe workspace cube around the rest position"""

    @property
    def O(self) -> np.ndarray:
        """UJ centre, shape (3,), m."""
        return np.zeros(3)

    @property
    def A0(self) -> np.ndarray:
        """Rest position of the actuation end, shape (3,), m."""
        return np.array([-self.a0_m, 0.0, 0.0])

    @property
    def P0(self) -> np.ndarray:
        """Rest (mid-workspace) probe position, shape (3,), m."""
        return np.array([self.L_rod_m - self.a0_m, 0.0, 0.0])

    @property
    def B(self) -> np.ndarray:
        """Base anchors of the three cylinders, shape (3, 3) (cylinder, xyz), m."""
        phi = np.asarray(self.phi_rad, dtype=float)
        sb, cb = np.sin(self.beta_rad), np.cos(self.beta_rad)
        dirs = np.stack([-cb * np.ones(3), sb * np.cos(phi), sb * np.sin(phi)], axis=1)
        return self.A0 + self.l0_m * dirs


def _as_points(name: str, p) -> tuple[np.ndarray, bool]:
    a = np.asarray(p, dtype=float)
    single = a.ndim == 1
    a = np.atleast_2d(a)
    if a.ndim != 2 or a.shape[1] != 3:
        raise TwinInputError(f"{name}: expected shape (3,) or (N, 3), m, found {np.shape(p)}")
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.argwhere(bad)[0][0])
        raise TwinInputError(f"{name}: expected finite values, found {a[k].tolist()} at sample {k}")
    return a, single


@dataclass
class WorkspaceReport:
    """Result of :meth:`PhantomKinematics.check`: per-sample margins, first violation.

    Attributes
    ----------
    ok : bool
    x : ndarray, shape (N, 3), m       slave positions from mid-stroke
    cond : ndarray, shape (N,)         condition number of dl/dP
    tilt_rad : ndarray, shape (N,)     rod tilt from the x axis
    b_m : ndarray, shape (N,)          probe distance from the UJ centre
    message : str                      first violation (empty if ok)
    """

    ok: bool
    x: np.ndarray
    cond: np.ndarray
    tilt_rad: np.ndarray
    b_m: np.ndarray
    message: str = ""

    def summary(self) -> str:
        if len(self.x) == 0:
            return "empty"
        return (f"{'reachable' if self.ok else 'NOT reachable'}: {len(self.x)} samples, "
                f"stroke used {1e3 * np.abs(self.x).max():.1f} mm, cond(J) <= "
                f"{self.cond.max():.2f}, tilt <= {np.rad2deg(self.tilt_rad.max()):.1f} deg, "
                f"b in [{1e3 * self.b_m.min():.1f}, {1e3 * self.b_m.max():.1f}] mm"
                + (f"; {self.message}" if self.message else ""))


@dataclass
class PhantomKinematics:
    """Closed-form inverse and forward kinematics of the phantom.

    Parameters
    ----------
    geometry : PhantomGeometry, optional

    Examples
    --------
    >>> import numpy as np
    >>> kin = PhantomKinematics()
    >>> P = kin.geometry.P0 + [0.01, -0.02, 0.03]
    >>> x = kin.inverse(P)
    >>> bool(np.allclose(kin.forward(x), P, atol=1e-12))
    True
    """

    geometry: PhantomGeometry = field(default_factory=PhantomGeometry)

    # ---- inverse ------------------------------------------------------------------
    def actuation_end(self, P) -> np.ndarray:
        """Actuation end A for probe positions P, shape like P, m (eq. 1)."""
        g = self.geometry
        P, single = _as_points("P", P)
        r = P - g.O
        b = np.linalg.norm(r, axis=1, keepdims=True)
        if np.any(b < 1e-9):
            k = int(np.argmin(b))
            raise TwinLimitError(f"P: expected a probe away from the UJ centre, found "
                                 f"{P[k].tolist()} at sample {k}")
        n = r / b
        A = g.O - (g.L_rod_m - b) * n
        return A[0] if single else A

    def lengths(self, P) -> np.ndarray:
        """Cylinder lengths l_i (joint to joint) for probe positions P, shape (..., 3), m."""
        A = np.atleast_2d(self.actuation_end(P))
        l = np.linalg.norm(A[:, None, :] - self.geometry.B[None, :, :], axis=2)
        return l[0] if np.ndim(P) == 1 else l

    def inverse(self, P, *, check: bool = False) -> np.ndarray:
        """Slave positions x_i = l_i - l0 for probe positions P (closed form).

        Parameters
        ----------
        P : array_like, shape (3,) or (N, 3), m
        check : bool
            Raise :class:`TwinLimitError` naming the first sample beyond a limit.

        Returns
        -------
        x : ndarray, shape (3,) or (N, 3), m
        """
        if check:
            self.check(P, raise_error=True)
        return self.lengths(P) - self.geometry.l0_m

    # ---- forward ------------------------------------------------------------------
    def actuation_end_from_lengths(self, l) -> np.ndarray:
        """Trilateration: A with |A - B_i| = l_i, the root on the UJ side, shape (..., 3), m."""
        l, single = _as_points("l", l)
        B = self.geometry.B
        ex = B[1] - B[0]
        d = np.linalg.norm(ex)
        ex = ex / d
        i = ex @ (B[2] - B[0])
        ey = B[2] - B[0] - i * ex
        j = np.linalg.norm(ey)
        ey = ey / j
        ez = np.cross(ex, ey)
        if ez @ (self.geometry.O - B[0]) < 0:  # the UJ side is +ez
            ez = -ez
        r1, r2, r3 = l[:, 0], l[:, 1], l[:, 2]
        X = (r1 ** 2 - r2 ** 2 + d ** 2) / (2 * d)
        Y = (r1 ** 2 - r3 ** 2 + i ** 2 + j ** 2) / (2 * j) - i / j * X
        Z2 = r1 ** 2 - X ** 2 - Y ** 2
        if np.any(Z2 < 0):
            k = int(np.argmin(Z2))
            raise TwinLimitError(f"l: expected lengths whose spheres intersect, found "
                                 f"{l[k].tolist()} m at sample {k}")
        A = B[0] + X[:, None] * ex + Y[:, None] * ey + np.sqrt(Z2)[:, None] * ez
        return A[0] if single else A

    def forward(self, x) -> np.ndarray:
        """Probe positions for slave positions x (from mid-stroke), shape (..., 3), m."""
        g = self.geometry
        x, single = _as_points("x", x)
        A = self.actuation_end_from_lengths(x + g.l0_m)
        r = g.O - A
        a = np.linalg.norm(r, axis=1, keepdims=True)
        P = g.O + (g.L_rod_m - a) * r / a
        return P[0] if single else P

    # ---- Jacobian, checks ----------------------------------------------------------
    def jacobian(self, P) -> np.ndarray:
        """dx/dP at probe positions P, shape (3, 3) or (N, 3, 3) (cylinder, xyz)."""
        g = self.geometry
        P2, single = _as_points("P", P)
        r = P2 - g.O
        b = np.linalg.norm(r, axis=1)
        n = r / b[:, None]
        nn = n[:, :, None] * n[:, None, :]
        # dA/dP = n n^T + (1 - L/b)(I - n n^T)      (from eq. 1)
        dA = nn + (1.0 - g.L_rod_m / b)[:, None, None] * (np.eye(3) - nn)
        A = self.actuation_end(P2)
        u = A[:, None, :] - g.B[None, :, :]
        u = u / np.linalg.norm(u, axis=2, keepdims=True)  # dl_i/dA = unit cylinder axis
        J = u @ dA
        return J[0] if single else J

    def check(self, P, *, raise_error: bool = False, margin_m: float | None = None,
              name: str = "P") -> WorkspaceReport:
        """Workspace and singularity check of probe positions P, shape (N, 3), m.

        Checks per sample: slide travel b, UJ tilt, cylinder strokes (with the stroke
        margin) and the condition number of dl/dP. With ``raise_error`` the first
        violation raises :class:`TwinLimitError` naming the sample and the limit.
        """
        g = self.geometry
        P2, _ = _as_points(name, P)
        margin = g.stroke_margin_m if margin_m is None else margin_m
        r = P2 - g.O
        b = np.linalg.norm(r, axis=1)
        tilt = np.arccos(np.clip(r[:, 0] / np.maximum(b, 1e-12), -1, 1))
        x = self.lengths(P2) - g.l0_m
        cond = np.linalg.cond(self.jacobian(P2))
        half = g.stroke_m / 2 - margin
        msgs = []
        lo, hi = g.slide_range_m
        k = np.flatnonzero((b < lo) | (b > hi))
        if k.size:
            msgs.append((k[0], f"{name}: probe distance from the UJ {1e3 * b[k[0]]:.2f} mm at "
                               f"sample {k[0]} ({P2[k[0]].tolist()} m) is outside the slide "
                               f"range [{1e3 * lo:.0f}, {1e3 * hi:.0f}] mm"))
        k = np.flatnonzero(tilt > g.uj_max_rad)
        if k.size:
            msgs.append((k[0], f"{name}: rod tilt {np.rad2deg(tilt[k[0]]):.2f} deg at sample "
                               f"{k[0]} ({P2[k[0]].tolist()} m) exceeds the UJ limit "
                               f"{np.rad2deg(g.uj_max_rad):.1f} deg"))
        bad = np.abs(x) > half
        k = np.flatnonzero(bad.any(axis=1))
        if k.size:
            c = int(np.argmax(np.abs(x[k[0]])))
            msgs.append((k[0], f"{name}: cylinder {c + 1} at sample {k[0]} "
                               f"({P2[k[0]].tolist()} m) needs x = {1e3 * x[k[0], c]:.2f} mm, "
                               f"beyond the stroke limit +-{1e3 * half:.1f} mm"))
        k = np.flatnonzero(~(cond < g.cond_max))
        if k.size:
            msgs.append((k[0], f"{name}: near-singular pose at sample {k[0]} "
                               f"({P2[k[0]].tolist()} m): cond(dl/dP) = {cond[k[0]]:.3g}, "
                               f"limit {g.cond_max:g}"))
        msgs.sort(key=lambda m: m[0])
        report = WorkspaceReport(ok=not msgs, x=x, cond=cond, tilt_rad=tilt, b_m=b,
                                 message=msgs[0][1] if msgs else "")
        if raise_error and msgs:
            raise TwinLimitError(report.message)
        return report

    def workspace_grid(self, n: int = 11, half_m: float | None = None) -> np.ndarray:
        """Probe positions on an n x n x n grid over the workspace cube, shape (n^3, 3), m."""
        h = self.geometry.workspace_half_m if half_m is None else half_m
        s = np.linspace(-h, h, n)
        G = np.stack(np.meshgrid(s, s, s, indexing="ij"), axis=-1).reshape(-1, 3)
        return self.geometry.P0 + G

    # ---- marker ---------------------------------------------------------------------
    def marker_centre(self, P) -> np.ndarray:
        """Chessboard centre C (on the rod axis, behind A) for probe positions P, m."""
        g = self.geometry
        P2, single = _as_points("P", P)
        A = self.actuation_end(P2)
        n = (P2 - A) / g.L_rod_m
        C = A - g.marker_offset_m * n
        return C[0] if single else C

    def probe_from_marker(self, C) -> np.ndarray:
        """Probe position from the tracked chessboard centre C, shape (..., 3), m.

        n = (O - C)/|O - C|, a = |O - C| - c, P = O + (L_rod - a) n.
        """
        g = self.geometry
        C2, single = _as_points("C", C)
        r = g.O - C2
        dist = np.linalg.norm(r, axis=1, keepdims=True)
        a = dist - g.marker_offset_m
        P = g.O + (g.L_rod_m - a) * r / dist
        return P[0] if single else P

    def probe_from_marker_pose(self, R, t, r_mp=None) -> np.ndarray:
        """Probe from a full marker pose: P = R r_mp + t.

        Parameters
        ----------
        R : array_like, shape (3, 3)
            Marker orientation in the world.
        t : array_like, shape (3,), m
            Marker centre in the world.
        r_mp : array_like, shape (3,), m, optional
            Probe in marker coordinates; default: on the marker's normal axis (its z, the
            rod axis) at L_rod + marker offset.
        """
        R = np.asarray(R, dtype=float)
        if R.shape != (3, 3):
            raise TwinInputError(f"R: expected shape (3, 3), found {R.shape}")
        t, _ = _as_points("t", t)
        if r_mp is None:
            r_mp = np.array([0.0, 0.0, self.geometry.L_rod_m + self.geometry.marker_offset_m])
        return R @ np.asarray(r_mp, dtype=float) + t[0]
