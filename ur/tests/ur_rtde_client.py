"""Reads a fake UR controller through ur-rtde 1.6.5, a third-party client, and prints what it read
as JSON: `python3 ur_rtde_client.py HOST REGISTER`. Run by ur/tests/fake_ur.rs."""

import json
import sys
import time

import dashboard_client
import rtde_receive

host, register = sys.argv[1], int(sys.argv[2])


def settle(receive):
    """Waits for the stream's first packages."""
    for _ in range(100):
        if receive.getTimestamp() > 0:
            return
        time.sleep(0.01)


# Its default output list: everything it can show.
receive = rtde_receive.RTDEReceiveInterface(host, 125.0)
settle(receive)
default = {
    "q": receive.getActualQ(),
    "tcp": receive.getActualTCPPose(),
    "robot_mode": receive.getRobotMode(),
    "safety_mode": receive.getSafetyMode(),
    "runtime_state": receive.getRuntimeState(),
    "timestamp": receive.getTimestamp(),
}
receive.disconnect()

# A short list of its own choosing.
variables = ["timestamp", "actual_q", "safety_mode", f"output_int_register_{register}"]
receive = rtde_receive.RTDEReceiveInterface(host, 125.0, variables)
settle(receive)
custom = {
    "q": receive.getActualQ(),
    "safety_mode": receive.getSafetyMode(),
    "register": receive.getOutputIntRegister(register),
}
receive.disconnect()

dashboard = dashboard_client.DashboardClient(host)
dashboard.connect()
answers = {
    "robotmode": dashboard.robotmode(),
    "safetystatus": dashboard.safetystatus(),
    "remote": dashboard.isInRemoteControl(),
    "program": dashboard.programState(),
}
dashboard.disconnect()

print(json.dumps({"default": default, "custom": custom, "dashboard": answers}))
