"""16-bit grayscale PNG encoding and decoding with zlib and numpy (no OpenCV).

PNG16 maps arrive as PNG files written by libpng, whose adaptive filtering
mixes all five row filters. Sub, Average and Paeth make each pixel depend on
its left, upper and upper-left neighbours, so pixels are reconstructed one
anti-diagonal at a time: every pixel of a diagonal at once, in numpy, in
width + height steps rather than one step per pixel.
"""
from __future__ import annotations

import struct
import zlib

import numpy as np

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunks(data: bytes):
    pos = len(_SIGNATURE)
    while pos + 8 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, pos)
        body = data[pos + 8:pos + 8 + length]
        if len(body) != length:
            raise ValueError("truncated PNG chunk")
        yield kind, body
        pos += 12 + length


def _unfilter(filtered: np.ndarray, height: int, width: int) -> np.ndarray:
    """Undoes the row filters of 16-bit gray rows (2 bytes per pixel)."""
    rows = filtered.reshape(height, 1 + 2 * width)
    kinds = rows[:, 0].astype(np.intp)
    if kinds.max(initial=0) > 4:
        raise ValueError("unknown PNG filter type")
    # A zero row above and a zero pixel left of the image: padded flat arrays
    # of pixels in which each anti-diagonal is one strided slice.
    stride = width + 1
    recon = np.zeros(((height + 1) * stride, 2), dtype=np.int16)
    value = np.zeros_like(recon)
    value.reshape(height + 1, stride, 2)[1:, 1:] = rows[:, 1:].reshape(height, width, 2)
    kind = np.zeros((height + 1, stride, 1), dtype=np.intp)
    kind[1:, 1:] = kinds[:, None, None]
    kind = kind.reshape(-1, 1)
    for k in range(width + height - 1):
        y0 = max(0, k - width + 1)
        # Pixel (y, x = k - y) sits at (y + 1) * stride + x + 1; successive y
        # along the diagonal are `width` apart.
        first = (y0 + 1) * stride + (k - y0) + 1
        last = (min(height - 1, k) + 1) * stride + (k - min(height - 1, k)) + 2
        here = slice(first, last, width)
        left = recon[first - 1:last - 1:width]
        up = recon[first - stride:last - stride:width]
        up_left = recon[first - stride - 1:last - stride - 1:width]
        pa = np.abs(up - up_left)
        pb = np.abs(left - up_left)
        pc = np.abs(left + up - 2 * up_left)
        paeth = np.where((pa <= pb) & (pa <= pc), left, np.where(pb <= pc, up, up_left))
        predictor = np.choose(kind[here], (0, left, up, (left + up) >> 1, paeth))
        recon[here] = (value[here] + predictor) & 0xFF
    pixels = recon.reshape(height + 1, stride, 2)[1:, 1:].astype(np.uint8)
    return pixels.reshape(height, width * 2).view(">u2").reshape(height, width)


def decode_png16(data: bytes) -> np.ndarray:
    """The stored uint16 samples of a 16-bit gray, non-interlaced PNG.

    ValueError when `data` is another kind of PNG or malformed.
    """
    if not data.startswith(_SIGNATURE):
        raise ValueError("not a PNG file")
    header = None
    compressed = []
    for kind, body in _chunks(data):
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            compressed.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise ValueError("PNG without IHDR")
    width, height, depth, color, _, _, interlace = header
    if depth != 16 or color != 0 or interlace != 0:
        raise ValueError(f"PNG is {depth}-bit colour type {color}; expected 16-bit gray")
    try:
        raw = zlib.decompress(b"".join(compressed))
    except zlib.error as e:
        raise ValueError(f"corrupt PNG data: {e}") from e
    if len(raw) != height * (1 + 2 * width):
        raise ValueError("PNG data does not hold its declared size")
    return _unfilter(np.frombuffer(raw, dtype=np.uint8), height, width)


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(
        ">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def encode_png16(image: np.ndarray) -> bytes:
    """A uint16 HxW array as a 16-bit gray PNG (filter None on every row)."""
    height, width = image.shape
    rows = np.zeros((height, 1 + 2 * width), dtype=np.uint8)
    rows[:, 1:] = np.ascontiguousarray(image, dtype=">u2").view(np.uint8).reshape(height, -1)
    header = struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)
    return (_SIGNATURE + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + _chunk(b"IEND", b""))
