"""DepthError: a failed call, with its gRPC status code and the server's message."""
from __future__ import annotations

import grpc


class DepthError(RuntimeError):
    """A call that failed on the server or on the way there.

    `code` is the grpc.StatusCode (UNAVAILABLE when the server cannot be
    reached, DEADLINE_EXCEEDED, the server's INVALID_ARGUMENT,
    RESOURCE_EXHAUSTED, DATA_LOSS for a malformed map...), `details` the
    server's message and `target` the address called.
    """

    def __init__(self, code: grpc.StatusCode, details: str, target: str = "") -> None:
        self.code = code
        self.details = details
        self.target = target
        where = f"server {target}: " if target else ""
        super().__init__(f"{code.name}: {where}{details}")


def from_rpc_error(error: grpc.RpcError, target: str) -> DepthError:
    """The DepthError of a failed grpc call (sync or asyncio)."""
    code = error.code() if callable(getattr(error, "code", None)) else grpc.StatusCode.UNKNOWN
    details = error.details() if callable(getattr(error, "details", None)) else str(error)
    return DepthError(code or grpc.StatusCode.UNKNOWN, details or "", target)
