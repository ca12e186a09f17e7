"""Codec conformance peer: the official LCM 1.5.3 generated Python code as the oracle.

Usage: codec_peer.py PYTHON_TYPES_DIR
Reads JSON lines {"type": "demo.sample_t", "value": <tagged JSON>, "bytes": "<hex>"} on stdin.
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


def main():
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
