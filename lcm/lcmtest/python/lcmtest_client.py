"""Client side of the official LCM test suite's exchange, on the official `lcm` module.

Written for hsc-rig (not copied): it follows the protocol of lcm-proj/lcm test/python/client.py
and test/c/client.c. Echo: 100 random payloads of 10..9999 bytes on TEST_ECHO, each to come
back unchanged on TEST_ECHO_REPLY. Then per type, in order, primitives_t (1000 iterations),
primitives_list_t (100), node_t (7), multidim_array_t (5), cross_package_t (100): iteration i
publishes fill(i) on test_<package>_<type> and expects fill(i + 1) on test_<package>_<type>_reply
within the timeout (official: 500 ms). Every reply field is compared. One line per test on
stdout; exit 1 at the first missing or wrong reply, naming type, iteration, field, expected and
actual.

Usage: lcmtest_client.py TYPES_DIR [--url URL] [--timeout-ms MS] [--corrupt ITERATION]
--corrupt sends a wrong request (the last item's name of primitives_list_t at that iteration),
for testing that a server notices.
"""
import argparse
import random
import sys

import lcm

import lcmtest_common as common


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("types_dir")
    ap.add_argument("--url", default="")
    ap.add_argument("--timeout-ms", type=int, default=500)
    ap.add_argument("--corrupt", type=int, default=None)
    args = ap.parse_args()
    lcmtest, lcmtest2 = common.load_types(args.types_dir)
    lc = lcm.LCM(args.url) if args.url else lcm.LCM()

    def fail(test, iteration, reason):
        print("%-32s : FAILED at iteration %d: %s" % (test, iteration, reason), flush=True)
        sys.exit(1)

    replies = []
    sub = lc.subscribe(common.ECHO_REPLY_CHANNEL, lambda ch, data: replies.append(data))
    for it in range(common.ECHO_ITERATIONS):
        data = random.randbytes(random.randint(10, 9999))
        lc.publish(common.ECHO_CHANNEL, data)
        if lc.handle_timeout(args.timeout_ms) <= 0 or not replies:
            fail("echo", it, "no reply on %s within %d ms" % (common.ECHO_REPLY_CHANNEL, args.timeout_ms))
        got = replies.pop(0)
        if got != data:
            fail("echo", it, "echo of %d bytes came back as %d different bytes" % (len(data), len(got)))
    lc.unsubscribe(sub)
    print("%-32s : PASSED (%d iterations)" % ("echo", common.ECHO_ITERATIONS), flush=True)

    for stem, cls, iterations, fill in common.make_fillers(lcmtest, lcmtest2):
        test = "test_" + stem
        replies = []
        sub = lc.subscribe(test + "_reply", lambda ch, data: replies.append(data))
        for it in range(iterations):
            request = fill(it)
            if args.corrupt == it and stem == "lcmtest_primitives_list_t" and request.items:
                request.items[-1].name += "x"
            lc.publish(test, request.encode())
            if lc.handle_timeout(args.timeout_ms) <= 0 or not replies:
                fail(test, it, "no reply on %s_reply within %d ms" % (test, args.timeout_ms))
            data = replies.pop(0)
            try:
                reply = cls.decode(data)
            except ValueError as e:
                fail(test, it, "%s: reply of %d bytes does not decode: %s" % (stem, len(data), e))
            d = common.first_difference(reply, fill(it + 1))
            if d:
                fail(test, it, "%s (reply for %d): field %s: expected %r, actual %r" % ((stem, it + 1) + d))
        lc.unsubscribe(sub)
        print("%-32s : PASSED (%d iterations)" % (test, iterations), flush=True)
    print("all tests passed", flush=True)


if __name__ == "__main__":
    main()
