"""Undistort, triangulate and fit the marker pose from all corners.

Frames: points are expressed in the left camera frame (OpenCV: x right, y down,
z along the optical axis), m. The marker position is the centroid of the triangulated
inner corners (the paper: "all corners triangulated and averaged") = the centre of the
corner grid; the orientation is the rotation board frame -> left camera frame from a
least-squares rigid fit (Kabsch) of the board model to the triangulated corners.
"""
from __future__ import annotations

import cv2
import numpy as np

from .board import Board
from .calib import StereoCalibration
from .errors import VisionInputError

_UNDIST_CRIT = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 50, 1e-12)


def undistort(corners: np.ndarray, K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Pixel corners -> ideal normalised image coordinates.

    Parameters
    ----------
    corners : ndarray, shape (N, 2), px
    K : ndarray, shape (3, 3), px
    D : ndarray, shape (5,) or (8,)

    Returns
    -------
    ndarray, shape (N, 2), - (x/z, y/z)
    """
    c = np.asarray(corners, np.float64).reshape(-1, 1, 2)
    return cv2.undistortPoints(c, K, D, None, None, None, _UNDIST_CRIT).reshape(-1, 2)


def triangulate(calib: StereoCalibration, corners_l: np.ndarray, corners_r: np.ndarray) -> np.ndarray:
    """Triangulate matching corners of the left and right image.

    Parameters
    ----------
    calib : StereoCalibration
    corners_l, corners_r : ndarray, shape (N, 2), px

    Returns
    -------
    ndarray, shape (N, 3), m, in the left camera frame
    """
    corners_l = np.asarray(corners_l, np.float64).reshape(-1, 2)
    corners_r = np.asarray(corners_r, np.float64).reshape(-1, 2)
    if corners_l.shape != corners_r.shape:
        raise VisionInputError(f"corners_r: expected the shape of corners_l {corners_l.shape}, "
                               f"found {corners_r.shape}")
    n1 = undistort(corners_l, calib.K1, calib.D1)
    n2 = undistort(corners_r, calib.K2, calib.D2)
    Xh = cv2.triangulatePoints(calib.P1, calib.P2, n1.T, n2.T)
    return (Xh[:3] / Xh[3]).T


def fit_rigid(P_model: np.ndarray, P_meas: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares rigid fit P_meas ~ R P_model + t (Kabsch).

    Parameters
    ----------
    P_model, P_meas : ndarray, shape (N, 3), m

    Returns
    -------
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,), m
    rms_m : float, m
        RMS distance of the measured points from the fitted model.
    """
    A, B = np.asarray(P_model, float), np.asarray(P_meas, float)
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    Hm = (A - ca).T @ (B - cb)
    U, _, Vt = np.linalg.svd(Hm)
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ S @ U.T
    t = cb - R @ ca
    rms = float(np.sqrt(np.mean(np.sum((A @ R.T + t - B) ** 2, axis=1))))
    return R, t, rms


def rotmat_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z), w >= 0."""
    rv = cv2.Rodrigues(np.asarray(R, float))[0].ravel()
    ang = float(np.linalg.norm(rv))
    if ang < 1e-15:
        return np.array([1.0, 0, 0, 0])
    q = np.concatenate([[np.cos(ang / 2)], np.sin(ang / 2) * rv / ang])
    return q if q[0] >= 0 else -q


def reprojection_px(calib: StereoCalibration, X: np.ndarray, corners_l, corners_r) -> float:
    """RMS distance (px) between measured corners and the projections of points ``X``.

    Parameters
    ----------
    X : ndarray, shape (N, 3), m, left camera frame
    corners_l, corners_r : ndarray, shape (N, 2), px
    """
    X = np.asarray(X, np.float64).reshape(-1, 1, 3)
    pl, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), calib.K1, calib.D1)
    pr, _ = cv2.projectPoints(X, cv2.Rodrigues(calib.R)[0], calib.T, calib.K2, calib.D2)
    e = np.concatenate([pl.reshape(-1, 2) - corners_l, pr.reshape(-1, 2) - corners_r])
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))


def marker_pose(calib: StereoCalibration, board: Board, corners_l, corners_r):
    """Pose of the board from matched corners of both images.

    Returns
    -------
    position : ndarray, shape (3,), m
        Centroid of the triangulated corners (left camera frame).
    R : ndarray, shape (3, 3)
        Rotation board -> left camera.
    X : ndarray, shape (N, 3), m
        Triangulated corners.
    rms_fit_m : float, m
        RMS of the rigid fit of the board model to X (board flatness / tile length).
    """
    X = triangulate(calib, corners_l, corners_r)
    R, _, rms = fit_rigid(board.object_points().astype(np.float64), X)
    return X.mean(axis=0), R, X, rms
