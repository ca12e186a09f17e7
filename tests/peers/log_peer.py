"""Log-file conformance peer on the official LCM 1.5.3 Python lcm.EventLog.

  log_peer.py read FILE   prints one JSON line {"eventnum", "timestamp", "channel", "data" (hex)}
                          per event, then END
  log_peer.py write FILE  reads JSON lines {"timestamp", "channel", "data" (hex)} from stdin and
                          writes each with EventLog.write_event, then prints END
"""
import json
import sys

import lcm


def read(path):
    log = lcm.EventLog(path, "r")
    for ev in log:
        sys.stdout.write(
            json.dumps(
                {"eventnum": ev.eventnum, "timestamp": ev.timestamp, "channel": ev.channel, "data": ev.data.hex()}
            )
            + "\n"
        )
    log.close()
    print("END", flush=True)


def write(path):
    log = lcm.EventLog(path, "w", overwrite=True)
    for line in sys.stdin:
        if line.strip():
            ev = json.loads(line)
            log.write_event(ev["timestamp"], ev["channel"], bytes.fromhex(ev["data"]))
    log.close()
    print("END", flush=True)


if sys.argv[1] == "read":
    read(sys.argv[2])
elif sys.argv[1] == "write":
    write(sys.argv[2])
else:
    sys.exit("unknown mode " + sys.argv[1])
