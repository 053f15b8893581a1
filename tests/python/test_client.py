"""Unary calls against a real SGBM depth_server, compared with depthctl."""
import grpc
import numpy as np
import pytest

import cv2
from conftest import png_bytes, run, textured_pair
from depth_client import DepthClient, DepthError
from depth_client.files import read_pfm


def test_health_and_server_info(server):
    with DepthClient(server.address) as client:
        assert client.health() is True
        assert client.health_status() == "SERVING"
        info = client.server_info()
    assert info.stereo_model.engine == "sgbm"
    assert info.stream_window >= 1


def test_numpy_bytes_and_path_inputs_give_the_same_maps(server, small_pair, tmp_path):
    left, right = small_pair
    (tmp_path / "l.png").write_bytes(png_bytes(left))
    (tmp_path / "r.png").write_bytes(png_bytes(right))
    with DepthClient(server.address) as client:
        raw = client.estimate_stereo(left, right, tag="numpy")
        encoded = client.estimate_stereo(png_bytes(left), png_bytes(right))
        by_path = client.estimate_stereo(tmp_path / "l.png", str(tmp_path / "r.png"))
    assert raw.tag == "numpy"
    assert raw.disparity.shape == (48, 64) and raw.disparity.dtype == np.float32
    assert raw.confidence.shape == (48, 64)
    assert raw.depth is None and raw.point_cloud is None and raw.mono_left is None
    assert set(raw.timings) >= {"decode_ms", "stereo_ms", "total_ms"}
    assert raw.raw.stereo_model.engine == "sgbm"
    for other in (encoded, by_path):
        np.testing.assert_array_equal(other.disparity, raw.disparity)
        np.testing.assert_array_equal(other.confidence, raw.confidence)
    # The shifted texture: disparity 4 where SGBM is sure.
    valid = raw.disparity > 0
    assert valid.mean() > 0.3
    assert np.median(raw.disparity[valid]) == pytest.approx(4, abs=0.5)


def test_gray_numpy_and_gray_png_agree(server, small_pair):
    left, right = (cv2.cvtColor(v, cv2.COLOR_RGB2GRAY) for v in small_pair)
    with DepthClient(server.address) as client:
        raw = client.estimate_stereo(left, right)
        encoded = client.estimate_stereo(png_bytes(left), png_bytes(right))
    assert raw.disparity.shape == left.shape
    np.testing.assert_array_equal(raw.disparity, encoded.disparity)


def test_focal_baseline_returns_depth(server, small_pair):
    with DepthClient(server.address) as client:
        result = client.estimate_stereo(*small_pair, focal_baseline=100.0,
                                        outputs=["disparity", "depth"])
    valid = result.disparity > 0
    np.testing.assert_allclose(result.depth[valid], 100.0 / result.disparity[valid], rtol=1e-5)


@pytest.mark.parametrize("encoding", ["float32", "float16", "png16"])
def test_every_encoding_decodes_to_depthctls_values(server, depthctl, aloe, tmp_path, encoding):
    out = tmp_path / encoding
    done = run([depthctl, "stereo", f"--server={server.address}", f"--left={aloe[0]}",
                f"--right={aloe[1]}", f"--out_dir={out}", f"--encoding={encoding}"])
    assert done.returncode == 0, done.stderr
    with DepthClient(server.address) as client:
        result = client.estimate_stereo(*aloe, encoding=encoding,
                                        outputs=["disparity", "confidence"])
    np.testing.assert_array_equal(result.disparity, read_pfm(str(out / "disparity.pfm")))
    np.testing.assert_array_equal(result.confidence, read_pfm(str(out / "confidence.pfm")))


