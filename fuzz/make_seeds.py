#!/usr/bin/python3
"""Writes the small seed corpora of fuzz/corpus/ (run with Debian's python3,
which has torch). Seeds are tiny valid inputs; the fuzzers mutate from there.
The two JPEG seeds of corpus/decode_image_fuzzer were written once by
cv::imwrite (8x6 RGB baseline, 3x5 gray progressive); the progressive one is
the base of the repeated-scan seeds (the scan bombs of issue 26)."""
import io
import json
import os
import struct
import zlib

import torch

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")


def write(target, name, data):
    os.makedirs(os.path.join(ROOT, target), exist_ok=True)
    with open(os.path.join(ROOT, target, name), "wb") as f:
        f.write(data)


def png(width, height, bit_depth, color_type, channels):
    def chunk(kind, body):
        return (struct.pack(">I", len(body)) + kind + body +
                struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF))
    row = bytes((x * 37) % 256 for x in range(width * channels * bit_depth // 8))
    raw = b"".join(b"\x00" + row for _ in range(height))
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


# Protocol buffer wire format, enough for StereoRequest.
def varint(value):
    out = b""
    while True:
        byte = value & 0x7F
        value >>= 7
        out += bytes([byte | (0x80 if value else 0)])
        if not value:
            return out


def field_varint(number, value):
    return varint(number << 3) + varint(value)


def field_bytes(number, data):
    return varint(number << 3 | 2) + varint(len(data)) + data


def raw_image(width, height, channels, stride=0):
    row = stride or width * channels
    data = bytes((i * 13) % 256 for i in range(row * height))
    fmt = 2 if channels == 3 else 3
    return (field_varint(1, fmt) + field_bytes(2, data) + field_varint(3, width) +
            field_varint(4, height) + (field_varint(5, stride) if stride else b""))


def mono_map(width, height):
    data = struct.pack("<%df" % (width * height), *[0.5] * (width * height))
    return field_varint(1, width) + field_varint(2, height) + field_bytes(3, data)


def stereo_request(left, right, mono=None, options=b""):
    out = field_bytes(1, b"seed") + field_bytes(2, left) + field_bytes(3, right)
    if mono:
        out += field_bytes(4, mono) + field_bytes(5, mono)
    if options:
        out += field_bytes(6, options)
    return out


def repeated_last_scan(jpeg, scans):
    """`jpeg` (progressive) with its last scan repeated until it holds `scans`
    SOS segments. Entropy-coded data stuffs every FF, so the last FF DA
    starts the last scan."""
    last, end = jpeg.rfind(b"\xff\xda"), jpeg.rfind(b"\xff\xd9")
    have = jpeg.count(b"\xff\xda")
    return jpeg[:end] + jpeg[last:end] * (scans - have) + b"\xff\xd9"


def safetensors(tensors, metadata=None):
    header, blob = {}, b""
    for name, (dtype, shape, data) in tensors.items():
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [len(blob), len(blob) + len(data)]}
        blob += data
    if metadata:
        header["__metadata__"] = metadata
    text = json.dumps(header).encode()
    return struct.pack("<Q", len(text)) + text + blob


def torch_save(obj):
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


def main():
    write("decode_image_fuzzer", "rgb_4x3.png", png(4, 3, 8, 2, 3))
    write("decode_image_fuzzer", "gray_3x2.png", png(3, 2, 8, 0, 1))
    write("decode_image_fuzzer", "rgb16_2x2.png", png(2, 2, 16, 2, 3))
    write("decode_image_fuzzer", "rgba_2x3.png", png(2, 3, 8, 6, 4))
    with open(os.path.join(ROOT, "decode_image_fuzzer", "gray_progressive_3x5.jpg"), "rb") as f:
        progressive = f.read()
    # At ImageLimits::max_jpeg_scans (decoded) and one above (refused).
    write("decode_image_fuzzer", "gray_progressive_64_scans.jpg", repeated_last_scan(progressive, 64))
    write("decode_image_fuzzer", "gray_progressive_65_scans.jpg", repeated_last_scan(progressive, 65))

    options = (field_varint(1, 1) + field_varint(1, 2) + field_varint(2, 8) +
               field_varint(3, 2) + varint(5 << 3 | 1) + struct.pack("<d", 100.0))
    write("stereo_request_fuzzer", "raw_rgb.pb", stereo_request(raw_image(4, 4, 3), raw_image(4, 4, 3)))
    write("stereo_request_fuzzer", "raw_gray_stride.pb",
          stereo_request(raw_image(5, 3, 1, stride=8), raw_image(5, 3, 1, stride=8)))
    write("stereo_request_fuzzer", "mono_options.pb",
          stereo_request(raw_image(3, 2, 3), raw_image(3, 2, 3), mono_map(3, 2), options))
    encoded = field_varint(1, 1) + field_bytes(2, png(4, 3, 8, 2, 3))
    write("stereo_request_fuzzer", "png.pb", stereo_request(encoded, encoded))
    jpeg = field_varint(1, 1) + field_bytes(2, repeated_last_scan(progressive, 32))
    write("stereo_request_fuzzer", "progressive_jpeg.pb", stereo_request(jpeg, jpeg))

    write("torch_checkpoint_fuzzer", "flat.pth",
          torch_save({"w": torch.arange(6, dtype=torch.float32).reshape(2, 3), "b": torch.zeros(3)}))
    write("torch_checkpoint_fuzzer", "nested_half.pth",
          torch_save({"state_dict": {"layer.w": torch.ones(2, 2, dtype=torch.float16),
                                     "layer.n": torch.tensor([3], dtype=torch.int64)}}))
    base = torch.arange(8, dtype=torch.float32)
    write("torch_checkpoint_fuzzer", "shared_views.pth",
          torch_save({"a": base, "b": base[2:6], "c": base.reshape(2, 4).t()}))

    write("safetensors_fuzzer", "two.safetensors",
          safetensors({"w": ("F32", [2, 2], struct.pack("<4f", 1, 2, 3, 4)),
                       "b": ("F16", [2], b"\x00\x3c\x00\x40")}, {"format": "pt"}))
    write("safetensors_fuzzer", "scalar_i64.safetensors",
          safetensors({"n": ("I64", [], struct.pack("<q", 7))}))
    write("safetensors_fuzzer", "empty.safetensors", safetensors({}))


if __name__ == "__main__":
    main()
