"""python3 -m depth_client <stereo|mono|health|info> --server=HOST:PORT [flags]

The same flags, output files and printed lines as depthctl's commands of
those names. Exit status: 0 on success, 1 when the call or a file failed,
2 for usage errors.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import List, Optional

import numpy as np

from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client.calibration import METRES, Calibration
from depth_client.channel import ChannelSettings
from depth_client.client import DepthClient
from depth_client.errors import DepthError
from depth_client.files import (_cv2, read_ground_truth, read_pfm, write_color, write_pfm,
                                write_png16)
from depth_client.messages import ALL_STEREO_OUTPUTS, MAP_NAMES, PRIORITIES, StereoResult
from depth_client.wire import DEFAULT_ENCODING, ENCODINGS

PROG = "depth_client"
EXIT_FAILURE = 1


class _UsageError(Exception):
    """Exits 2, like depthctl's usage errors."""


def _bool(text: str) -> bool:
    lowered = text.lower()
    if lowered in ("1", "true", "yes", "t", "y"):
        return True
    if lowered in ("0", "false", "no", "f", "n"):
        return False
    raise argparse.ArgumentTypeError(f"not a boolean: {text!r}")


def _connection_flags(parser: argparse.ArgumentParser) -> None:
    defaults = ChannelSettings()
    group = parser.add_argument_group("connection flags")
    group.add_argument("--server", required=True,
                       help="Server address: host:port, ipv4:h1:p1,h2:p2 or dns:///name:port")
    group.add_argument("--deadline_ms", type=int, default=round((defaults.deadline_s or 0) * 1000),
                       help="Deadline of each call in ms (0 = none)")
    group.add_argument("--token", default="",
                       help="Bearer token sent as 'authorization: Bearer <token>' (visible to "
                            "other users in `ps`: prefer --token_file)")
    group.add_argument("--token_file", default="",
                       help="File holding the bearer token (surrounding whitespace ignored); "
                            "instead of --token")
    # absl style: --tls, --tls=true, --notls.
    group.add_argument("--client_id", default="",
                       help="Sent as depth-client-id: the caller the server shares its queues "
                            "fairly with")
    group.add_argument("--tls", type=_bool, nargs="?", const=True, default=defaults.tls,
                       help="Use TLS")
    group.add_argument("--notls", dest="tls", action="store_false", help=argparse.SUPPRESS)
    group.add_argument("--tls_ca", default="", help="PEM file of the CA that signs the server certificate")
    group.add_argument("--tls_cert", default="", help="PEM client certificate chain (mutual TLS)")
    group.add_argument("--tls_key", default="", help="PEM client private key (mutual TLS)")
    group.add_argument("--tls_server_name", default="", help="Name expected in the server certificate")
    group.add_argument("--retries", type=int, default=defaults.retries,
                       help="Attempts per call on UNAVAILABLE, including the first")
    group.add_argument("--keepalive_ms", type=int, default=defaults.keepalive_ms,
                       help="Keepalive ping interval in ms (0 = off)")
    group.add_argument("--max_message_mb", type=int, default=defaults.max_message_mb,
                       help="Largest message sent or received, MiB")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=f"python3 -m {PROG}",
                                     description="Command-line client of the depth service")
    commands = parser.add_subparsers(dest="command", required=True, metavar="<command>")

    stereo = commands.add_parser(
        "stereo", help="Estimate disparity of one pair; writes PFM/PNG maps to --out_dir")
    stereo.add_argument("--left", required=True, help="Left image file (PNG/JPEG)")
    stereo.add_argument("--right", required=True, help="Right image file (PNG/JPEG)")
    stereo.add_argument("--out_dir", required=True, help="Output folder (created)")
    stereo.add_argument("--iters", type=int, default=0, help="Refinement iterations (0 = server default)")
    stereo.add_argument("--mono_left", default="", help="Client mono map of the left view (PFM)")
    stereo.add_argument("--mono_right", default="", help="Client mono map of the right view (PFM)")
    stereo.add_argument("--encoding", default=DEFAULT_ENCODING, choices=tuple(ENCODINGS),
                        help="Map encoding on the wire")
    stereo.add_argument("--focal_baseline", type=float, default=0,
                        help="Focal length (px) x baseline (m); > 0 also returns depth")
    stereo.add_argument("--priority", default="normal", choices=tuple(PRIORITIES),
                        help="Scheduling class")
    stereo.add_argument("--latency_budget_ms", type=int, default=0,
                        help="Latency budget per call in ms (0 = none)")
    stereo.add_argument("--gt", default="", help="Ground-truth disparity PNG (0 = unknown) for bad-2")
    stereo.add_argument("--gt_scale", type=float, default=1.0,
                        help="Ground-truth disparity = stored value / gt_scale")
    stereo.add_argument("--calib", default="",
                        help="Calibration: OpenCV YAML/XML (K1 D1 K2 D2 R T), Middlebury "
                             "calib.txt or KITTI calib_cam_to_cam.txt, or two files separated "
                             "by a comma: ROS camera_info left.yaml,right.yaml or OpenCV's "
                             "intrinsics.yml,extrinsics.yml; also writes depth.pfm, "
                             "depth_mm.png (metres) and points.ply")
    _connection_flags(stereo)

    mono = commands.add_parser(
        "mono", help="Monocular relative depth of one image; writes mono.pfm, mono_color.png")
    mono.add_argument("--image", required=True, help="Image file (PNG/JPEG)")
    mono.add_argument("--out_dir", required=True, help="Output folder (created)")
    mono.add_argument("--encoding", default=DEFAULT_ENCODING, choices=tuple(ENCODINGS),
                      help="Map encoding on the wire")
    mono.add_argument("--priority", default="normal", choices=tuple(PRIORITIES),
                      help="Scheduling class")
    _connection_flags(mono)

    health = commands.add_parser("health", help="grpc.health.v1 check; exit 0 only when SERVING")
    health.add_argument("--service", default="", help="Service name ('' = whole server)")
    _connection_flags(health)

    info = commands.add_parser("info", help="Print the server's engines, models, limits and pools")
    _connection_flags(info)
    return parser


