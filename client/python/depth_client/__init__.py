"""Python client of the depth.v1 gRPC depth estimation service.

    import depth_client
    with depth_client.DepthClient("localhost:50051") as client:
        result = client.estimate_stereo("left.png", "right.png")
        result.disparity  # float32 HxW numpy array

`depth_client.aio.DepthClient` offers the same calls for asyncio.
"""
from depth_client.calibration import Calibration
from depth_client.client import DepthClient, StereoStreamIterator
from depth_client.errors import DepthError
from depth_client.messages import (MonoResult, Rectification, StereoResult, StreamStats,
                                   OUTPUTS)
from depth_client._proto.depth.v1 import depth_service_pb2 as proto

__all__ = ["Calibration", "DepthClient", "DepthError", "MonoResult", "OUTPUTS", "Rectification",
           "StereoResult", "StereoStreamIterator", "StreamStats", "proto"]