def test_aloe_disparity_equals_depthctls_pfm_exactly(server, depthctl, aloe, tmp_path):
    done = run([depthctl, "stereo", f"--server={server.address}", f"--left={aloe[0]}",
                f"--right={aloe[1]}", f"--out_dir={tmp_path}"])
    assert done.returncode == 0, done.stderr
    with DepthClient(server.address) as client:
        result = client.estimate_stereo(*aloe)
    expected = read_pfm(str(tmp_path / "disparity.pfm"))
    assert result.disparity.shape == expected.shape
    assert result.disparity.tobytes() == expected.tobytes()


def test_server_errors_carry_their_code_and_message(server, small_pair):
    left, _ = small_pair
    with DepthClient(server.address) as client:
        with pytest.raises(DepthError) as error:
            client.estimate_stereo(left, left[:, :32].copy())
        with pytest.raises(DepthError) as garbage:
            client.estimate_stereo(b"not an image", b"not an image")
    assert error.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert isinstance(error.value, RuntimeError)
    assert error.value.details and server.address in str(error.value)
    assert garbage.value.code == grpc.StatusCode.INVALID_ARGUMENT


def test_unreachable_server_is_unavailable(server_binary):
    import socket
    with socket.socket() as s:  # A port nobody listens on.
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with DepthClient(f"127.0.0.1:{port}", retries=2, deadline_s=10) as client:
        with pytest.raises(DepthError) as error:
            client.health()
    assert error.value.code == grpc.StatusCode.UNAVAILABLE


def test_deadline_exceeded(server, aloe):
    with DepthClient(server.address, deadline_s=0.001) as client:
        with pytest.raises(DepthError) as error:
            client.estimate_stereo(*aloe)
    assert error.value.code == grpc.StatusCode.DEADLINE_EXCEEDED


def test_a_calls_timeout_overrides_the_clients_deadline(server, aloe):
    with DepthClient(server.address, deadline_s=600) as client:
        with pytest.raises(DepthError) as error:
            client.estimate_stereo(*aloe, timeout=0.001)
        assert error.value.code == grpc.StatusCode.DEADLINE_EXCEEDED
        assert client.health(timeout=30) and client.server_info(timeout=30).stream_window
        for call in (client.health, client.health_status, client.server_info):
            with pytest.raises(ValueError, match="timeout"):
                call(timeout=-1)
    with DepthClient(server.address, deadline_s=0.001) as client:
        assert client.estimate_stereo(*aloe, timeout=120).disparity is not None


def test_bgr_arrays_are_swapped_to_the_apis_rgb(server, small_pair):
    left, right = small_pair
    with DepthClient(server.address) as client:
        rgb = client.estimate_stereo(left, right, outputs=["disparity"])
        bgr = client.estimate_stereo(left[..., ::-1], right[..., ::-1], color_order="bgr",
                                     outputs=["disparity"])
    np.testing.assert_array_equal(bgr.disparity, rgb.disparity)
    request = pb_request(left[..., ::-1], color_order="bgr")
    assert request.left.data == np.ascontiguousarray(left).tobytes()


def pb_request(left, **kwargs):
    from depth_client.messages import stereo_options, stereo_request
    return stereo_request(left, left, options=stereo_options(), **kwargs)