def _client(args: argparse.Namespace) -> DepthClient:
    return DepthClient(args.server, tls=args.tls, ca=args.tls_ca or None,
                       cert=args.tls_cert or None, key=args.tls_key or None,
                       token=args.token or None, token_file=args.token_file or None,
                       client_id=args.client_id or None,
                       deadline_s=args.deadline_ms / 1000.0,
                       retries=args.retries, max_message_mb=args.max_message_mb,
                       server_name=args.tls_server_name or None, keepalive_ms=args.keepalive_ms)


def write_stereo_outputs(result: StereoResult, out_dir: str) -> None:
    """<dir>/<name>.pfm per returned one-channel map, disparity.png (uint16 x
    256) and disparity_color.png, as depthctl's WriteStereoOutputs."""
    os.makedirs(out_dir, exist_ok=True)
    for name in MAP_NAMES:
        image = getattr(result, name)
        if image is not None and image.ndim == 2:
            write_pfm(os.path.join(out_dir, f"{name}.pfm"), image)
    if result.disparity is None:
        return
    write_png16(os.path.join(out_dir, "disparity.png"), result.disparity)
    write_color(os.path.join(out_dir, "disparity_color.png"), result.disparity)


def stereo_summary(result: StereoResult) -> str:
    r = result.raw
    d = result.disparity
    rows, cols = d.shape if d is not None else (0, 0)
    valid = float(np.count_nonzero(d > 0)) / d.size if d is not None and d.size else 0.0
    t = r.timings
    return (f"size={cols}x{rows} engine={r.stereo_model.engine} "
            f"vfm={r.vfm_model.engine or 'none'} iterations={r.iterations_run} "
            f"decode_ms={t.decode_ms:.1f} queue_ms={t.queue_ms:.1f} vfm_ms={t.vfm_ms:.1f} "
            f"stereo_ms={t.stereo_ms:.1f} encode_ms={t.encode_ms:.1f} "
            f"total_ms={t.total_ms:.1f} valid={valid:.4f}")


def bad_pixels(disparity: np.ndarray, confidence: Optional[np.ndarray], gt: np.ndarray,
               threshold: float = 2.0, confidence_threshold: float = 0.5) -> str:
    """depthctl's bad-2 line: holes count as bad; the confident figures over
    confidence >= 0.5."""
    if disparity.shape != gt.shape or (confidence is not None and confidence.shape != gt.shape):
        raise ValueError(f"ground truth is {gt.shape[1]}x{gt.shape[0]} but the disparity is "
                         f"{disparity.shape[1]}x{disparity.shape[0]}")
    known = gt > 0
    with np.errstate(invalid="ignore"):
        bad = ~(disparity > 0) | (np.abs(disparity - gt) > threshold)
    confident = known if confidence is None else known & (confidence >= confidence_threshold)
    n_known, n_confident = int(known.sum()), int(confident.sum())
    bad_pct = 100.0 * int((bad & known).sum()) / n_known if n_known else 0.0
    coverage = 100.0 * n_confident / n_known if n_known else 0.0
    confident_bad = 100.0 * int((bad & confident).sum()) / n_confident if n_confident else 0.0
    return (f"gt_pixels={n_known} bad2={bad_pct:.2f}% bad2_confident={confident_bad:.2f}% "
            f"confident_coverage={coverage:.2f}%")


