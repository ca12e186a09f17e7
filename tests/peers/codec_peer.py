"""Codec conformance peer: the official LCM 1.5.3 generated Python code as the oracle.

Usage: codec_peer.py PYTHON_TYPES_DIR
       codec_peer.py PYTHON_TYPES_DIR random SEED COUNT TYPE...
The second form makes COUNT seeded random objects of each TYPE (from the class metadata, so
any schema works) and prints one JSON line {"type", "value" (tagged JSON), "bytes" (hex of the
official encoding)} per object.

The first form reads JSON lines {"type": "demo.sample_t", "value": <tagged JSON>, "bytes": "<hex>"} on stdin.
For each line it prints one JSON line:
  {"encoded": hex of the official encoding of "value",
   "decoded": tagged JSON of the official decoding of "bytes",
   "reencoded": hex of the official encoding of that decoded object}
or {"error": "..."} when anything raises. Floats travel as bit tags ("f32:7fc00001",
"f64:..."), never as decimal text, so NaN payloads and -0.0 survive the trip.
The object is built from the class's own __slots__/__typenames__/__dimensions__, so the peer
needs no per-type code.
"""
import importlib
import json
import struct
import sys
import traceback

sys.path.insert(0, sys.argv[1])

PRIMITIVES = {"int8_t", "int16_t", "int32_t", "int64_t", "byte", "float", "double", "string", "boolean"}


def resolve(typename):
    pkg, _, name = typename.rpartition(".")
    module = importlib.import_module(pkg if pkg else name)
    return getattr(module, name)


def scalar_in(tn, v):
    if tn == "float":
        assert v.startswith("f32:"), v
        return struct.unpack(">f", bytes.fromhex(v[4:]))[0]
    if tn == "double":
        assert v.startswith("f64:"), v
        return struct.unpack(">d", bytes.fromhex(v[4:]))[0]
    if tn == "boolean":
        assert isinstance(v, bool), v
        return v
    if tn == "string":
        assert isinstance(v, str), v
        return v
    if tn in PRIMITIVES:
        assert isinstance(v, int) and not isinstance(v, bool), v
        return v
    return build(resolve(tn), v)


def field_in(tn, dims, v):
    if not dims:
        return scalar_in(tn, v)
    assert isinstance(v, list), v
    if tn == "byte" and len(dims) == 1:
        return bytes(v)
    return [field_in(tn, dims[1:], x) for x in v]


def build(cls, value):
    obj = cls()
    assert set(value) == set(cls.__slots__), (sorted(value), cls.__slots__)
    for name, tn, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
        setattr(obj, name, field_in(tn, dims or [], value[name]))
    return obj


def scalar_out(tn, v):
    if tn == "float":
        return "f32:" + struct.pack(">f", v).hex()
    if tn == "double":
        return "f64:" + struct.pack(">d", v).hex()
    if tn == "boolean":
        return bool(v)
    if tn in PRIMITIVES:
        return v
    return tagged(v)


def field_out(tn, dims, v):
    if not dims:
        return scalar_out(tn, v)
    if tn == "byte" and len(dims) == 1:
        return list(bytes(v))
    return [field_out(tn, dims[1:], x) for x in v]


def tagged(obj):
    cls = type(obj)
    return {
        name: field_out(tn, dims or [], getattr(obj, name))
        for name, tn, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__)
    }


CHARS = "aZ0 #\u0000\u00fc\u00e9\u20ac\u4e2d\U0001d11e\U0001f600"
INT_BITS = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64}


class Random:
    """Seeded random objects biased towards edges: extreme ints, float bit patterns (NaN
    payloads, infinities, subnormals, signed zero), empty and multi-byte strings."""

    def __init__(self, seed, size):
        import random

        self.r = random.Random(seed)
        self.size = size

    def edge(self):
        return self.r.random() < 0.25

    def scalar(self, tn, depth):
        r = self.r
        if tn in INT_BITS:
            bits = INT_BITS[tn]
            lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
            return r.choice([lo, hi, 0, -1, 1]) if self.edge() else r.randint(lo, hi)
        if tn == "byte":
            return r.randint(0, 255)
        if tn == "boolean":
            return r.random() < 0.5
        if tn == "float":
            return struct.unpack(">f", r.getrandbits(32).to_bytes(4, "big"))[0] if self.edge() else r.uniform(-1e4, 1e4)
        if tn == "double":
            return struct.unpack(">d", r.getrandbits(64).to_bytes(8, "big"))[0] if self.edge() else r.uniform(-1e6, 1e6)
        if tn == "string":
            return "".join(r.choice(CHARS) for _ in range(self.length()))
        return self.obj(resolve(tn), depth + 1)

    def length(self):
        return 0 if self.r.random() < 0.33 else self.r.randint(0, self.size)

    def field(self, tn, dims, sizes, depth):
        if not dims:
            return self.scalar(tn, depth)
        d = dims[0]
        n = sizes[d] if isinstance(d, str) else int(d)
        items = [self.field(tn, dims[1:], sizes, depth) for _ in range(n)]
        return bytes(items) if tn == "byte" and len(dims) == 1 else items

    def obj(self, cls, depth=0):
        obj = cls()
        dim_names = {d for dims in cls.__dimensions__ if dims for d in dims if isinstance(d, str)}
        sizes = {}
        for name, tn, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
            if name in dim_names:
                # A dimension: at most `size`, and zero three structs deep (which bounds
                # self-recursive types such as other.tree_t).
                value = 0 if depth >= 3 else self.r.randint(0, self.size)
                sizes[name] = value
            else:
                value = self.field(tn, dims or [], sizes, depth)
            setattr(obj, name, value)
        return obj


def random_mode(seed, count, typenames):
    for ti, tn in enumerate(typenames):
        cls = resolve(tn)
        for i in range(count):
            gen = Random(seed * 1000003 + ti * 7919 + i, (0, 2, 5)[i % 3])
            obj = gen.obj(cls)
            out = {"type": tn, "value": tagged(obj), "bytes": obj.encode().hex()}
            sys.stdout.write(json.dumps(out) + "\n")
    sys.stdout.flush()


def main():
    if len(sys.argv) > 2 and sys.argv[2] == "random":
        random_mode(int(sys.argv[3]), int(sys.argv[4]), sys.argv[5:])
        return
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        try:
            req = json.loads(line)
            cls = resolve(req["type"])
            encoded = build(cls, req["value"]).encode()
            decoded = cls.decode(bytes.fromhex(req["bytes"]))
            out = {"encoded": encoded.hex(), "decoded": tagged(decoded), "reencoded": decoded.encode().hex()}
        except Exception:  # report, keep serving: one bad case must not hide the others
            out = {"error": traceback.format_exc()}
        sys.stdout.write(json.dumps(out) + "\n")
    sys.stdout.flush()


main()
