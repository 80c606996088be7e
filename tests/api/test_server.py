"""The real server: uvicorn on a free 127.0.0.1 port, over TCP."""

import socket
import threading
import time

import httpx
import uvicorn

from app.core.config import Settings
from app.main import create_app


def test_uvicorn_serves_the_api_over_tcp_on_loopback():
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))  # our own socket: no race between picking the port and binding it
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(create_app(Settings()), log_config=None, lifespan="on"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 15
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive()
        time.sleep(0.02)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10) as http:
            assert http.get("/readyz").json()["status"] == "ready"
            fk = http.post("/v1/fk", json={"joints_deg": [10, 60, -70, 10, -90, 30]}).json()
            pose = {"position_mm": fk["pose"]["position_mm"], "quaternion_wxyz": fk["pose"]["quaternion_wxyz"]}
            ik = http.post("/v1/ik", json={"pose": pose}).json()
            assert ik["reachable"] is True
            bad = http.post("/v1/fk", content="joints", headers={"content-type": "text/plain"})
            assert bad.status_code == 415 and bad.headers["content-type"] == "application/problem+json"
    finally:
        server.should_exit = True
        thread.join(10)
    assert not thread.is_alive()