def read_calibration(value: str, left_path: str) -> Calibration:
    """--calib: one file, or two separated by a comma (ROS camera_info
    left,right or OpenCV's intrinsics,extrinsics), for the left image's size
    (KITTI's raw or rectified cameras), as depthctl reads it."""
    paths = value.split(",")
    if len(paths) > 2:
        raise ValueError(f"calibration {value}: give one file or two separated by a comma")
    calibration = Calibration.read(paths[0]) if len(paths) == 1 else \
        Calibration.read_pair(*paths)
    if calibration.unrectified is None:
        return calibration
    cv2 = _cv2()
    image = cv2.imread(left_path, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"left: {left_path} is not a PNG or JPEG image")
    return calibration.for_images(image.shape[1], image.shape[0])


def left_colors(path: str, calibration: Optional[Calibration], rectification) -> np.ndarray:
    """The left image (BGR or gray, 8 bits) in the maps' frame: remapped with
    the response's rectification for a raw calibration, as depthctl does."""
    cv2 = _cv2()
    image = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"left: {path} is not a PNG or JPEG image")
    if image.dtype == np.uint16:
        image = np.clip(np.rint(image / 257.0), 0, 255).astype(np.uint8)
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if calibration is None or calibration.rectified:
        return image
    if rectification is None:
        raise ValueError("rectification: the server answered a raw calibration without one")
    height, width = image.shape[:2]
    if (rectification.width, rectification.height) != (width, height):
        raise ValueError(f"rectification: {rectification.width}x{rectification.height} but the "
                         f"left image is {width}x{height}")
    # The server's tables (proto/wire/rectify_map.h): its lens model's.
    if calibration.distortion_model == "equidistant":
        map_x, map_y = cv2.fisheye.initUndistortRectifyMap(
            calibration.k1, calibration.d1, rectification.r1, rectification.p1, (width, height),
            cv2.CV_32FC1)
    else:
        distortion = calibration.d1 if calibration.d1.size else None
        map_x, map_y = cv2.initUndistortRectifyMap(calibration.k1, distortion, rectification.r1,
                                                   rectification.p1, (width, height),
                                                   cv2.CV_32FC1)
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def write_depth_mm(path: str, depth: np.ndarray) -> None:
    """Whole millimetres in 16 bits, 0 = invalid or past 65.535 m (as depthctl)."""
    with np.errstate(invalid="ignore"):
        mm = np.rint(depth.astype(np.float64) * 1000.0)
        valid = np.isfinite(mm) & (mm > 0) & (mm <= 65535)
    if not _cv2().imwrite(path, np.where(valid, mm, 0).astype(np.uint16)):
        raise OSError(f"cannot write {path}")


def write_ply(path: str, points: np.ndarray, colors: np.ndarray) -> int:
    """Binary little-endian PLY of the finite points, x y z float then
    red green blue uchar; returns the vertex count (depthctl's points.ply)."""
    if colors.shape[:2] != points.shape[:2]:
        raise ValueError(f"point cloud colours: expected {points.shape[1]}x{points.shape[0]}, "
                         f"got {colors.shape[1]}x{colors.shape[0]}")
    valid = np.isfinite(points).all(axis=2)
    rgb = colors[..., ::-1] if colors.ndim == 3 else np.repeat(colors[..., None], 3, axis=2)
    vertices = np.empty(int(valid.sum()), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
                                                 ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    for i, name in enumerate(("x", "y", "z")):
        vertices[name] = points[..., i][valid]
    for i, name in enumerate(("red", "green", "blue")):
        vertices[name] = rgb[..., i][valid]
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {vertices.size}\n"
              "property float x\nproperty float y\nproperty float z\n"
              "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n")
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(vertices.tobytes())
    return int(vertices.size)


