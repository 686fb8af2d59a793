"""Rendered stereo cameras and the chessboard marker, with a physical camera model.

Two parts, reusable by any model (the bench of :mod:`twin.vision_bench`, the phantom):

* :func:`add_stereo_rig` adds the two cameras (paper: 2448x2048 px, 3.45 um pixels,
  16 mm lenses, ~90 deg apart) and a 9x6 chessboard marker with a white quiet zone to
  any :class:`mujoco.MjSpec`, either as a mocap body (free pose, for identification
  sets) or fixed to a given parent body (a slide, a phantom arm).
* :class:`StereoRenderer` renders both views of a compiled model/data offscreen
  (``MUJOCO_GL=egl``) and applies the camera model to each render; each
  :class:`StereoFrame` carries the exact ground-truth marker pose.

Camera model, applied in the order light takes, every part switchable (:class:`CameraModel`)
and seeded:

1. exposure motion blur: the scene is rendered at ``n_sub`` instants spread over the
   exposure (10 ms) using the joint velocities, and averaged (skipped when at rest);
2. depth-of-field blur: circle of confusion c = (f/N) f |z - z_f| / (z (z_f - f)) from
   the rendered depth, applied as a Gaussian of sigma = c/4 (the second moment of the
   disk) blended between a few blur levels;
3. lens distortion (k1, k2, k3, p1, p2 and a rational k4, OpenCV's model): the ideal pinhole image is
   rendered with a margin and remapped, output pixel -> ideal pixel through the exact
   inverse of the distortion;
4. sensor: photon shot noise (Poisson in electrons), read noise (Gaussian, e-), gain
   (dB), 8-bit quantisation;
5. optional JPEG at a given quality.

Pixel convention: OpenCV's (the centre of pixel (0, 0) is (0.0, 0.0)); the principal
point of an ideal camera is ((W-1)/2, (H-1)/2). Camera frames: OpenCV (x right, y down,
z forward); MuJoCo cameras look along their -z with y up, converted here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import cv2
import mujoco
import numpy as np

from .errors import TwinInputError

_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])
BODY_TO_BOARD = np.diag([1.0, -1.0, -1.0])
"""Rotation from the vision board frame (x along the rows, y down the rows, z into the
print) to the marker body frame: R_world_board = R_world_body @ BODY_TO_BOARD."""


# -- optics, sensor, marker -----------------------------------------------------------
@dataclass(frozen=True)
class CameraOptics:
    """One camera: sensor geometry, lens, aperture and distortion (OpenCV's model).

    Parameters
    ----------
    width_px, height_px : int, px
    pixel_m : float, m
        Pixel pitch (3.45 um).
    focal_m : float, m
        Focal length (16 mm).
    f_number : float, -
        Aperture N; the lenses open to f/1.4, stopped to f/8 by default so the 7 cm
        travel stays in focus.
    focus_m : float or None, m
        Focus distance; None: the rig's working distance.
    k1, k2, p1, p2, k3 : float, -
        Distortion coefficients in OpenCV's order.
    k4 : float, -
        Denominator term of OpenCV's rational model, (1 + k1 r^2 + ...)/(1 + k4 r^2).
        Non-zero by default so the rendered lens is *not* in the family the
        identification fits (k1, k2, k3, p1, p2): no inverse crime.
    """

    width_px: int = 2448
    height_px: int = 2048
    pixel_m: float = 3.45e-6
    focal_m: float = 16e-3
    f_number: float = 8.0
    focus_m: float | None = None
    k1: float = -0.08
    k2: float = 0.12
    p1: float = 2e-4
    p2: float = -1e-4
    k3: float = 0.0
    k4: float = 0.04

    def __post_init__(self):
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if int(v) != v or v < 32:
                raise TwinInputError(f"optics {name}: expected an integer >= 32 px, found {v!r}")
        for name in ("pixel_m", "focal_m", "f_number"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise TwinInputError(f"optics {name}: expected a finite value > 0, found {v!r}")

    @property
    def fx_px(self) -> float:
        """Focal length in pixels, f / pixel pitch."""
        return self.focal_m / self.pixel_m

    @property
    def K(self) -> np.ndarray:
        """True camera matrix, shape (3, 3), px."""
        return np.array([[self.fx_px, 0, (self.width_px - 1) / 2],
                         [0, self.fx_px, (self.height_px - 1) / 2], [0, 0, 1.0]])

    @property
    def dist(self) -> np.ndarray:
        """True distortion (k1, k2, p1, p2, k3, k4, k5, k6), shape (8,), OpenCV's rational model."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3, self.k4, 0.0, 0.0])

    @property
    def distorted(self) -> bool:
        return bool(np.any(self.dist != 0))

    def binned(self, n: int) -> "CameraOptics":
        """The same lens on a sensor with n x n pixels binned (fast reduced renders)."""
        n = int(n)
        return replace(self, width_px=self.width_px // n, height_px=self.height_px // n,
                       pixel_m=self.pixel_m * n)

    def margin_px(self) -> int:
        """Margin of the ideal render so that distortion never samples outside it, px."""
        if not self.distorted:
            return 0
        W, H = self.width_px, self.height_px
        u = np.concatenate([np.linspace(0, W - 1, 64), np.full(64, W - 1.0), np.linspace(0, W - 1, 64), np.zeros(64)])
        v = np.concatenate([np.zeros(64), np.linspace(0, H - 1, 64), np.full(64, H - 1.0), np.linspace(0, H - 1, 64)])
        ideal = _undistort_px(np.stack([u, v], 1), self.K, self.dist)
        over = np.maximum.reduce([-ideal[:, 0], -ideal[:, 1], ideal[:, 0] - (W - 1), ideal[:, 1] - (H - 1)])
        return int(math.ceil(max(0.0, over.max()))) + 8


@dataclass(frozen=True)
class CameraModel:
    """Switches and settings of the camera model applied to every render.

    Parameters
    ----------
    distortion, depth_of_field, motion_blur, noise : bool
    exposure_s : float, s
        Exposure time (motion blur), 10 ms.
    n_sub : int
        Renders averaged over the exposure when the scene moves.
    full_well_e : float, e-
    read_noise_e : float, e-
    gain_db : float, dB
        Sensor gain; more gain = fewer electrons for the same grey level = more noise.
    exposure_level : float, -
        Fraction of full scale a white (reflectance 1) surface reaches.
    black_dn : float, DN
        Black level offset.
    jpeg_quality : int or None
        Compress each frame as JPEG at this quality (1..100); None: lossless.
    """

    distortion: bool = True
    depth_of_field: bool = True
    motion_blur: bool = True
    noise: bool = True
    exposure_s: float = 0.010
    n_sub: int = 5
    full_well_e: float = 10500.0
    read_noise_e: float = 2.4
    gain_db: float = 0.0
    exposure_level: float = 0.85
    black_dn: float = 4.0
    jpeg_quality: int | None = None

    def __post_init__(self):
        if self.jpeg_quality is not None and not (1 <= int(self.jpeg_quality) <= 100):
            raise TwinInputError(f"jpeg_quality: expected 1..100 or None, found {self.jpeg_quality!r}")
        if int(self.n_sub) < 1:
            raise TwinInputError(f"n_sub: expected >= 1, found {self.n_sub!r}")
        for name in ("exposure_s", "full_well_e", "exposure_level"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise TwinInputError(f"camera model {name}: expected a value > 0, found {v!r}")

    @classmethod
    def ideal(cls) -> "CameraModel":
        """Everything off: the pinhole render, 8-bit."""
        return cls(distortion=False, depth_of_field=False, motion_blur=False, noise=False)


@dataclass(frozen=True)
class ChessboardMarker:
    """The printed 9x6 (inner corners) chessboard with a white quiet zone.

    Parameters
    ----------
    cols, rows : int
        Inner corners (9 x 6 -> 10 x 7 tiles).
    square_m : float, m
        Nominal tile length (what a user would measure or type in).
    print_scale : float, -
        True tile = square_m * print_scale (a printer scaling the page; the paper's
        mis-measured tile length).
    quiet_squares : float
        Width of the white quiet zone, in tiles.
    px_per_square : int
        Texture resolution.
    black, white : float, -
        Reflectances of the print.
    thickness_m : float, m
    """

    cols: int = 9
    rows: int = 6
    square_m: float = 0.010
    print_scale: float = 1.0
    quiet_squares: float = 1.0
    px_per_square: int = 160
    black: float = 0.06
    white: float = 0.94
    thickness_m: float = 0.003

    @property
    def true_square_m(self) -> float:
        return self.square_m * self.print_scale

    @property
    def half_size_m(self) -> tuple[float, float]:
        """Half width (x, along cols) and half height (y) of the printed sheet, m."""
        s = self.true_square_m
        return ((self.cols + 1 + 2 * self.quiet_squares) * s / 2,
                (self.rows + 1 + 2 * self.quiet_squares) * s / 2)

    def corners_body(self) -> np.ndarray:
        """Inner corners in the marker body frame, shape (cols*rows, 3), m.

        Body frame: origin at the centre of the corner grid on the printed surface,
        x along the cols, y across them, z out of the print. The order is the one
        :mod:`vision` reports (OpenCV's, corner 0 beside a black corner tile): along
        +x, rows from +y to -y. The vision board frame is therefore this body frame
        turned 180 deg about x (see :data:`BODY_TO_BOARD`).
        """
        s = self.true_square_m
        j, i = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        return np.stack([(j.ravel() - (self.cols - 1) / 2) * s,
                         ((self.rows - 1) / 2 - i.ravel()) * s, np.zeros(j.size)], axis=1)

    def outline_body(self) -> np.ndarray:
        """The four sheet corners in the body frame, shape (4, 3), m."""
        hx, hy = self.half_size_m
        return np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]])

    def texture(self) -> np.ndarray:
        """RGB texture of the sheet, shape (h, w, 3), uint8."""
        p, q = self.px_per_square, self.quiet_squares
        nx, ny = self.cols + 1, self.rows + 1
        qp = int(round(q * p))
        w, h = nx * p + 2 * qp, ny * p + 2 * qp
        img = np.full((h, w), int(round(255 * self.white)), np.uint8)
        b = int(round(255 * self.black))
        for i in range(ny):
            for j in range(nx):
                if (i + j) % 2 == 0:
                    img[qp + i * p: qp + (i + 1) * p, qp + j * p: qp + (j + 1) * p] = b
        return np.repeat(img[:, :, None], 3, axis=2)


