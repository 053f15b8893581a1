"""Python client of the depth.v1 gRPC depth estimation service.

    import depth_client
    with depth_client.DepthClient("localhost:50051") as client:
        result = client.estimate_stereo("left.png", "right.png")
        result.disparity  # float32 HxW numpy array

`depth_client.aio.DepthClient` offers the same calls for asyncio.

Conventions: numpy images are RGB unless a call says color_order="bgr" (as
cv2.imread gives them); maps come back as read-only float32 arrays; every
call takes timeout= seconds (default: the client's deadline_s); failures are
DepthError with the grpc.StatusCode in `.code`, bad arguments ValueError.
"""
from depth_client._version import __version__
from depth_client.calibration import Calibration
from depth_client.client import DepthClient, StereoStreamIterator
from depth_client.errors import DepthError
from depth_client.messages import (MonoResult, Rectification, StereoResult, StreamStats,
                                   OUTPUTS)
from depth_client._proto.depth.v1 import depth_service_pb2 as proto
# The asyncio client, reachable as depth_client.aio after `import depth_client`.
from depth_client import aio

__all__ = ["__version__", "aio", "Calibration", "DepthClient", "DepthError", "MonoResult",
           "OUTPUTS", "Rectification", "StereoResult", "StereoStreamIterator", "StreamStats",
           "proto"]
