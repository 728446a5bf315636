"""Regenerates tools/reference/fixtures/myo_ble.json, which holds reachcast's codec of the Myo
armband's Bluetooth protocol (datasets/src/myo/ble.rs) to the decoders and commands of the PyPI
package dl-myo 1.1.8: random IMU and EMG notifications with dl-myo's readings of them (`IMUData`,
`EMGData`), firmware versions (`FirmwareVersion`), and the bytes of the commands a sensor sends
(`SetMode`, `SetSleepMode`, `Vibrate`).

    pip install -r tools/reference/requirements.txt
    python3 tools/reference/generate_myo.py
"""

import json
import pathlib
import random

from myo.commands import SetMode, SetSleepMode, Vibrate
from myo.types import (
    ClassifierMode,
    EMGData,
    EMGMode,
    FirmwareVersion,
    IMUData,
    IMUMode,
    SleepMode,
    VibrationType,
)

OUT = pathlib.Path(__file__).parent / "fixtures" / "myo_ble.json"


def main():
    rng = random.Random(20261214)
    imu = []
    for _ in range(100):
        packet = bytes(rng.randrange(256) for _ in range(20))
        decoded = IMUData(packet)
        o = decoded.orientation
        imu.append(
            {
                "bytes": packet.hex(),
                "orientation_wxyz": [o.w, o.x, o.y, o.z],
                "accelerometer_g": decoded.accelerometer,
                "gyroscope_deg_s": decoded.gyroscope,
            }
        )
    emg = []
    for _ in range(100):
        packet = bytes(rng.randrange(256) for _ in range(16))
        decoded = EMGData(packet)
        emg.append({"bytes": packet.hex(), "samples": [list(decoded.sample1), list(decoded.sample2)]})
    versions = []
    for major, minor, patch, rev in [(1, 5, 1970, 2), (1, 0, 0, 1), (1, 5, 1931, 3)]:
        packet = major.to_bytes(2, "little") + minor.to_bytes(2, "little")
        packet += patch.to_bytes(2, "little") + rev.to_bytes(2, "little")
        decoded = FirmwareVersion(packet)
        versions.append(
            {
                "bytes": packet.hex(),
                "major": decoded._major,
                "minor": decoded._minor,
                "patch": decoded._patch,
                "hardware_rev": decoded._hardware_rev.value,
            }
        )
    commands = {
        "raw_emg_imu_data_no_classifier": SetMode(
            ClassifierMode.DISABLED, EMGMode.SEND_RAW, IMUMode.SEND_DATA
        ).data.hex(),
        "nothing": SetMode(ClassifierMode.DISABLED, EMGMode.NONE, IMUMode.NONE).data.hex(),
        "never_sleep": SetSleepMode(SleepMode.NEVER_SLEEP).data.hex(),
        "normal_sleep": SetSleepMode(SleepMode.NORMAL).data.hex(),
        "vibrate_short": Vibrate(VibrationType.SHORT).data.hex(),
    }
    OUT.write_text(
        json.dumps(
            {
                "generator": "dl-myo 1.1.8",
                "imu": imu,
                "emg": emg,
                "firmware_versions": versions,
                "commands": commands,
            },
            separators=(",", ":"),
        )
        + "\n"
    )
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