@dataclass(frozen=True)
class StereoRig:
    """Placement of the two cameras.

    Both cameras look at ``target_m`` from ``distance_m``, symmetric about the
    direction ``facing`` (from the target towards the rig), ``angle_deg`` apart in the
    plane normal to ``up``. Left is the camera on the -x side seen from behind the rig.
    """

    distance_m: float = 0.35
    angle_deg: float = 90.0
    target_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    facing: tuple[float, float, float] = (0.0, 1.0, 0.0)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    left: CameraOptics = field(default_factory=CameraOptics)
    right: CameraOptics = field(default_factory=lambda: CameraOptics(k1=-0.07, k2=0.10, p1=-1.5e-4, p2=1e-4,
                                                                     k4=0.03))

    def binned(self, n: int) -> "StereoRig":
        return replace(self, left=self.left.binned(n), right=self.right.binned(n))

    def camera_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """World pose (position m, rotation cv-camera -> world (3, 3)) of left and right."""
        n = _unit(self.facing)
        up = _unit(np.asarray(self.up) - np.dot(self.up, n) * n)
        side = np.cross(n, up)
        T = np.asarray(self.target_m, float)
        out = []
        a = math.radians(self.angle_deg / 2)
        for sgn in (+1, -1):              # seen from behind the rig, +side is on the left
            d = math.cos(a) * n + sgn * math.sin(a) * side
            pos = T + self.distance_m * d
            z = -d                        # optical axis towards the target
            x = _unit(np.cross(-up, z))   # x = y cross z with y (image down) = -up
            y = np.cross(z, x)
            out.append((pos, np.stack([x, y, z], axis=1)))
        return out


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n == 0:
        raise TwinInputError(f"direction: expected a non-zero vector, found {v.tolist()}")
    return v / n


