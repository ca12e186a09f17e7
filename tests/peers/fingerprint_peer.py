"""Prints the official full fingerprint of each named type.

Usage: fingerprint_peer.py PYTHON_TYPES_DIR TYPE...
Output: one line "TYPE 0x<16 hex>" per TYPE, read from the official generated Python
_get_packed_fingerprint() (big-endian u64).
"""
import importlib
import struct
import sys

sys.path.insert(0, sys.argv[1])
for typename in sys.argv[2:]:
    pkg, _, name = typename.rpartition(".")
    cls = getattr(importlib.import_module(pkg if pkg else name), name)
    (fp,) = struct.unpack(">Q", cls._get_packed_fingerprint())
    print("%s 0x%016x" % (typename, fp))
