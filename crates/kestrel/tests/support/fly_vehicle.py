"""A vehicle for `kestrel fly`'s test, written with pymavlink (an implementation nobody
here wrote): binds a UDP port on 127.0.0.1 and prints it, waits for Kestrel's first
datagram, answers with PX4 heartbeats (a quadrotor, disarmed, POSCTL) from DELAY seconds
after it, every 0.25 s (and answers TIMESYNC requests from then on), and decodes everything Kestrel sends for SECONDS. Prints one JSON
line per message: {"t": seconds since Kestrel's first datagram, "type", "crc_ok",
"fields"}, then {"first_heartbeat_t": ...}.

With OBEY = "obey" it also acts on Kestrel's commands as PX4 does: MAV_CMD_DO_SET_MODE
(176) switches its heartbeat's custom mode (main mode param2 << 16 | sub mode param3 << 24)
and MAV_CMD_COMPONENT_ARM_DISARM (400) arms it (base mode | SAFETY_ARMED) once it is in
OFFBOARD (else it refuses: COMMAND_ACK result 4, as PX4 does); each command is acknowledged.

usage: fly_vehicle.py SECONDS DELAY [obey]
"""
import json
import math
import socket
import sys
import time

from pymavlink.dialects.v20 import common as mavlink2


class Out:
    def __init__(self, sock):
        self.sock = sock
        self.addr = None

    def write(self, b):
        if self.addr is not None:
            self.sock.sendto(b, self.addr)


def clean(v):
    if isinstance(v, float) and math.isnan(v):
        return "NaN"
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    return v


def main():
    seconds, delay = float(sys.argv[1]), float(sys.argv[2])
    obey = len(sys.argv) > 3 and sys.argv[3] == "obey"
    base_mode = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    custom_mode = 3 << 16  # POSCTL
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    print(sock.getsockname()[1], flush=True)
    out = Out(sock)
    mav = mavlink2.MAVLink(out, srcSystem=1, srcComponent=1)
    rx = mavlink2.MAVLink(None)
    rx.robust_parsing = True
    sock.settimeout(30.0)
    data, addr = sock.recvfrom(65536)
    t0 = time.monotonic()
    out.addr = addr
    sock.settimeout(0.01)
    first_hb = None
    next_hb = t0 + delay
    pending = [data]
    while time.monotonic() - t0 < seconds:
        now = time.monotonic()
        if now >= next_hb:
            mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4,
                               base_mode, custom_mode, mavlink2.MAV_STATE_STANDBY)
            # Its attitude with each heartbeat, and one status text after the first.
            mav.attitude_send(int((now - t0) * 1e3), 0.01, -0.02, 0.5, 0.0, 0.0, 0.0)
            if first_hb is None:
                first_hb = now - t0
                mav.statustext_send(mavlink2.MAV_SEVERITY_INFO, b"test vehicle ready")
            next_hb += 0.25
        try:
            d, _ = sock.recvfrom(65536)
            pending.append(d)
        except socket.timeout:
            pass
        for d in pending:
            t = time.monotonic() - t0
            for m in rx.parse_buffer(d) or []:
                typ = m.get_type()
                line = {"t": t, "type": typ, "crc_ok": typ != "BAD_DATA"}
                if typ != "BAD_DATA":
                    line["fields"] = {k: clean(v) for k, v in m.to_dict().items()
                                      if k != "mavpackettype"}
                print(json.dumps(line))
                if obey and typ == "COMMAND_LONG" and first_hb is not None:
                    result = mavlink2.MAV_RESULT_ACCEPTED
                    if m.command == mavlink2.MAV_CMD_DO_SET_MODE:
                        custom_mode = (int(m.param2) << 16) | (int(m.param3) << 24)
                    elif m.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
                        if (custom_mode >> 16) & 0xFF == 6:
                            base_mode |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
                        else:
                            result = mavlink2.MAV_RESULT_FAILED
                    mav.command_ack_send(m.command, result)
                    print(json.dumps({"t": t, "type": "VEHICLE_STATE",
                                      "fields": {"base_mode": base_mode,
                                                 "custom_mode": custom_mode}}))
                # Answer time-sync requests as PX4 does (tc1 = our clock, ns).
                if typ == "TIMESYNC" and m.tc1 == 0 and first_hb is not None:
                    mav.timesync_send(time.monotonic_ns(), m.ts1)
        pending = []
    print(json.dumps({"first_heartbeat_t": first_hb}), flush=True)


main()
