"""Channel settings shared by the sync and asyncio clients (as client/channel.cc).

ChannelSettings holds the one copy of each default; the clients and the
command line take theirs from it.

Targets as in depthctl: "host:port", "ipv4:h1:p1,h2:p2", "dns:///name:port";
the service config balances several addresses round robin and retries calls
that fail with UNAVAILABLE.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import grpc

SERVICE = "depth.v1.DepthService"


@dataclass(frozen=True)
class ChannelSettings:
    # Required: validate() refuses "". The default only lets ChannelSettings()
    # give the other fields' defaults.
    target: str = ""
    tls: bool = False
    ca: Optional[str] = None
    cert: Optional[str] = None
    key: Optional[str] = None
    server_name: Optional[str] = None
    token: Optional[str] = None
    # A file holding the token (read once, surrounding whitespace stripped),
    # so that it stays out of command lines and the process list.
    token_file: Optional[str] = None
    # Sent as depth-client-id: without tokens the server tells callers apart
    # by it (else by their address) to share its queues fairly.
    client_id: Optional[str] = None
    # Deadline of each unary call; None or 0 = none. Streams are not bounded.
    deadline_s: Optional[float] = 30.0
    # How long a stream that lost its server keeps resuming on new calls
    # (backoff as the retries', with jitter) before it fails; 0 = never.
    reconnect_timeout_s: float = 30.0
    # Attempts per call on UNAVAILABLE, including the first; 1 = no retries.
    retries: int = 3
    max_message_mb: int = 64
    keepalive_ms: int = 0

    def __post_init__(self) -> None:
        if self.token_file is None:
            return
        if self.token:
            raise ValueError("token, token_file: give one of them, not both")
        token = _read(self.token_file, "token_file").decode("utf-8", "replace").strip()
        if not token:
            raise ValueError(f"token_file: {os.fspath(self.token_file)} is empty")
        object.__setattr__(self, "token", token)

    def validate(self) -> None:
        if not isinstance(self.target, str) or not self.target:
            raise ValueError("target: no server address given")
        if (self.cert is None) != (self.key is None):
            raise ValueError("cert, key: mutual TLS needs both a client certificate and its key")
        if (self.ca or self.cert or self.server_name) and not self.tls:
            raise ValueError("ca, cert, key, server_name: need tls=True")
        if self.client_id is not None and (not isinstance(self.client_id, str)
                                           or not 0 < len(self.client_id) <= 128
                                           or not self.client_id.isprintable()
                                           or not self.client_id.isascii()):
            raise ValueError("client_id: must be 1 to 128 printable ASCII characters, "
                             f"got {self.client_id!r}")
        if self.deadline_s is not None and not self.deadline_s >= 0:
            raise ValueError(f"deadline_s: must be >= 0 or None, got {self.deadline_s!r}")
        if isinstance(self.reconnect_timeout_s, bool) \
                or not isinstance(self.reconnect_timeout_s, (int, float)) \
                or not 0 <= self.reconnect_timeout_s < float("inf"):
            raise ValueError("reconnect_timeout_s: must be a finite number of seconds >= 0, "
                             f"got {self.reconnect_timeout_s!r}")
        if not isinstance(self.retries, int) or self.retries < 1:
            raise ValueError(f"retries: must be an integer >= 1, got {self.retries!r}")
        if not isinstance(self.max_message_mb, int) or not 1 <= self.max_message_mb < 2048:
            raise ValueError(f"max_message_mb: must be in [1, 2047], got {self.max_message_mb!r}")
        if not isinstance(self.keepalive_ms, int) or self.keepalive_ms < 0:
            raise ValueError(f"keepalive_ms: must be an integer >= 0, got {self.keepalive_ms!r}")

    @property
    def timeout(self) -> Optional[float]:
        return self.deadline_s if self.deadline_s else None

    def metadata(self) -> Optional[Tuple[Tuple[str, str], ...]]:
        # Per-call metadata rather than call credentials, which gRPC refuses
        # on insecure channels (trusted networks, tests).
        metadata = []
        if self.token:
            metadata.append(("authorization", f"Bearer {self.token}"))
        if self.client_id:
            metadata.append(("depth-client-id", self.client_id))
        return tuple(metadata) or None

    def service_config(self) -> str:
        config = {"loadBalancingConfig": [{"round_robin": {}}]}
        if self.retries > 1:
            config["methodConfig"] = [{
                "name": [{"service": SERVICE}],
                "retryPolicy": {"maxAttempts": self.retries, "initialBackoff": "0.100s",
                                "maxBackoff": "2s", "backoffMultiplier": 2.0,
                                "retryableStatusCodes": ["UNAVAILABLE"]},
            }]
        return json.dumps(config)

    def options(self) -> List[Tuple[str, object]]:
        size = self.max_message_mb << 20
        options: List[Tuple[str, object]] = [
            ("grpc.max_send_message_length", size),
            ("grpc.max_receive_message_length", size),
            # A call is retried only while its request is still buffered whole.
            ("grpc.per_rpc_retry_buffer_size", size),
            ("grpc.enable_retries", 1 if self.retries > 1 else 0),
            ("grpc.service_config", self.service_config()),
        ]
        if self.keepalive_ms:
            options += [("grpc.keepalive_time_ms", self.keepalive_ms),
                        ("grpc.keepalive_timeout_ms", 20000),
                        ("grpc.keepalive_permit_without_calls", 1)]
        if self.server_name:
            options.append(("grpc.ssl_target_name_override", self.server_name))
        return options

    def credentials(self) -> Optional[grpc.ChannelCredentials]:
        if not self.tls:
            return None
        return grpc.ssl_channel_credentials(
            root_certificates=_read(self.ca, "ca"),
            private_key=_read(self.key, "key"),
            certificate_chain=_read(self.cert, "cert"))


def _read(path: Optional[str], name: str) -> Optional[bytes]:
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise ValueError(f"{name}: cannot read {os.fspath(path)}: {e.strerror}") from e


def channel_args(settings: ChannelSettings) -> Sequence:
    """(target, credentials or None, options) after validation."""
    settings.validate()
    return settings.target, settings.credentials(), settings.options()
