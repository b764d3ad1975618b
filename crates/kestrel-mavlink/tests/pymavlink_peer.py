"""An independent MAVLink peer for kestrel-mavlink's tests (pymavlink, common dialect).

  decode FILE   print one JSON object per message found in FILE (bytes as sent), with
                type, seq, ids, whether pymavlink accepted the CRC, and the fields
  vehicle FILE  write what a PX4 vehicle would send (heartbeat armed in OFFBOARD,
                ATTITUDE, LOCAL_POSITION_NED, HIGHRES_IMU, STATUSTEXT, a TIMESYNC
                request) with garbage bytes in between
"""
import json
import math
import sys

from pymavlink.dialects.v20 import common as mavlink2


def clean(v):
    if isinstance(v, float) and math.isnan(v):
        return "NaN"
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    return v


def decode(path):
    data = open(path, "rb").read()
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    for m in mav.parse_buffer(data) or []:
        t = m.get_type()
        out = {"type": t, "crc_ok": t != "BAD_DATA"}
        if t != "BAD_DATA":
            out.update(seq=m.get_seq(), sysid=m.get_srcSystem(), compid=m.get_srcComponent(),
                       msgid=m.get_msgId(), v2=m.get_msgbuf()[0] == 0xFD)
            out["fields"] = {k: clean(v) for k, v in m.to_dict().items() if k != "mavpackettype"}
        print(json.dumps(out))


class Sink:
    def __init__(self):
        self.buf = bytearray()

    def write(self, b):
        self.buf += b


def vehicle(path):
    f = Sink()
    mav = mavlink2.MAVLink(f, srcSystem=1, srcComponent=1)
    f.write(b"\x00garbage\xfd\x03")  # noise, and a false start byte
    # PX4 OFFBOARD: main mode 6 in bits 16-23; armed + custom mode enabled.
    mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4,
                       mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                       6 << 16, mavlink2.MAV_STATE_ACTIVE)
    mav.attitude_send(12345, 0.1, -0.2, 1.5, 0.01, 0.02, 0.03)
    f.write(b"\xfe\x09zz")  # a cut MAVLink 1 start
    mav.local_position_ned_send(12346, 1.0, -2.0, -0.5, 0.1, 0.2, 0.3)
    mav.highres_imu_send(777000, 0.1, 0.2, -9.81, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0, 0, 20.0, 0x3F)
    mav.statustext_send(mavlink2.MAV_SEVERITY_INFO, b"EKF2 IMU0 is using external vision")
    mav.timesync_send(0, 123456789)
    # A frame with a corrupted CRC (must be counted and dropped).
    bad = bytearray(mav.attitude_encode(1, 9.0, 9.0, 9.0, 0, 0, 0).pack(mav))
    bad[-1] ^= 0xFF
    f.write(bytes(bad))
    open(path, "wb").write(bytes(f.buf))


if __name__ == "__main__":
    {"decode": decode, "vehicle": vehicle}[sys.argv[1]](sys.argv[2])
