"""UDPM conformance peer on the official LCM 1.5.3 Python bindings (liblcm underneath).

  udpm_peer.py sub URL CHANNEL_REGEX TIMEOUT_S
      Subscribes, prints READY, then one JSON line {"channel", "data" (hex)} per message until
      stdin closes or TIMEOUT_S passed, then DONE.
  udpm_peer.py pub URL
      Reads lines "CHANNEL SALT SIZE" on stdin; for each publishes the pattern payload
      (byte i = (i*7 + SALT) % 251, the same pattern as hsc_tests::payload::pattern) and prints
      SENT. A line "hex CHANNEL HEX" publishes those exact bytes instead. Driven line by line so the test can ask again for a message the kernel dropped.
"""
import json
import select
import sys
import time

import lcm


def pattern(size, salt):
    return bytes((i * 7 + salt) % 251 for i in range(size))


def sub(url, channel, timeout_s):
    lc = lcm.LCM(url)

    def handler(ch, data):
        sys.stdout.write(json.dumps({"channel": ch, "data": data.hex()}) + "\n")
        sys.stdout.flush()

    lc.subscribe(channel, handler)
    print("READY", flush=True)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([lc.fileno(), sys.stdin], [], [], 0.05)
        if lc.fileno() in ready:
            lc.handle()
        if sys.stdin in ready and not sys.stdin.readline():
            break
    print("DONE", flush=True)


def pub(url):
    lc = lcm.LCM(url)
    for line in sys.stdin:
        if not line.strip():
            continue
        words = line.split()
        if words[0] == "hex":
            lc.publish(words[1], bytes.fromhex(words[2]) if len(words) > 2 else b"")
        else:
            channel, salt, size = words
            lc.publish(channel, pattern(int(size), int(salt)))
        print("SENT", flush=True)


def main():
    mode, url = sys.argv[1], sys.argv[2]
    if mode == "sub":
        sub(url, sys.argv[3], float(sys.argv[4]))
    elif mode == "pub":
        pub(url)
    else:
        sys.exit("unknown mode " + mode)


main()