def _mat_to_quat(Rm: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(Rm, float).ravel())
    return q


# -- adding the rig to a spec ---------------------------------------------------------
@dataclass(frozen=True)
class RigNames:
    """Names of what :func:`add_stereo_rig` added (use them to address the model)."""

    cam_left: str
    cam_right: str
    marker_body: str
    marker_geom: str
    rig: StereoRig
    marker: ChessboardMarker
    margins_px: tuple[int, int]


def add_stereo_rig(spec: mujoco.MjSpec, rig: StereoRig | None = None,
                   marker: ChessboardMarker | None = None, *, prefix: str = "",
                   marker_parent=None, marker_pos=(0.0, 0.0, 0.0), marker_quat=None) -> RigNames:
    """Add the two cameras and the chessboard marker to ``spec``.

    Parameters
    ----------
    spec : mujoco.MjSpec
        Edited in place; its offscreen buffer is enlarged and the headlight set to
        uniform ambient light (the marker is lit evenly, as by the bench's diffuse LEDs).
    rig : StereoRig, optional
    marker : ChessboardMarker, optional
    prefix : str
        Prepended to every added name.
    marker_parent : mujoco.MjsBody, optional
        Body that carries the marker; None adds the marker as a mocap body of the world
        (set ``data.mocap_pos/quat`` to place it).
    marker_pos : (3,), m, and marker_quat : (4,) (w, x, y, z), optional
        Marker body pose in its parent. Default orientation: the print faces the rig
        (body z along ``rig.facing``, body x along the rig's side direction).

    Returns
    -------
    RigNames
    """
    rig = rig or StereoRig()
    marker = marker or ChessboardMarker()
    if not isinstance(spec, mujoco.MjSpec):
        raise TwinInputError(f"spec: expected a mujoco.MjSpec, found {type(spec).__name__}")
    ml, mr = rig.left.margin_px(), rig.right.margin_px()
    g = spec.visual.global_
    g.offwidth = max(int(g.offwidth), rig.left.width_px + 2 * ml, rig.right.width_px + 2 * mr)
    g.offheight = max(int(g.offheight), rig.left.height_px + 2 * ml, rig.right.height_px + 2 * mr)
    spec.visual.quality.offsamples = max(int(spec.visual.quality.offsamples), 8)
    hl = spec.visual.headlight
    hl.ambient, hl.diffuse, hl.specular = [1.0, 1.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]

    names = []
    for side, (pos, Rcv), optics, m in zip(("left", "right"), rig.camera_poses(),
                                            (rig.left, rig.right), (ml, mr)):
        Rmj = Rcv @ _MJ_TO_CV   # MuJoCo camera axes in world
        cam = spec.worldbody.add_camera(name=f"{prefix}cam_{side}", pos=pos.tolist(),
                                        quat=_mat_to_quat(Rmj).tolist())
        W, H = optics.width_px + 2 * m, optics.height_px + 2 * m
        cam.sensor_size = [W * optics.pixel_m, H * optics.pixel_m]
        cam.focal_length = [optics.focal_m, optics.focal_m]
        cam.resolution = [W, H]
        names.append(cam.name)

    tex_img = marker.texture()
    tex = spec.add_texture(name=f"{prefix}chessboard", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           width=tex_img.shape[1], height=tex_img.shape[0], nchannel=3)
    tex.data = tex_img.tobytes()
    mat = spec.add_material(name=f"{prefix}chessboard")
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    mat.specular, mat.shininess, mat.reflectance = 0.0, 0.0, 0.0
    if marker_quat is None:
        n = _unit(rig.facing)
        up = _unit(np.asarray(rig.up) - np.dot(rig.up, n) * n)
        x = np.cross(n, up)
        marker_quat = _mat_to_quat(np.stack([x, np.cross(n, x), n], axis=1))
    if marker_parent is None:
        body = spec.worldbody.add_body(name=f"{prefix}marker", mocap=True, pos=list(marker_pos),
                                       quat=list(marker_quat))
    else:
        body = marker_parent.add_body(name=f"{prefix}marker", pos=list(marker_pos), quat=list(marker_quat))
    hx, hy = marker.half_size_m
    t = marker.thickness_m
    geom = body.add_geom(name=f"{prefix}marker_print", type=mujoco.mjtGeom.mjGEOM_BOX,
                         size=[hx, hy, t / 2], pos=[0, 0, -t / 2], material=mat.name,
                         mass=0.05, contype=0, conaffinity=0)
    return RigNames(names[0], names[1], body.name, geom.name, rig, marker, (ml, mr))


