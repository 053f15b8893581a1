"""Map decoding and image encoding without a server."""
import grpc
import numpy as np
import pytest

import cv2
import depth_client
from depth_client.png16 import decode_png16
from depth_client.wire import decode_map, encode_image, encode_mono_map

pb = depth_client.proto


@pytest.mark.parametrize("shape", [(1, 1), (2, 3), (5, 1), (1, 9), (48, 64), (97, 131)])
@pytest.mark.parametrize("kind", ["random", "smooth", "constant"])
def test_png16_decoder_matches_opencv_for_every_filter(shape, kind):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    if kind == "random":
        stored = rng.integers(0, 65536, shape).astype(np.uint16)
    elif kind == "smooth":  # libpng picks Sub / Up / Average / Paeth rows here.
        stored = (np.add.outer(np.arange(shape[0]) * 37, np.arange(shape[1]) * 11) % 65536
                  ).astype(np.uint16)
    else:
        stored = np.full(shape, 4096, np.uint16)
    ok, png = cv2.imencode(".png", stored)
    assert ok
    np.testing.assert_array_equal(decode_png16(png.tobytes()), stored)


def test_png16_decoder_refuses_other_pngs():
    ok, png = cv2.imencode(".png", np.zeros((4, 4), np.uint8))
    with pytest.raises(ValueError, match="16-bit gray"):
        decode_png16(png.tobytes())
    with pytest.raises(ValueError, match="not a PNG"):
        decode_png16(b"GIF89a")


def test_float_maps_decode_to_float32_including_three_channels():
    values = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3) / 7
    cloud = decode_map(pb.Map(width=3, height=2, channels=3, encoding=pb.MAP_ENCODING_FLOAT32,
                              data=values.tobytes()))
    assert cloud.shape == (2, 3, 3) and cloud.dtype == np.float32
    np.testing.assert_array_equal(cloud, values)
    half = decode_map(pb.Map(width=3, height=2, channels=3, encoding=pb.MAP_ENCODING_FLOAT16,
                             data=values.astype("<f2").tobytes()))
    assert half.dtype == np.float32
    np.testing.assert_array_equal(half, values.astype(np.float16).astype(np.float32))
    flat = decode_map(pb.Map(width=3, height=2, data=values[:, :, 0].copy().tobytes()))
    np.testing.assert_array_equal(flat, values[:, :, 0])
    assert decode_map(pb.Map()) is None


def test_png16_map_is_stored_over_scale_with_zero_invalid():
    stored = np.array([[0, 256, 512], [1, 65535, 128]], np.uint16)
    ok, png = cv2.imencode(".png", stored)
    image = decode_map(pb.Map(width=3, height=2, encoding=pb.MAP_ENCODING_PNG16, scale=256,
                              data=png.tobytes()))
    np.testing.assert_array_equal(image, stored.astype(np.float32) / 256)
    assert image[0, 0] == 0


@pytest.mark.parametrize("wire", [
    pb.Map(width=4, height=4, data=b"\0" * 10),
    pb.Map(width=2, height=2, encoding=pb.MAP_ENCODING_PNG16, data=b"junk"),
    pb.Map(width=2, height=2, channels=2, data=b"\0" * 32),
])
def test_malformed_maps_are_data_loss(wire):
    with pytest.raises(depth_client.DepthError) as error:
        decode_map(wire)
    assert error.value.code == grpc.StatusCode.DATA_LOSS


def test_images_become_raw_or_encoded_messages(tmp_path):
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    image = encode_image(rgb, "left")
    assert (image.format, image.width, image.height) == (pb.PIXEL_FORMAT_RGB8, 3, 2)
    assert image.data == rgb.tobytes()
    gray = encode_image(rgb[:, :, 0], "left")
    assert gray.format == pb.PIXEL_FORMAT_GRAY8 and gray.data == rgb[:, :, 0].copy().tobytes()
    rgba = encode_image(np.dstack([rgb, np.full((2, 3), 255, np.uint8)]), "left")
    assert rgba.data == rgb.tobytes()
    assert encode_image(b"\x89PNG", "left").format == pb.PIXEL_FORMAT_ENCODED
    path = tmp_path / "x.png"
    path.write_bytes(b"filebytes")
    for p in (path, str(path)):
        encoded = encode_image(p, "left")
        assert (encoded.format, encoded.data) == (pb.PIXEL_FORMAT_ENCODED, b"filebytes")


@pytest.mark.parametrize("bad", [np.zeros((2, 2), np.float32), np.zeros((2, 2, 2), np.uint8),
                                 np.zeros((0, 3), np.uint8), 3, b""])
def test_bad_images_are_value_errors(bad):
    with pytest.raises(ValueError, match="right"):
        encode_image(bad, "right")


def test_missing_image_file_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match="cannot read"):
        encode_image(tmp_path / "absent.png", "left")


def test_mono_maps_must_be_float32_hxw():
    mono = np.linspace(0, 1, 6, dtype=np.float32).reshape(2, 3)
    wire = encode_mono_map(mono, "mono_left")
    assert (wire.width, wire.height, wire.data) == (3, 2, mono.tobytes())
    with pytest.raises(ValueError, match="mono_left"):
        encode_mono_map(mono.astype(np.float64), "mono_left")
