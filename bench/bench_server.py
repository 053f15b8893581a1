"""A depth_server process for the Python benchmarks: started on a free port
of 127.0.0.1, its address read from what it prints."""
import re
import subprocess
import threading
import time
from typing import Tuple


def start_server(binary: str, *flags: str) -> Tuple[subprocess.Popen, str]:
    """Starts `binary` with the SGBM engine and `flags`; returns the process
    and its address. RuntimeError when it does not come up in 120 s."""
    process = subprocess.Popen([binary, "--host=127.0.0.1", "--port=0", "--metrics_port=0",
                                "--stereo_engine=sgbm", *flags],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    found = {}

    def pump():
        for line in process.stdout:
            m = re.search(r"listening on port (\d+)", line)
            if m:
                found["port"] = m.group(1)
    threading.Thread(target=pump, daemon=True).start()
    deadline = time.time() + 120
    while "port" not in found and time.time() < deadline and process.poll() is None:
        time.sleep(0.05)
    if "port" not in found:
        process.kill()
        raise RuntimeError("depth_server did not start")
    return process, f"127.0.0.1:{found['port']}"
