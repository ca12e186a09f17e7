"""Fill rules and a field-by-field comparison for the official LCM test suite's exchange.

Written for hsc-rig (not copied): it follows the protocol and fill rules of lcm-proj/lcm
test/c/common.c and test/python/client.py, on the official `lcm` module and the Python that the
official lcm-gen makes of the official test/types schemas (lcm/lcmtest/types). Shared by
lcmtest_client.py and lcmtest_server.py; the first argument of both is the directory holding
that generated Python (`lcm-gen -p --ppath DIR FILE.lcm`, one call per schema).
"""
import sys

ECHO_CHANNEL = "TEST_ECHO"
ECHO_REPLY_CHANNEL = "TEST_ECHO_REPLY"
QUIT_CHANNEL = "TEST_QUIT"
ECHO_ITERATIONS = 100


def load_types(types_dir):
    """Imports the generated packages from types_dir; returns (lcmtest, lcmtest2)."""
    sys.path.insert(0, types_dir)
    import lcmtest
    import lcmtest2
    return lcmtest, lcmtest2


def make_fillers(lcmtest, lcmtest2):
    """The typed tests in the official order: (channel stem, LCM class, iterations, fill)."""

    def primitives(n, sign):
        # A message's own values (sign +1) or an item of primitives_list_t (sign -1), integer
        # arithmetic as in common.c, so item 0 holds +0.0.
        v = sign * n
        m = lcmtest.primitives_t()
        m.i8 = sign * (n % 100)
        m.i16 = v * 10
        m.i64 = v * 10000
        m.position = [float(v)] * 3
        m.orientation = [float(v)] * 4
        m.num_ranges = n
        m.ranges = [sign * i for i in range(n)]
        m.name = "%d" % v
        m.enabled = (n % 2 == 1) if sign > 0 else (n % 2 == 0)
        return m

    def primitives_list(n):
        m = lcmtest.primitives_list_t()
        m.num_items = n
        m.items = [primitives(k, -1) for k in range(n)]
        return m

    def node(n):
        m = lcmtest.node_t()
        m.num_children = n
        m.children = [node(n - 1) for _ in range(n)] if n > 0 else []
        return m

    def multidim(n):
        m = lcmtest.multidim_array_t()
        m.size_a = m.size_b = m.size_c = n
        m.data = [[[(i * n + j) * n + k for k in range(n)] for j in range(n)] for i in range(n)]
        m.strarray = [["%d" % (i * n + k) for k in range(n)] for i in range(2)]
        return m

    def cross_package(n):
        m = lcmtest2.cross_package_t()
        m.primitives = primitives(n, 1)
        m.another = lcmtest2.another_type_t()
        m.another.val = n
        return m

    return [
        ("lcmtest_primitives_t", lcmtest.primitives_t, 1000, lambda n: primitives(n, 1)),
        ("lcmtest_primitives_list_t", lcmtest.primitives_list_t, 100, primitives_list),
        ("lcmtest_node_t", lcmtest.node_t, 7, node),
        ("lcmtest_multidim_array_t", lcmtest.multidim_array_t, 5, multidim),
        ("lcmtest2_cross_package_t", lcmtest2.cross_package_t, 100, cross_package),
    ]


def first_difference(actual, expected, path=""):
    """(field, expected, actual) of the first field where the messages differ, else None.
    Walks every slot of the generated classes, so every field is compared."""
    slots = getattr(type(expected), "__slots__", None)
    if slots is not None:
        for name in slots:
            sub = path + "." + name if path else name
            d = first_difference(getattr(actual, name), getattr(expected, name), sub)
            if d:
                return d
        return None
    if isinstance(expected, (list, tuple)):
        if len(actual) != len(expected):
            return (path + " (length)", len(expected), len(actual))
        for i, (a, e) in enumerate(zip(actual, expected)):
            d = first_difference(a, e, "%s[%d]" % (path, i))
            if d:
                return d
        return None
    if type(expected) is bool or type(actual) is bool:
        same = bool(actual) == bool(expected) and isinstance(actual, (bool, int))
    else:
        same = actual == expected
    return None if same else (path, expected, actual)
