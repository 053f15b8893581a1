"""Conversions between numpy arrays / files and the API's Image, MonoMap and Map.

Client-side argument errors are ValueError naming the argument; a malformed
map from the server is DepthError(DATA_LOSS), as in the C++ client.
"""
from __future__ import annotations

import os
from typing import Optional, Union

import grpc
import numpy as np

from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client.errors import DepthError
from depth_client.png16 import decode_png16, encode_png16

ImageInput = Union[np.ndarray, bytes, bytearray, memoryview, str, "os.PathLike[str]"]

# KITTI stores disparity x 256 in 16-bit PNGs; the server's default scale.
DEFAULT_PNG16_SCALE = 256.0

# What a call's maps are encoded as unless it says.
DEFAULT_ENCODING = "float32"

ENCODINGS = {
    "float32": pb.MAP_ENCODING_FLOAT32,
    "float16": pb.MAP_ENCODING_FLOAT16,
    "png16": pb.MAP_ENCODING_PNG16,
}


def encoding_of(name: str, field: str = "encoding") -> int:
    try:
        return ENCODINGS[name]
    except (KeyError, TypeError):
        raise ValueError(f"{field}: must be one of {', '.join(ENCODINGS)}, not {name!r}") from None


# The channel orders numpy colour images may come in: "rgb" (the API's,
# matplotlib's, PIL's) or "bgr" (OpenCV's cv2.imread).
COLOR_ORDERS = ("rgb", "bgr")
DEFAULT_COLOR_ORDER = "rgb"


def check_color_order(color_order: str) -> str:
    if color_order not in COLOR_ORDERS:
        raise ValueError(f"color_order: must be 'rgb' or 'bgr', not {color_order!r}")
    return color_order


def encode_image(image: ImageInput, field: str, color_order: str = DEFAULT_COLOR_ORDER) -> pb.Image:
    """numpy uint8 HxWx3 (in `color_order`; HxWx4 with alpha, dropped) -> RGB8,
    uint8 HxW -> GRAY8, uint16 HxW -> a 16-bit gray PNG (ENCODED); bytes ->
    ENCODED (a PNG/JPEG file's contents); str / PathLike -> that file's bytes,
    ENCODED (files say their own order)."""
    check_color_order(color_order)
    if isinstance(image, np.ndarray):
        if image.ndim == 3 and image.shape[2] == 1:
            image = image[:, :, 0]
        if image.dtype == np.uint16 and image.ndim == 2 and image.size:
            return pb.Image(format=pb.PIXEL_FORMAT_ENCODED, data=encode_png16(image))
        if image.dtype != np.uint8 or image.size == 0:
            raise ValueError(f"{field}: expected a non-empty uint8 array (or uint16 HxW gray), "
                             f"got {image.dtype} {image.shape}")
        if image.ndim == 2:
            fmt = pb.PIXEL_FORMAT_GRAY8
        elif image.ndim == 3 and image.shape[2] in (3, 4):
            fmt = pb.PIXEL_FORMAT_RGB8
            image = image[:, :, 2::-1] if color_order == "bgr" else image[:, :, :3]
        else:
            raise ValueError(f"{field}: expected HxW gray or HxWx3 colour, got shape {image.shape}")
        return pb.Image(format=fmt, data=np.ascontiguousarray(image).tobytes(),
                        width=image.shape[1], height=image.shape[0])
    if isinstance(image, (bytes, bytearray, memoryview)):
        if len(image) == 0:
            raise ValueError(f"{field}: empty image bytes")
        return pb.Image(format=pb.PIXEL_FORMAT_ENCODED, data=bytes(image))
    if isinstance(image, (str, os.PathLike)):
        try:
            with open(image, "rb") as f:
                data = f.read()
        except OSError as e:
            raise ValueError(f"{field}: cannot read {os.fspath(image)}: {e.strerror}") from e
        return pb.Image(format=pb.PIXEL_FORMAT_ENCODED, data=data)
    raise ValueError(f"{field}: expected a numpy array, bytes or a path, got {type(image).__name__}")


def encode_mono_map(mono: np.ndarray, field: str) -> pb.MonoMap:
    """A float32 HxW relative inverse depth map as a MonoMap."""
    if not isinstance(mono, np.ndarray) or mono.dtype != np.float32 or mono.ndim != 2 \
            or mono.size == 0:
        shape = getattr(mono, "shape", None)
        raise ValueError(f"{field}: expected a non-empty float32 HxW array, got "
                         f"{getattr(mono, 'dtype', type(mono).__name__)} {shape}")
    return pb.MonoMap(width=mono.shape[1], height=mono.shape[0],
                      data=np.ascontiguousarray(mono, dtype="<f4").tobytes())


def _data_loss(message: str) -> DepthError:
    return DepthError(grpc.StatusCode.DATA_LOSS, message)


def decode_map(wire: pb.Map) -> Optional[np.ndarray]:
    """A Map as float32 HxW (or HxWx3 with channels = 3); None when absent.

    Every map is read-only, whatever its encoding: FLOAT32 maps are views of
    the response's bytes, FLOAT16 and PNG16 ones converted (PNG16: stored /
    scale, 0 stored = invalid stays 0); .copy() gives a writable one.
    """
    values = _decode_map(wire)
    if values is not None:
        values.flags.writeable = False
    return values


def _decode_map(wire: pb.Map) -> Optional[np.ndarray]:
    if wire.width == 0 and wire.height == 0 and not wire.data:
        return None
    channels = wire.channels if wire.channels > 1 else 1
    if channels not in (1, 3):
        raise _data_loss(f"map with {wire.channels} channels; expected 1 or 3")
    shape = (wire.height, wire.width) if channels == 1 else (wire.height, wire.width, 3)
    count = wire.width * wire.height * channels
    encoding = wire.encoding or pb.MAP_ENCODING_FLOAT32
    if encoding in (pb.MAP_ENCODING_FLOAT32, pb.MAP_ENCODING_FLOAT16):
        dtype = np.dtype("<f4" if encoding == pb.MAP_ENCODING_FLOAT32 else "<f2")
        if len(wire.data) != count * dtype.itemsize:
            raise _data_loss(f"map payload of {len(wire.data)} bytes does not hold "
                             f"{wire.width}x{wire.height}x{channels} values")
        values = np.frombuffer(wire.data, dtype=dtype).reshape(shape)
        return values if encoding == pb.MAP_ENCODING_FLOAT32 else values.astype(np.float32)
    if encoding == pb.MAP_ENCODING_PNG16:
        if channels != 1:
            raise _data_loss("a PNG16 map must have one channel")
        try:
            stored = decode_png16(wire.data)
        except ValueError as e:
            raise _data_loss(f"PNG16 map payload: {e}") from e
        if stored.shape != shape:
            raise _data_loss(f"PNG16 map payload is {stored.shape[1]}x{stored.shape[0]}, "
                             f"not {wire.width}x{wire.height}")
        scale = wire.scale if wire.scale > 0 else DEFAULT_PNG16_SCALE
        # As OpenCV's convertTo: float32 stored x float32(1 / scale).
        return stored.astype(np.float32) * np.float32(1.0 / scale)
    raise _data_loss(f"unknown map encoding {encoding}")