# -- distortion maps ------------------------------------------------------------------
_CRIT = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 1e-12)


def _undistort_px(pts: np.ndarray, K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Distorted pixels -> ideal (pinhole) pixels of the same K, (N, 2)."""
    return cv2.undistortPoints(np.asarray(pts, np.float64).reshape(-1, 1, 2), K, D, None, None, K,
                               _CRIT).reshape(-1, 2)


@lru_cache(maxsize=8)
def _distortion_map(optics: CameraOptics, margin: int) -> tuple[np.ndarray, np.ndarray]:
    """Remap tables: distorted output pixel (W x H) -> ideal render pixel (with margin).

    Solved exactly on a grid every 8 px and interpolated by a bicubic spline (the map
    is smooth; the interpolation error is below 1e-4 px).
    """
    from scipy.interpolate import RectBivariateSpline

    W, H, step = optics.width_px, optics.height_px, 8
    gx = np.arange(-step, W - 1 + 2 * step, step, dtype=np.float64)
    gy = np.arange(-step, H - 1 + 2 * step, step, dtype=np.float64)
    u, v = np.meshgrid(gx, gy)
    ideal = _undistort_px(np.stack([u.ravel(), v.ravel()], 1), optics.K, optics.dist)
    ideal = ideal.reshape(len(gy), len(gx), 2)
    xs, ys = np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64)
    mx = RectBivariateSpline(gy, gx, ideal[..., 0])(ys, xs) + margin
    my = RectBivariateSpline(gy, gx, ideal[..., 1])(ys, xs) + margin
    return mx.astype(np.float32), my.astype(np.float32)


# -- frames and the renderer ----------------------------------------------------------
@dataclass
class StereoFrame:
    """One synchronous stereo pair with its ground truth.

    Attributes
    ----------
    left, right : ndarray, shape (H, W), uint8
    t : float, s
        Centre of the exposure.
    marker_pos_m : ndarray, shape (3,), m
        Centre of the corner grid, world frame (exact).
    marker_R : ndarray, shape (3, 3)
        Marker body -> world rotation (exact).
    corners_true_l, corners_true_r : ndarray, shape (N, 2), px
        Exact projections of the inner corners through the true (distorted) cameras.
    """

    left: np.ndarray
    right: np.ndarray
    t: float
    marker_pos_m: np.ndarray
    marker_R: np.ndarray
    corners_true_l: np.ndarray
    corners_true_r: np.ndarray


class StereoRenderer:
    """Render both cameras of a compiled model and apply the camera model.

    Parameters
    ----------
    model : mujoco.MjModel
        Compiled from a spec to which :func:`add_stereo_rig` was applied.
    names : RigNames
        What :func:`add_stereo_rig` returned.
    camera_model : CameraModel, optional
    seed : int
        Seeds the noise generator (frames are reproducible for a seed and call order).
    """

    def __init__(self, model: mujoco.MjModel, names: RigNames, camera_model: CameraModel | None = None,
                 seed: int = 0):
        self.model = model
        self.names = names
        self.camera_model = camera_model or CameraModel()
        self.rng = np.random.default_rng(seed)
        self.optics = (names.rig.left, names.rig.right)
        self.cam_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, n)
                        for n in (names.cam_left, names.cam_right)]
        if min(self.cam_ids) < 0:
            raise TwinInputError(f"names: expected cameras {names.cam_left!r}, {names.cam_right!r} "
                                 "in the model, found none")
        self.marker_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.marker_body)
        self._renderers = {}
        self._scratch = mujoco.MjData(model)
        focus = []
        for (pos, _), o in zip(names.rig.camera_poses(), self.optics):
            focus.append(o.focus_m if o.focus_m is not None else names.rig.distance_m)
        self.focus_m = tuple(focus)

    def _renderer(self, side: int) -> mujoco.Renderer:
        o, m = self.optics[side], self.names.margins_px[side]
        key = (o.width_px + 2 * m, o.height_px + 2 * m)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(self.model, key[1], key[0])
        return self._renderers[key]

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- truth ------------------------------------------------------------------------
    def camera_pose_world(self, data: mujoco.MjData, side: int) -> tuple[np.ndarray, np.ndarray]:
        """(position m (3,), rotation cv-camera -> world (3, 3)) of camera ``side`` (0 left)."""
        i = self.cam_ids[side]
        return data.cam_xpos[i].copy(), data.cam_xmat[i].reshape(3, 3) @ _MJ_TO_CV

    def true_stereo(self, data: mujoco.MjData) -> dict:
        """True parameters in OpenCV's convention: K1, D1, K2, D2, R, T (X_r = R X_l + T)."""
        pl, Rl = self.camera_pose_world(data, 0)
        pr, Rr = self.camera_pose_world(data, 1)
        R = Rr.T @ Rl
        T = Rr.T @ (pl - pr)
        o1, o2 = self.optics
        return {"K1": o1.K, "D1": o1.dist, "K2": o2.K, "D2": o2.dist, "R": R, "T": T,
                "baseline_m": float(np.linalg.norm(T)), "image_size": (o1.width_px, o1.height_px)}

    def marker_truth(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Exact marker pose: grid centre (3,) m and rotation body -> world (3, 3)."""
        return data.xpos[self.marker_id].copy(), data.xmat[self.marker_id].reshape(3, 3).copy()

    def project_true(self, data: mujoco.MjData, side: int, P_world: np.ndarray) -> np.ndarray:
        """Project world points through the true distorted camera, (N, 2) px."""
        pos, Rc = self.camera_pose_world(data, side)
        Xc = (np.asarray(P_world, float) - pos) @ Rc
        o = self.optics[side]
        D = o.dist if self.camera_model.distortion else np.zeros(8)
        p, _ = cv2.projectPoints(Xc.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), o.K, D)
        return p.reshape(-1, 2)

    # -- rendering ----------------------------------------------------------------------
    def render_ideal(self, data: mujoco.MjData, side: int, *, depth: bool = False):
        """Pinhole render of camera ``side`` with margin: grey float32 in [0, 1] (and depth, m)."""
        r = self._renderer(side)
        cam = self.cam_ids[side]
        r.update_scene(data, camera=cam)
        rgb = r.render()
        grey = rgb[..., 1].astype(np.float32) / 255.0
        z = None
        if depth:
            r.enable_depth_rendering()
            r.update_scene(data, camera=cam)
            z = r.render().astype(np.float32)
            r.disable_depth_rendering()
        return grey, z

    def _exposure(self, data: mujoco.MjData, side: int, need_depth: bool):
        cm = self.camera_model
        moving = cm.motion_blur and cm.n_sub > 1 and np.any(np.abs(data.qvel) > 0)
        if not moving:
            return self.render_ideal(data, side, depth=need_depth)
        d = self._scratch
        acc, z0 = None, None
        for k, tau in enumerate((np.arange(cm.n_sub) + 0.5) / cm.n_sub - 0.5):
            d.qpos[:] = data.qpos
            mujoco.mj_integratePos(self.model, d.qpos, data.qvel, float(tau * cm.exposure_s))
            d.mocap_pos[:], d.mocap_quat[:] = data.mocap_pos, data.mocap_quat
            mujoco.mj_kinematics(self.model, d)
            mujoco.mj_comPos(self.model, d)
            mujoco.mj_camlight(self.model, d)
            g, z = self.render_ideal(d, side, depth=need_depth and k == cm.n_sub // 2)
            acc = g if acc is None else acc + g
            z0 = z if z is not None else z0
        return acc / cm.n_sub, z0

    def _dof(self, img: np.ndarray, z: np.ndarray, side: int) -> np.ndarray:
        o = self.optics[side]
        f, zf, A = o.focal_m, self.focus_m[side], o.focal_m / o.f_number
        fg = np.isfinite(z) & (z > f * 1.01) & (z < 4.0 * zf)   # rendered geometry, not sky
        if not fg.any():
            return img
        ys, xs = np.nonzero(fg.any(axis=1))[0], np.nonzero(fg.any(axis=0))[0]
        pad = 24
        y0, y1 = max(0, ys[0] - pad), min(img.shape[0], ys[-1] + pad + 1)
        x0, x1 = max(0, xs[0] - pad), min(img.shape[1], xs[-1] + pad + 1)
        sub, zz = img[y0:y1, x0:x1], z[y0:y1, x0:x1]
        zz = np.where(fg[y0:y1, x0:x1], zz, zf)
        c_px = A * f * np.abs(zz - zf) / (zz * (zf - f)) / o.pixel_m     # CoC diameter, px
        sigma = np.minimum(c_px / 4.0, 6.0).astype(np.float32)           # disk -> Gaussian
        levels = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0], np.float32)
        lo = int(np.clip(np.searchsorted(levels, sigma.min(), side="right") - 1, 0, len(levels) - 2))
        hi = int(np.clip(np.searchsorted(levels, sigma.max(), side="left"), 1, len(levels) - 1))
        out = np.zeros_like(sub)
        for k in range(lo, hi + 1):   # hat-function weights: linear blend of neighbouring levels
            left = levels[k - 1] if k > 0 else levels[k] - 1.0
            right = levels[k + 1] if k + 1 < len(levels) else levels[k] + 1.0
            w = np.where(sigma <= levels[k], (sigma - left) / (levels[k] - left),
                         (right - sigma) / (right - levels[k]))
            w = np.clip(w, 0, 1)
            if k == len(levels) - 1:
                w = np.where(sigma >= levels[k], 1.0, w)
            b = sub if levels[k] == 0 else cv2.GaussianBlur(sub, (0, 0), float(levels[k]))
            out += w * b
        res = img.copy()
        res[y0:y1, x0:x1] = out
        return res

    def apply_camera_model(self, ideal: np.ndarray, z: np.ndarray | None, side: int) -> np.ndarray:
        """Ideal grey render (with margin) -> the camera's 8-bit image (H, W).

        Applies depth of field (needs ``z``), distortion, noise and JPEG as switched
        in :attr:`camera_model`; draws noise from the renderer's seeded generator.
        """
        cm, o, m = self.camera_model, self.optics[side], self.names.margins_px[side]
        img = ideal
        if cm.depth_of_field and z is not None:
            img = self._dof(img, z, side)
        if cm.distortion and o.distorted:
            mx, my = _distortion_map(o, m)
            img = cv2.remap(img, mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
        elif m:
            img = img[m:m + o.height_px, m:m + o.width_px]
        gain = 10 ** (cm.gain_db / 20.0)
        dn_per_e = 255.0 / cm.full_well_e * gain
        e = np.clip(img, 0, None) * (cm.full_well_e * cm.exposure_level / gain)   # mean electrons
        if cm.noise:   # shot noise (Poisson, Gaussian limit: e >> 1) and read noise in one draw
            e = e + np.sqrt(e + cm.read_noise_e ** 2) * self.rng.standard_normal(e.shape, dtype=np.float32)
        dn = cm.black_dn + e * dn_per_e
        out = np.clip(np.rint(dn), 0, 255).astype(np.uint8)
        if cm.jpeg_quality is not None:
            ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(cm.jpeg_quality)])
            out = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
        return out

    def render(self, data: mujoco.MjData, n_frames: int = 1) -> list[StereoFrame]:
        """Render ``n_frames`` stereo pairs of the current state.

        The optical part (motion blur, depth of field, distortion) is computed once;
        each frame then gets its own sensor noise (and JPEG), as consecutive exposures
        of a scene at rest would. Call again per time step for moving scenes.

        Returns
        -------
        list of StereoFrame
        """
        if int(n_frames) < 1:
            raise TwinInputError(f"n_frames: expected >= 1, found {n_frames!r}")
        cm = self.camera_model
        optical = []
        for side in (0, 1):
            g, z = self._exposure(data, side, cm.depth_of_field)
            optical.append((g, z))
        pos, Rm = self.marker_truth(data)
        P = pos + self.names.marker.corners_body() @ Rm.T
        truth = (self.project_true(data, 0, P), self.project_true(data, 1, P))
        frames = []
        for _ in range(int(n_frames)):
            imgs = [self.apply_camera_model(g, z, side) for side, (g, z) in enumerate(optical)]
            frames.append(StereoFrame(imgs[0], imgs[1], float(data.time), pos, Rm, *truth))
        return frames


# -- identification sets ----------------------------------------------------------------
@dataclass
class CalibrationSet:
    """Rendered views for camera identification, with the true camera parameters.

    Attributes
    ----------
    stereo_pairs : list of (left, right) uint8 images
    single_left, single_right : list of uint8 images
    truth : dict
        :meth:`StereoRenderer.true_stereo`.
    poses : list of (kind, position (3,) m, quat (4,))
        Where the board was for each view; kind is "stereo", "left" or "right".
    """

    stereo_pairs: list
    single_left: list
    single_right: list
    truth: dict
    poses: list


def _visible(renderer, data, side, P_world, normal, margin_px=12.0, max_angle_deg=60.0) -> bool:
    pos, Rc = renderer.camera_pose_world(data, side)
    Xc = (P_world - pos) @ Rc
    if np.any(Xc[:, 2] <= 0.05):
        return False
    to_cam = _unit(pos - P_world.mean(axis=0))
    if np.degrees(np.arccos(np.clip(np.dot(normal, to_cam), -1, 1))) > max_angle_deg:
        return False
    uv = renderer.project_true(data, side, P_world)
    o = renderer.optics[side]
    return bool(np.all((uv >= margin_px) & (uv <= [o.width_px - 1 - margin_px, o.height_px - 1 - margin_px])))


def _rot(axis, ang) -> np.ndarray:
    return cv2.Rodrigues(_unit(axis) * ang)[0]


def calibration_poses(renderer: "StereoRenderer", data: mujoco.MjData, *, n_single: int = 8,
                      n_stereo: int = 15, seed: int = 0, max_tries: int = 4000) -> list:
    """Board poses for an identification set, as the paper advises.

    Single views of each camera put the board in turn into the four image corners (of
    12 random placements that fit, the one whose inner corners reach closest to the
    image corner), at 0.85-1.3 x the working distance, tilted up to 40 deg; stereo
    views spread the board over the common working volume, tilted up to 25 deg.

    Returns
    -------
    list of (kind, position (3,) m, quat (4,) w-x-y-z, marker body in world)
    """
    rng = np.random.default_rng(seed)
    rig, mk = renderer.names.rig, renderer.names.marker
    outline = mk.outline_body()
    out = []

    def body_R(normal, roll, ref_x):
        z = _unit(normal)
        x = _unit(ref_x - np.dot(ref_x, z) * z)
        x = _rot(z, roll) @ x
        return np.stack([x, np.cross(z, x), z], axis=1)

    def tilt(n, max_deg):
        a = rng.normal(size=3)
        a -= np.dot(a, n) * n
        return _rot(a, math.radians(rng.uniform(0.3, 1.0) * max_deg)) @ n

    quadrants = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
    corners_b = mk.corners_body()
    for side, kind in ((0, "left"), (1, "right")):
        o = renderer.optics[side]
        pos_c, Rc = renderer.camera_pose_world(data, side)
        made, tries = 0, 0
        while made < n_single and tries < max_tries:
            qu, qv = quadrants[made % len(quadrants)]
            goal = np.array([qu * (o.width_px - 1), qv * (o.height_px - 1)])   # the image corner
            best, n_ok = None, 0
            while n_ok < 12 and tries < max_tries:   # of 12 placements, keep the one reaching furthest
                tries += 1
                uv = (np.array([0.5 * qu + 0.25, 0.5 * qv + 0.25]) + rng.uniform(-0.25, 0.25, 2)) \
                    * [o.width_px, o.height_px]
                depth = rig.distance_m * rng.uniform(0.85, 1.3)
                ray = np.linalg.solve(o.K, [uv[0], uv[1], 1.0])
                P = pos_c + Rc @ (ray * depth)
                n = tilt(_unit(pos_c - P), 40.0)
                Rb = body_R(n, rng.uniform(-0.3, 0.3), Rc[:, 0])
                if _visible(renderer, data, side, P + outline @ Rb.T, n, max_angle_deg=55):
                    n_ok += 1
                    reach = np.min(np.linalg.norm(renderer.project_true(data, side, P + corners_b @ Rb.T)
                                                  - goal, axis=1))
                    if best is None or reach < best[0]:
                        best = (reach, P, Rb)
            if best is not None:
                out.append((kind, best[1], _mat_to_quat(best[2])))
                made += 1
        if made < n_single:
            raise TwinInputError(f"n_single: could place only {made} of {n_single} views for the "
                                 f"{kind} camera; check the rig geometry")
    facing = _unit(rig.facing)
    up = _unit(np.asarray(rig.up) - np.dot(rig.up, facing) * facing)
    made, tries = 0, 0
    while made < n_stereo and tries < max_tries:
        tries += 1
        P = np.asarray(rig.target_m) + rng.uniform(-1, 1, 3) * rig.distance_m * np.array([0.12, 0.12, 0.12])
        n = tilt(facing, 25.0)
        Rb = body_R(n, rng.uniform(-0.25, 0.25), np.cross(facing, up))
        Pw = P + outline @ Rb.T
        if all(_visible(renderer, data, s, Pw, n, max_angle_deg=62) for s in (0, 1)):
            out.append(("stereo", P, _mat_to_quat(Rb)))
            made += 1
    if made < n_stereo:
        raise TwinInputError(f"n_stereo: could place only {made} of {n_stereo} stereo views")
    return out


def render_calibration_set(renderer: "StereoRenderer", data: mujoco.MjData, *, n_single: int = 8,
                           n_stereo: int = 15, seed: int = 0, progress=None) -> CalibrationSet:
    """Render an identification set with a mocap marker (see :func:`calibration_poses`).

    Parameters
    ----------
    renderer : StereoRenderer
        Its marker must be a mocap body (``add_stereo_rig(..., marker_parent=None)``).
    data : mujoco.MjData
        Moved through the poses (mocap) and left at the last one.
    progress : callable, optional
        Called with the number of views rendered so far.
    """
    model = renderer.model
    mocap = int(model.body_mocapid[renderer.marker_id])
    if mocap < 0:
        raise TwinInputError(f"renderer: expected the marker body {renderer.names.marker_body!r} to be "
                             "a mocap body for identification sets, found a body fixed to a parent")
    mujoco.mj_forward(model, data)
    poses = calibration_poses(renderer, data, n_single=n_single, n_stereo=n_stereo, seed=seed)
    pairs, sl, sr = [], [], []
    for k, (kind, P, q) in enumerate(poses):
        data.mocap_pos[mocap], data.mocap_quat[mocap] = P, q
        mujoco.mj_forward(model, data)
        if kind == "stereo":
            f = renderer.render(data)[0]
            pairs.append((f.left, f.right))
        else:
            side = 0 if kind == "left" else 1
            g, z = renderer._exposure(data, side, renderer.camera_model.depth_of_field)
            (sl if side == 0 else sr).append(renderer.apply_camera_model(g, z, side))
        if progress:
            progress(k + 1)
    return CalibrationSet(pairs, sl, sr, renderer.true_stereo(data), poses)
