"""Synthetic chessboard images with exactly known corners (numpy + OpenCV only).

For tests and examples of :mod:`vision` without a renderer: a pinhole camera K looks at
the board at pose (R, t); each output pixel is the average of ``ss x ss``
jittered sub-pixel samples of the ideal print (tiles + white quiet zone on a grey background),
so the corners' true positions are the exact projections of the board model.
"""
from __future__ import annotations

import cv2
import numpy as np

from .board import Board


def board_image(K: np.ndarray, rvec, tvec, board: Board | None = None, size=(640, 480), *,
                ss: int = 4, quiet_squares: float = 1.0, black: int = 20, white: int = 235,
                background: int = 90, seed: int = 0, jitter: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Render the board seen by a pinhole camera.

    Parameters
    ----------
    K : ndarray, shape (3, 3), px
    rvec, tvec : (3,), -, m
        Board frame -> camera frame (OpenCV's solvePnP convention; board frame of
        :class:`vision.Board`: corner 0 at the origin, z into the print).
    size : (W, H), px
    ss : int
        Supersampling per axis (stratified, jittered with ``seed``).
    seed : int
    jitter : bool
        False: regular sub-pixel grid (exact for edges on pixel boundaries).

    Returns
    -------
    img : ndarray, shape (H, W), uint8
    corners : ndarray, shape (N, 2), px
        Exact projections of the inner corners (OpenCV pixel convention).
    """
    board = board or Board()
    W, H = size
    Rm = cv2.Rodrigues(np.asarray(rvec, float).reshape(3, 1))[0]
    t = np.asarray(tvec, float).ravel()
    Hm = K @ np.column_stack([Rm[:, 0], Rm[:, 1], t])      # board (a, b, 1) -> pixel
    Hi = np.linalg.inv(Hm)
    # stratified (jittered) sub-pixel samples: edges aligned with the pixel grid would
    # otherwise be quantised to 1/ss px; jitter turns that into noise that averages out
    rng = np.random.default_rng(seed)
    uu, vv = np.meshgrid(np.arange(W * ss, dtype=float), np.arange(H * ss, dtype=float))
    off_u = rng.uniform(0, 1, uu.shape) if jitter else 0.5
    off_v = rng.uniform(0, 1, vv.shape) if jitter else 0.5
    uu = (uu + off_u) / ss - 0.5
    vv = (vv + off_v) / ss - 0.5
    p = Hi @ np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)])
    a, b = p[0] / p[2], p[1] / p[2]
    s = board.square_m
    ia, ib = np.floor(a / s + 1.0), np.floor(b / s + 1.0)   # tile index, -1 .. cols
    inside = (ia >= 0) & (ia <= board.cols) & (ib >= 0) & (ib <= board.rows)
    sheet = ((a / s >= -1 - quiet_squares) & (a / s <= board.cols + quiet_squares)
             & (b / s >= -1 - quiet_squares) & (b / s <= board.rows + quiet_squares) & (p[2] > 0))
    val = np.full(a.shape, float(background))
    val[sheet] = white
    dark = inside & ((ia + ib) % 2 == 0)
    val[dark & sheet] = black
    hi = val.reshape(H * ss, W * ss).astype(np.float32)
    img = cv2.resize(hi, (W, H), interpolation=cv2.INTER_AREA)
    P = board.object_points().astype(np.float64)
    c, _ = cv2.projectPoints(P.reshape(-1, 1, 3), rvec, tvec, K, None)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), c.reshape(-1, 2)


def look_at_pose(distance_m: float, tilt_x_rad: float = 0.0, tilt_y_rad: float = 0.0,
                 roll_rad: float = 0.0, offset_m=(0.0, 0.0), board: Board | None = None):
    """A board pose (rvec, tvec) with the board centre at ``distance_m`` on the optical axis.

    The board is turned by ``tilt_x``, ``tilt_y`` (about the board's own x, y axes) and
    ``roll`` (about its normal), then shifted by ``offset_m`` (x, y) in the camera frame.
    """
    board = board or Board()
    R = (cv2.Rodrigues(np.array([tilt_x_rad, 0, 0], float))[0] @ cv2.Rodrigues(np.array([0, tilt_y_rad, 0], float))[0]
         @ cv2.Rodrigues(np.array([0, 0, roll_rad], float))[0])
    c = board.centre_offset()
    t = np.array([offset_m[0], offset_m[1], distance_m]) - R @ c
    return cv2.Rodrigues(R)[0].ravel(), t
