"""Server side of the official LCM test suite's exchange, on the official `lcm` module.

Written for hsc-rig (not copied): it follows the protocol of lcm-proj/lcm test/c/server.c.
Echoes every TEST_ECHO message unchanged on TEST_ECHO_REPLY; answers each request on
test_<package>_<type> with fill(count + 1) on test_<package>_<type>_reply and counts it per
type; a primitives_t request whose i64 is 0 (the first of a client run) resets every count
first; any message on TEST_QUIT stops it. Like server.c it does not check requests (a request
that does not decode raises). Prints READY once subscribed.

Usage: lcmtest_server.py TYPES_DIR [--url URL] [--corrupt ITERATION]
--corrupt answers the multidim_array_t request of that iteration with the last data element
off by one, for testing that a client notices.
"""
import argparse

import lcm

import lcmtest_common as common


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("types_dir")
    ap.add_argument("--url", default="")
    ap.add_argument("--corrupt", type=int, default=None)
    args = ap.parse_args()
    lcmtest, lcmtest2 = common.load_types(args.types_dir)
    lc = lcm.LCM(args.url) if args.url else lcm.LCM()
    tests = common.make_fillers(lcmtest, lcmtest2)
    counts = {stem: 0 for stem, _, _, _ in tests}
    state = {"quit": False}

    def on_quit(channel, data):
        state["quit"] = True

    def on_echo(channel, data):
        lc.publish(common.ECHO_REPLY_CHANNEL, data)

    def answerer(stem, cls, fill):
        def handler(channel, data):
            request = cls.decode(data)
            if stem == "lcmtest_primitives_t" and request.i64 == 0:
                for key in counts:
                    counts[key] = 0
            reply = fill(counts[stem] + 1)
            if args.corrupt == counts[stem] and stem == "lcmtest_multidim_array_t":
                reply.data[-1][-1][-1] += 1
            lc.publish(channel + "_reply", reply.encode())
            counts[stem] += 1
        return handler

    lc.subscribe(common.QUIT_CHANNEL, on_quit)
    lc.subscribe(common.ECHO_CHANNEL, on_echo)
    for stem, cls, _, fill in tests:
        lc.subscribe("test_" + stem, answerer(stem, cls, fill))
    print("READY", flush=True)
    while not state["quit"]:
        lc.handle_timeout(200)
    print("quit: " + " ".join("%s=%d" % kv for kv in counts.items()), flush=True)


if __name__ == "__main__":
    main()
