"""``sensor_msgs/Image`` <-> numpy without cv_bridge (pure: works on the message's fields, no ROS import).

Entry points
------------
:func:`image_from_fields`
    ``(encoding, height, width, step, data)`` to a uint8 array: ``bgr8`` and ``rgb8`` give BGR
    (H, W, 3), ``mono8`` gives grey (H, W); rows padded to ``step`` bytes are handled.
:func:`image_to_fields`
    A grey or BGR uint8 array to ``(encoding, height, width, step, data)``.
:data:`SUPPORTED_ENCODINGS`
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .exceptions import ImageError

#: Encodings accepted from an image topic, with their channel counts.
SUPPORTED_ENCODINGS: dict[str, int] = {"bgr8": 3, "rgb8": 3, "mono8": 1}


def image_from_fields(
    encoding: str,
    height: int,
    width: int,
    step: int,
    data: bytes | bytearray | memoryview | NDArray[np.uint8],
) -> NDArray[np.uint8]:
    """Decode the fields of a ``sensor_msgs/Image``.

    Parameters
    ----------
    encoding : str
        ``bgr8``, ``rgb8`` or ``mono8``.
    height, width : int
        Image size, px.
    step : int
        Bytes per row (>= width * channels; rows may be padded).
    data : bytes-like
        ``height * step`` bytes.

    Returns
    -------
    ndarray, shape (H, W, 3) BGR or (H, W) grey, uint8

    Raises
    ------
    ImageError
        Unsupported encoding, or sizes that do not fit the data.
    """
    ch = SUPPORTED_ENCODINGS.get(encoding)
    if ch is None:
        raise ImageError(
            f"image encoding {encoding!r} is not supported; use one of {sorted(SUPPORTED_ENCODINGS)}"
        )
    if height <= 0 or width <= 0 or step < width * ch:
        raise ImageError(
            f"image of {width}x{height} px, {encoding}, has step {step} < width * channels = {width * ch}"
        )
    buf = np.frombuffer(
        memoryview(data) if not isinstance(data, np.ndarray) else data.tobytes(), dtype=np.uint8
    )
    if buf.size < height * step:
        raise ImageError(f"image data holds {buf.size} bytes, need height * step = {height * step}")
    rows = buf[: height * step].reshape(height, step)[:, : width * ch]
    if ch == 1:
        return np.ascontiguousarray(rows.reshape(height, width))
    img = rows.reshape(height, width, 3)
    if encoding == "rgb8":
        img = img[:, :, ::-1]
    return np.ascontiguousarray(img)


def image_to_fields(image: NDArray[np.uint8]) -> tuple[str, int, int, int, bytes]:
    """Encode a grey (H, W) or BGR (H, W, 3) uint8 image as ``(encoding, height, width, step, data)``."""
    if image.dtype != np.uint8 or image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ImageError(f"cannot encode an image of shape {image.shape} and dtype {image.dtype}")
    h, w = image.shape[:2]
    if image.ndim == 2:
        return "mono8", h, w, w, np.ascontiguousarray(image).tobytes()
    return "bgr8", h, w, 3 * w, np.ascontiguousarray(image).tobytes()
