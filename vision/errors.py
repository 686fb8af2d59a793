"""Exception classes of :mod:`vision`.

Every public entry point rejects bad input with a :class:`VisionInputError` (a
``ValueError``) whose message names the argument, what was expected and what was found.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


class VisionInputError(ValueError):
    """An argument given to the vision code is malformed or out of range."""


class CalibrationError(VisionInputError):
    """A camera identification cannot be run or does not match the images it is used on."""


class CoverageWarning(UserWarning):
    """The calibration views do not cover the image (e.g. all near the centre)."""


def check_image(name: str, img, *, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Return ``img`` as a 2-D uint8 grey image, or raise naming ``name``.

    Parameters
    ----------
    name : str
        Argument name used in the message.
    img : ndarray, shape (H, W) or (H, W, 3), uint8 or float in [0, 1]
        The image; colour images are converted to grey (BGR order assumed).
    shape : tuple (H, W), optional
        Required image size in pixels.
    """
    import cv2

    if img is None:
        raise VisionInputError(f"{name}: expected an image array, found None")
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = cv2.cvtColor(a[..., :3].astype(np.uint8) if a.dtype != np.uint8 else a[..., :3],
                         cv2.COLOR_BGR2GRAY)
    if a.ndim != 2 or min(a.shape) < 16:
        raise VisionInputError(
            f"{name}: expected a 2-D grey image (H, W) of at least 16x16 px, found shape {a.shape}")
    if a.dtype != np.uint8:
        if np.issubdtype(a.dtype, np.floating):
            if not np.isfinite(a).all():
                raise VisionInputError(f"{name}: expected finite pixel values, found NaN/inf")
            a = np.clip(np.rint(a * 255.0 if a.max() <= 1.0 else a), 0, 255).astype(np.uint8)
        else:
            a = np.clip(a, 0, 255).astype(np.uint8)
    if shape is not None and tuple(a.shape) != tuple(shape):
        raise VisionInputError(
            f"{name}: expected an image of {shape[1]}x{shape[0]} px (W x H), "
            f"found {a.shape[1]}x{a.shape[0]}")
    return a


def read_image(path) -> np.ndarray:
    """Read an image file as grey uint8, raising :class:`VisionInputError` if unreadable.

    Parameters
    ----------
    path : str or Path
        Image file (any format OpenCV reads).

    Returns
    -------
    ndarray, shape (H, W), uint8
    """
    import cv2

    p = Path(path)
    if not p.is_file():
        raise VisionInputError(f"image path: expected an existing file, found {str(p)!r}")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise VisionInputError(f"image path: expected an image OpenCV can read, "
                               f"found an unreadable file {str(p)!r}")
    return img
