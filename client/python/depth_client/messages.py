"""What callers give and get per call, and its conversion to and from the wire."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Optional, Union

import numpy as np

from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client.calibration import Calibration
from depth_client.wire import (DEFAULT_COLOR_ORDER, DEFAULT_ENCODING, ImageInput, decode_map,
                               encode_image, encode_mono_map, encoding_of)

# Output names accepted by `outputs`, and the StereoResult attribute each fills.
OUTPUTS = {
    "disparity": pb.OUTPUT_DISPARITY,
    "confidence": pb.OUTPUT_CONFIDENCE,
    "scaled_mono_left": pb.OUTPUT_SCALED_MONO_LEFT,
    "scaled_mono_right": pb.OUTPUT_SCALED_MONO_RIGHT,
    "mono_left": pb.OUTPUT_MONO_LEFT,
    "mono_right": pb.OUTPUT_MONO_RIGHT,
    "depth": pb.OUTPUT_DEPTH,
    "point_cloud": pb.OUTPUT_POINT_CLOUD,
    "disparity_right": pb.OUTPUT_DISPARITY_RIGHT,
    "stereo_confidence": pb.OUTPUT_STEREO_CONFIDENCE,
}
MAP_NAMES = tuple(OUTPUTS)

POLICIES = {"all": pb.FRAME_POLICY_ALL, "latest": pb.FRAME_POLICY_LATEST}
PRIORITIES = {"normal": pb.PRIORITY_NORMAL, "high": pb.PRIORITY_HIGH,
              "background": pb.PRIORITY_BACKGROUND}

# What `python -m depth_client stereo` (like depthctl stereo) asks for.
ALL_STEREO_OUTPUTS = ("disparity", "confidence", "scaled_mono_left", "scaled_mono_right",
                      "mono_left", "mono_right")

_TIMING_NAMES = ("decode_ms", "queue_ms", "vfm_ms", "stereo_ms", "encode_ms", "total_ms")


def timings_of(timings: pb.Timings) -> Dict[str, float]:
    return {name: getattr(timings, name) for name in _TIMING_NAMES}


@dataclass(frozen=True)
class Rectification:
    """What the server did to raw images; every map is in this frame."""

    r1: np.ndarray  # 3x3 rectifying rotations.
    r2: np.ndarray
    p1: np.ndarray  # 3x4 projections of the rectified cameras.
    p2: np.ndarray
    q: np.ndarray   # 4x4 disparity-to-depth.
    width: int
    height: int


@dataclass(frozen=True)
class StereoResult:
    """Maps are read-only float32 HxW (point_cloud HxWx3, X Y Z) arrays, None
    when not returned (.copy() for a writable one). `confidence` is
    the engine's own (Stereo Anywhere: mono-guidance, from the mono maps alone;
    SGBM: its left-right check); `stereo_confidence` is the left-right check of
    the final disparities."""

    disparity: Optional[np.ndarray]
    confidence: Optional[np.ndarray]
    scaled_mono_left: Optional[np.ndarray]
    scaled_mono_right: Optional[np.ndarray]
    mono_left: Optional[np.ndarray]
    mono_right: Optional[np.ndarray]
    depth: Optional[np.ndarray]
    point_cloud: Optional[np.ndarray]
    disparity_right: Optional[np.ndarray]
    stereo_confidence: Optional[np.ndarray]
    rectification: Optional[Rectification]
    timings: Dict[str, float]
    iterations_run: int
    budget_cut: bool
    tag: str
    frame_index: int
    dropped: bool
    warm_started: bool
    inference_scale: float
    raw: pb.StereoResponse = field(repr=False)


@dataclass(frozen=True)
class MonoResult:
    mono: Optional[np.ndarray]  # Relative inverse depth in [0, 1], float32 HxW.
    raw_min: float
    raw_max: float
    timings: Dict[str, float]
    tag: str
    raw: pb.MonoResponse = field(repr=False)


@dataclass(frozen=True)
class StreamStats:
    frames: int
    dropped: int
    mean_timings: Dict[str, float]


def _nonnegative_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name}: must be an integer >= 0, got {value!r}")
    return int(value)


def _nonnegative(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) \
            or not value >= 0 or not np.isfinite(value):
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
    return float(value)


def priority_of(priority: str) -> int:
    if priority not in PRIORITIES:
        raise ValueError(f"priority: must be 'high', 'normal' or 'background', not {priority!r}")
    return PRIORITIES[priority]


def _output_ids(outputs: Optional[Iterable[Union[str, int]]]) -> List[int]:
    if outputs is None:
        return []
    if isinstance(outputs, str):
        outputs = [outputs]
    ids = []
    for o in outputs:
        if isinstance(o, str):
            if o not in OUTPUTS:
                raise ValueError(f"outputs: unknown output {o!r}; known: {', '.join(OUTPUTS)}")
            ids.append(OUTPUTS[o])
        elif isinstance(o, int) and o in OUTPUTS.values():
            ids.append(o)
        else:
            raise ValueError(f"outputs: unknown output {o!r}")
    return ids


def stereo_options(*, outputs: Optional[Iterable[Union[str, int]]] = None, iterations: int = 0,
                   encoding: str = DEFAULT_ENCODING, png16_scale: float = 0.0,
                   focal_baseline: float = 0.0, min_confidence: float = 0.0,
                   latency_budget_ms: int = 0, max_disparity: int = 0,
                   inference_scale: float = 0.0, allow_downscale: bool = False,
                   vol_downsample: Optional[int] = None, policy: Optional[str] = None,
                   warm_start: bool = False, warm_start_iterations: int = 0,
                   priority: str = "normal") -> pb.StereoOptions:
    """StereoOptions from the calls' keyword options (see StereoOptions in the
    proto; `policy` 'all' or 'latest'; `priority` 'high', 'normal' or
    'background'); ValueError naming a bad one."""
    options = pb.StereoOptions(
        outputs=_output_ids(outputs),
        iterations=_nonnegative_int(iterations, "iterations"),
        encoding=encoding_of(encoding),
        png16_scale=_nonnegative(png16_scale, "png16_scale"),
        focal_baseline=_nonnegative(focal_baseline, "focal_baseline"),
        min_confidence=_nonnegative(min_confidence, "min_confidence"),
        latency_budget_ms=_nonnegative_int(latency_budget_ms, "latency_budget_ms"),
        max_disparity=_nonnegative_int(max_disparity, "max_disparity"),
        inference_scale=_nonnegative(inference_scale, "inference_scale"),
        allow_downscale=bool(allow_downscale),
        warm_start=bool(warm_start),
        warm_start_iterations=_nonnegative_int(warm_start_iterations, "warm_start_iterations"),
        priority=priority_of(priority))
    if vol_downsample is not None:
        options.vol_downsample = _nonnegative_int(vol_downsample, "vol_downsample")
    if policy is not None:
        if policy not in POLICIES:
            raise ValueError(f"policy: must be 'all' or 'latest', not {policy!r}")
        options.frame_policy = POLICIES[policy]
    return options


def calibration_proto(calibration) -> Optional[pb.StereoCalibration]:
    if calibration is None:
        return None
    if isinstance(calibration, Calibration):
        return calibration.to_proto()
    if isinstance(calibration, pb.StereoCalibration):
        return calibration
    if isinstance(calibration, str) or hasattr(calibration, "__fspath__"):
        return Calibration.read(calibration).to_proto()
    raise ValueError("calibration: expected a depth_client.Calibration, a StereoCalibration "
                     f"message or a calibration file path, got {type(calibration).__name__}")


def stereo_request(left: ImageInput, right: ImageInput, *, options: pb.StereoOptions,
                   mono_left=None, mono_right=None, calibration=None, tag: str = "",
                   reset_temporal_state: bool = False,
                   color_order: str = DEFAULT_COLOR_ORDER, model: str = "") -> pb.StereoRequest:
    """`model`: the server's model repository model to answer; "" = its default."""
    if (mono_left is None) != (mono_right is None):
        raise ValueError("mono_left, mono_right: give both mono maps or none")
    if not isinstance(tag, str):
        raise ValueError(f"tag: must be a str, got {type(tag).__name__}")
    request = pb.StereoRequest(tag=tag, left=encode_image(left, "left", color_order),
                               right=encode_image(right, "right", color_order), options=options,
                               reset_temporal_state=bool(reset_temporal_state),
                               model=_model_name(model))
    if mono_left is not None:
        request.mono_left.CopyFrom(encode_mono_map(mono_left, "mono_left"))
        request.mono_right.CopyFrom(encode_mono_map(mono_right, "mono_right"))
    wire_calibration = calibration_proto(calibration)
    if wire_calibration is not None:
        request.calibration.CopyFrom(wire_calibration)
    return request


