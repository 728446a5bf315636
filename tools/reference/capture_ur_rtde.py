"""Regenerates tools/reference/fixtures/ur_rtde_requests.json: the RTDE packages that a third-party
client, ur-rtde 1.6.5's `RTDEReceiveInterface`, sends to a controller, so reachcast's codec
(ur/src/rtde.rs) is held to bytes it did not write.

    pip install -r tools/reference/requirements.txt
    python3 tools/reference/capture_ur_rtde.py

A minimal controller on 127.0.0.77:30004 answers the handshake (protocol version, controller
version 5.11.6, an output recipe typed from TYPES below) and records every package it receives;
it streams nothing, so each client gives up after its handshake, which is all that is kept. It
runs the client twice: with a short custom output list, and with the client's own default list
(whose types are not answered: the setup is refused with NOT_FOUND and the client stops there).
"""

import json
import pathlib
import socket
import struct
import multiprocessing

import rtde_receive

OUT = pathlib.Path(__file__).parent / "fixtures" / "ur_rtde_requests.json"
HOST = "127.0.0.77"
CUSTOM = ["timestamp", "actual_q", "actual_TCP_pose", "robot_mode", "safety_mode"]
TYPES = {
    "timestamp": "DOUBLE",
    "actual_q": "VECTOR6D",
    "actual_TCP_pose": "VECTOR6D",
    "robot_mode": "INT32",
    "safety_mode": "INT32",
}


def package(kind, payload=b""):
    return struct.pack(">HB", 3 + len(payload), ord(kind)) + payload


def serve(server, pipe):
    packages = []
    try:
        answer(server, packages)
    finally:
        pipe.send(packages)


def answer(server, packages):
    conn, _ = server.accept()
    conn.settimeout(5)
    buf = b""
    try:
        while True:
            while len(buf) < 3 or len(buf) < struct.unpack(">H", buf[:2])[0]:
                chunk = conn.recv(4096)
                if not chunk:
                    return
                buf += chunk
            size = struct.unpack(">H", buf[:2])[0]
            raw, buf = buf[:size], buf[size:]
            packages.append(raw.hex())
            kind = chr(raw[2])
            if kind == "V":
                conn.sendall(package("V", b"\x01"))
            elif kind == "v":
                conn.sendall(package("v", struct.pack(">IIII", 5, 11, 6, 0)))
            elif kind == "O":
                names = raw[11:].decode().rstrip(",").split(",")
                types = [TYPES.get(n, "NOT_FOUND") for n in names]
                conn.sendall(package("O", b"\x01" + ",".join(types).encode()))
            elif kind in "SP":
                conn.sendall(package(kind, b"\x01"))
    except (socket.timeout, ConnectionError):
        return
    finally:
        conn.close()


def capture(variables):
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind((HOST, 30004))
    server.listen(1)
    # The controller runs in a process of its own: the client holds the interpreter's lock while
    # it connects, so a thread could not answer it.
    theirs, ours = multiprocessing.Pipe()
    controller = multiprocessing.Process(target=serve, args=(server, theirs))
    controller.start()
    try:
        client = rtde_receive.RTDEReceiveInterface(HOST, 125.0, variables)
        client.disconnect()
    except RuntimeError as e:
        print(f"client stopped: {e}")
    packages = ours.recv()
    controller.join()
    server.close()
    return packages


def main():
    custom = capture(CUSTOM)
    default = capture([])
    OUT.write_text(
        json.dumps(
            {
                "client": "ur-rtde 1.6.5 RTDEReceiveInterface",
                "custom": {"variables": CUSTOM, "frequency": 125.0, "packages": custom},
                "default": {"frequency": 125.0, "packages": default},
            },
            indent=1,
        )
        + "\n"
    )
    print(f"wrote {OUT}: {len(custom)} and {len(default)} packages")


if __name__ == "__main__":
    main()