def test_uint16_gray_arrays_go_as_16_bit_pngs(server, small_pair):
    left, right = (cv2.cvtColor(v, cv2.COLOR_RGB2GRAY) for v in small_pair)
    left16, right16 = (v.astype(np.uint16) * 257 for v in (left, right))
    request = pb_request(left16)
    decoded = cv2.imdecode(np.frombuffer(request.left.data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert decoded.dtype == np.uint16
    np.testing.assert_array_equal(decoded, left16)
    with DepthClient(server.address) as client:
        wide = client.estimate_stereo(left16, right16)
        encoded = client.estimate_stereo(cv2.imencode(".png", left16)[1].tobytes(),
                                         cv2.imencode(".png", right16)[1].tobytes())
    assert wide.disparity.shape == left.shape
    np.testing.assert_array_equal(wide.disparity, encoded.disparity)


@pytest.mark.parametrize("encoding", ["float32", "float16", "png16"])
def test_maps_are_read_only_in_every_encoding(server, small_pair, encoding):
    with DepthClient(server.address) as client:
        result = client.estimate_stereo(*small_pair, encoding=encoding)
    for m in (result.disparity, result.confidence):
        assert not m.flags.writeable
        with pytest.raises(ValueError):
            m[0, 0] = 1
    assert result.disparity.copy().flags.writeable


@pytest.mark.parametrize("kwargs, field", [
    (dict(encoding="jpeg"), "encoding"),
    (dict(outputs=["disparity", "normals"]), "outputs"),
    (dict(iterations=-1), "iterations"),
    (dict(focal_baseline=float("nan")), "focal_baseline"),
    (dict(mono_left=np.zeros((48, 64), np.float32)), "mono_left"),
    (dict(mono_left=np.zeros((48, 64)), mono_right=np.zeros((48, 64))), "mono_left"),
    (dict(calibration=42), "calibration"),
    (dict(color_order="rbg"), "color_order"),
    (dict(timeout=0), "timeout"),
    (dict(timeout=float("nan")), "timeout"),
])
def test_bad_arguments_are_value_errors_before_any_call(small_pair, kwargs, field):
    # No server listens here: a call would fail with UNAVAILABLE instead.
    with DepthClient("127.0.0.1:1", retries=1) as client:
        with pytest.raises(ValueError, match=field):
            client.estimate_stereo(*small_pair, **kwargs)
        with pytest.raises(ValueError, match="left"):
            client.estimate_stereo(small_pair[0].astype(np.float32), small_pair[1])


@pytest.mark.parametrize("kwargs, field", [
    (dict(target=""), "target"), (dict(retries=0), "retries"),
    (dict(cert="c.pem"), "cert"), (dict(ca="ca.pem"), "tls"),
    (dict(tls=True, ca="/nonexistent/ca.pem"), "ca"),
])
def test_bad_client_settings_are_value_errors(kwargs, field):
    settings = dict(target="127.0.0.1:1")
    settings.update(kwargs)
    with pytest.raises(ValueError, match=field):
        DepthClient(settings.pop("target"), **settings)


def test_client_mono_maps_are_sent_and_used(mono_server, small_pair):
    height, width = small_pair[0].shape[:2]
    ramp = np.tile(np.linspace(0, 1, width, dtype=np.float32), (height, 1))
    with DepthClient(mono_server.address) as client:
        result = client.estimate_stereo(*small_pair, mono_left=ramp, mono_right=ramp,
                                        outputs=["disparity", "mono_left", "mono_right"])
    np.testing.assert_array_equal(result.mono_left, ramp)
    np.testing.assert_array_equal(result.mono_right, ramp)


def test_estimate_mono_from_numpy_and_path(mono_server, aloe):
    image = cv2.cvtColor(cv2.imread(aloe[0]), cv2.COLOR_BGR2RGB)
    with DepthClient(mono_server.address) as client:
        from_path = client.estimate_mono(aloe[0], tag="m")
        from_numpy = client.estimate_mono(image)
        half = client.estimate_mono(aloe[0], encoding="float16")
    assert from_path.tag == "m" and from_path.mono.shape == image.shape[:2]
    assert from_path.mono.dtype == np.float32
    assert from_path.mono.min() >= 0 and from_path.mono.max() <= 1
    assert from_path.raw_max >= from_path.raw_min
    assert "total_ms" in from_path.timings
    assert from_numpy.mono.shape == from_path.mono.shape
    np.testing.assert_allclose(half.mono, from_path.mono, atol=1e-3)


def test_mono_without_a_vfm_is_an_error_with_its_code(server, small_pair):
    with DepthClient(server.address) as client:
        with pytest.raises(DepthError) as error:
            client.estimate_mono(small_pair[0])
    assert error.value.code in (grpc.StatusCode.FAILED_PRECONDITION,
                                grpc.StatusCode.UNIMPLEMENTED)