def run_stereo(args: argparse.Namespace) -> None:
    if bool(args.mono_left) != bool(args.mono_right):
        raise ValueError("give both --mono_left and --mono_right, or neither")
    if args.gt_scale <= 0:
        raise _UsageError("--gt_scale must be > 0")
    mono_left = read_pfm(args.mono_left) if args.mono_left else None
    mono_right = read_pfm(args.mono_right) if args.mono_right else None
    gt = read_ground_truth(args.gt, args.gt_scale) if args.gt else None
    calibration = read_calibration(args.calib, args.left) if args.calib else None
    outputs = list(ALL_STEREO_OUTPUTS)
    if args.focal_baseline > 0 or calibration is not None:
        outputs.append("depth")
    if calibration is not None:
        outputs.append("point_cloud")
    with _client(args) as client:
        result = client.estimate_stereo(
            args.left, args.right, outputs=outputs, iterations=args.iters,
            encoding=args.encoding, mono_left=mono_left, mono_right=mono_right,
            calibration=calibration, focal_baseline=args.focal_baseline,
            latency_budget_ms=args.latency_budget_ms, priority=args.priority, tag="stereo")
    write_stereo_outputs(result, args.out_dir)
    if result.depth is not None and calibration is not None and calibration.length_unit == METRES:
        write_depth_mm(os.path.join(args.out_dir, "depth_mm.png"), result.depth)
    points = None
    if result.point_cloud is not None:
        colors = left_colors(args.left, calibration, result.rectification)
        points = write_ply(os.path.join(args.out_dir, "points.ply"), result.point_cloud, colors)
    print(stereo_summary(result))
    if points is not None:
        print(f"points={points}")
    if gt is not None:
        print(bad_pixels(result.disparity, result.confidence, gt))


def run_mono(args: argparse.Namespace) -> None:
    with _client(args) as client:
        result = client.estimate_mono(args.image, encoding=args.encoding,
                                      priority=args.priority, tag="mono")
    os.makedirs(args.out_dir, exist_ok=True)
    write_pfm(os.path.join(args.out_dir, "mono.pfm"), result.mono)
    # 0 is the farthest point, not a hole.
    write_color(os.path.join(args.out_dir, "mono_color.png"), result.mono,
                nonpositive_invalid=False)
    rows, cols = result.mono.shape
    print(f"size={cols}x{rows} engine={result.raw.vfm_model.engine} raw_min={result.raw_min:g} "
          f"raw_max={result.raw_max:g} total_ms={result.timings['total_ms']:.1f}")


def run_health(args: argparse.Namespace) -> None:
    with _client(args) as client:
        status = client.health_status(args.service)
    print(status)
    if status != "SERVING":
        raise RuntimeError(f"UNAVAILABLE: server {args.server} is {status}")


def _format_model(name: str, model) -> str:
    if not model.engine:
        return f"{name}: none\n"
    return (f"{name}:\n  engine: {model.engine}\n  model: {model.model}\n"
            f"  device: {model.device}\n  dtype: {model.dtype}\n")


def format_server_info(info) -> str:
    """The text depthctl info prints."""
    text = f"version: {info.version}\n"
    text += _format_model("stereo_model", info.stereo_model)
    text += _format_model("vfm_model", info.vfm_model)
    if info.vfm_encoder:
        text += f"vfm_encoder: {info.vfm_encoder}\nvfm_input_size: {info.vfm_input_size}\n"
    text += (f"iterations: default {info.default_iterations}, min {info.min_iterations}, "
             f"max {info.max_iterations}\nmax_pixels: {info.max_pixels}\n"
             f"max_message_bytes: {info.max_message_bytes}\nstream_window: {info.stream_window}\n")
    for pool in info.pools:
        text += (f"pool {pool.name}: workers {pool.workers}, threads_per_worker "
                 f"{pool.threads_per_worker}, max_batch_size {pool.max_batch_size}, "
                 f"max_queue_delay_us {pool.max_queue_delay_us}, max_queue {pool.max_queue}\n")
    for model in info.models:
        state = pb.ModelState.Name(model.state).removeprefix("MODEL_STATE_")
        default = " (default)" if model.name == info.default_model else ""
        vfm = f", vfm {model.vfm_model.engine}" if model.vfm_model.engine else ""
        text += (f"model {model.name}{default}: {state}, version {model.version or '-'}, "
                 f"engine {model.stereo_model.engine or '-'}{vfm}\n")
        if model.last_error:
            text += f"  last_error: {model.last_error}\n"
    return text


def run_info(args: argparse.Namespace) -> None:
    with _client(args) as client:
        info = client.server_info()
    sys.stdout.write(format_server_info(info))


COMMANDS = {"stereo": run_stereo, "mono": run_mono, "health": run_health, "info": run_info}


def main(argv: Optional[List[str]] = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)  # Exits 2 on usage errors, 0 for --help.
    try:
        COMMANDS[args.command](args)
    except _UsageError as e:
        print(f"{PROG} {args.command}: {e}", file=sys.stderr)
        return 2
    except (DepthError, ValueError, OSError, RuntimeError) as e:
        print(f"{PROG} {args.command}: {e}", file=sys.stderr)
        return EXIT_FAILURE
    return 0