def mono_request(image: ImageInput, *, encoding: str = DEFAULT_ENCODING,
                 png16_scale: float = 0.0, priority: str = "normal", tag: str = "",
                 color_order: str = DEFAULT_COLOR_ORDER, model: str = "") -> pb.MonoRequest:
    return pb.MonoRequest(tag=tag, image=encode_image(image, "image", color_order),
                          encoding=encoding_of(encoding),
                          png16_scale=_nonnegative(png16_scale, "png16_scale"),
                          priority=priority_of(priority), model=_model_name(model))


def _model_name(model: Any) -> str:
    if not isinstance(model, str):
        raise ValueError(f"model: must be a str (a model's name), got {type(model).__name__}")
    return model


def _rectification(response: pb.StereoResponse) -> Optional[Rectification]:
    if not response.HasField("rectification"):
        return None
    r = response.rectification

    def m(values, rows, cols):
        return np.array(values, dtype=np.float64).reshape(rows, cols) if len(values) else None
    return Rectification(r1=m(r.r1, 3, 3), r2=m(r.r2, 3, 3), p1=m(r.p1, 3, 4),
                         p2=m(r.p2, 3, 4), q=m(r.q, 4, 4), width=r.width, height=r.height)


def decode_stereo_response(response: pb.StereoResponse) -> StereoResult:
    """DepthError(DATA_LOSS) when a map payload is malformed."""
    maps = {name: decode_map(getattr(response, name)) for name in MAP_NAMES}
    return StereoResult(**maps, rectification=_rectification(response),
                        timings=timings_of(response.timings),
                        iterations_run=response.iterations_run, budget_cut=response.budget_cut,
                        tag=response.tag, frame_index=response.frame_index,
                        dropped=response.dropped, warm_started=response.warm_started,
                        inference_scale=response.inference_scale, raw=response)


def decode_mono_response(response: pb.MonoResponse) -> MonoResult:
    return MonoResult(mono=decode_map(response.mono), raw_min=response.raw_min,
                      raw_max=response.raw_max, timings=timings_of(response.timings),
                      tag=response.tag, raw=response)


def stream_stats_of(stats: pb.StreamStats) -> StreamStats:
    return StreamStats(frames=stats.frames, dropped=stats.dropped,
                       mean_timings=timings_of(stats.mean_timings))
