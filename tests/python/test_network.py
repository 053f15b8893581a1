"""TLS, mutual TLS, tokens, round robin and a server killed mid-call."""
import sys
import threading
import time

import grpc
import pytest

from conftest import TLS_SERVER_NAME, TOKEN, run, textured_pair, tls_file, tokens_file
from depth_client import DepthClient, DepthError


def test_tls_with_tokens(start_server, tmp_path, small_pair):
    server = start_server(f"--tls_cert={tls_file('server.pem')}",
                          f"--tls_key={tls_file('server.key')}",
                          f"--auth_token_file={tokens_file(tmp_path)}")
    secure = dict(tls=True, ca=tls_file("ca.pem"), server_name=TLS_SERVER_NAME)
    with DepthClient(server.address, token=TOKEN, **secure) as client:
        assert client.health()
        assert client.estimate_stereo(*small_pair).disparity.shape == (48, 64)
    for token in (None, "wrong"):
        with DepthClient(server.address, token=token, **secure) as client:
            with pytest.raises(DepthError) as error:
                client.server_info()
            assert error.value.code == grpc.StatusCode.UNAUTHENTICATED
    with DepthClient(server.address, token=TOKEN, retries=1) as plaintext:
        with pytest.raises(DepthError) as error:
            plaintext.server_info()
        assert error.value.code == grpc.StatusCode.UNAVAILABLE


def test_token_file_from_the_library_and_the_cli(start_server, tmp_path):
    server = start_server(f"--tls_cert={tls_file('server.pem')}",
                          f"--tls_key={tls_file('server.key')}",
                          f"--auth_token_file={tokens_file(tmp_path)}")
    token_file = tmp_path / "token"
    token_file.write_text(f"  {TOKEN}\n")
    secure = dict(tls=True, ca=tls_file("ca.pem"), server_name=TLS_SERVER_NAME)
    with DepthClient(server.address, token_file=str(token_file), **secure) as client:
        assert client.server_info().stereo_model.engine == "sgbm"
    with pytest.raises(ValueError, match="token, token_file"):
        DepthClient(server.address, token="x", token_file=str(token_file), **secure)
    with pytest.raises(ValueError, match="token_file: cannot read"):
        DepthClient(server.address, token_file=str(tmp_path / "missing"), **secure)
    cli = run([sys.executable, "-m", "depth_client", "info", f"--server={server.address}",
               "--tls", f"--tls_ca={tls_file('ca.pem')}",
               f"--tls_server_name={TLS_SERVER_NAME}", f"--token_file={token_file}"])
    assert cli.returncode == 0, cli.stderr
    assert "engine: sgbm" in cli.stdout


def test_mutual_tls_needs_the_client_certificate(start_server):
    server = start_server(f"--tls_cert={tls_file('server.pem')}",
                          f"--tls_key={tls_file('server.key')}",
                          f"--tls_client_ca={tls_file('ca.pem')}")
    secure = dict(tls=True, ca=tls_file("ca.pem"), server_name=TLS_SERVER_NAME)
    with DepthClient(server.address, cert=tls_file("client.pem"), key=tls_file("client.key"),
                     **secure) as client:
        assert client.server_info().stereo_model.engine == "sgbm"
    with DepthClient(server.address, retries=1, deadline_s=10, **secure) as client:
        with pytest.raises(DepthError) as error:
            client.server_info()
        assert error.value.code == grpc.StatusCode.UNAVAILABLE


def test_several_addresses_are_balanced_round_robin(start_server, small_pair):
    first, second = start_server(), start_server()
    before = (first.requests_served(), second.requests_served())
    with DepthClient(f"ipv4:{first.address},{second.address}") as client:
        for _ in range(10):
            client.estimate_stereo(*small_pair)
    served = (first.requests_served() - before[0], second.requests_served() - before[1])
    assert sum(served) == 10
    assert served[0] >= 3 and served[1] >= 3, served


def _finishes(action, timeout_s):
    """Runs `action` in a thread; returns (finished in time, its exception)."""
    outcome = {}

    def body():
        try:
            action()
        except BaseException as e:  # noqa: B902 - reported to the test.
            outcome["error"] = e
    thread = threading.Thread(target=body, daemon=True)
    thread.start()
    thread.join(timeout_s)
    return not thread.is_alive(), outcome.get("error")


def test_a_server_killed_mid_stream_is_a_clear_error_not_a_hang(start_server):
    server = start_server()
    pairs = (textured_pair(height=240, width=320, seed=i % 4) for i in range(100000))
    client = DepthClient(server.address, retries=1)
    stream = client.stream_stereo(pairs, window=2)
    assert next(stream).frame_index == 0
    server.kill()

    def drain():
        for _ in stream:
            pass
    finished, error = _finishes(drain, 60)
    assert finished, "the stream hung after the server died"
    assert isinstance(error, DepthError) and error.code == grpc.StatusCode.UNAVAILABLE
    client.close()


def test_a_server_killed_during_unary_calls_is_unavailable(start_server, aloe):
    server = start_server()
    client = DepthClient(server.address, retries=1, deadline_s=60)
    client.estimate_stereo(*aloe)
    errors = []

    def calls():
        while True:
            try:
                client.estimate_stereo(*aloe)
            except DepthError as e:
                errors.append(e)
                return
    thread = threading.Thread(target=calls, daemon=True)
    thread.start()
    time.sleep(0.3)
    server.kill()
    thread.join(60)
    assert not thread.is_alive(), "a call hung after the server died"
    assert errors[0].code == grpc.StatusCode.UNAVAILABLE
    client.close()
