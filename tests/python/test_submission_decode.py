"""The Argoverse 2 submission that `cogdrive eval --save-predictions X.parquet` writes, decoded
without the project's reader: a Thrift compact parser, a snappy decompressor and the
RLE/bit-packed level decoder written here from the specifications (apache/parquet-format
parquet.thrift and Encodings.md, the Thrift compact protocol, google/snappy
format_description.txt), sharing no code with src/io. The values are compared with the JSON
the same predictor run writes (`--save-predictions X.json`), parsed by Python's json.

Run by ctest (tests/CMakeLists.txt) with COGDRIVE_CLI and COGDRIVE_SHARED_DATA set; runs under
pytest or as a plain script.
"""

import json
import math
import os
import struct
import subprocess
import sys
import tempfile

# ---------------------------------------------------------------------------------------
# Thrift compact protocol: a struct becomes {field id: value}.


class Buf:
    def __init__(self, data, pos=0):
        self.data, self.pos = data, pos

    def byte(self):
        b = self.data[self.pos]
        self.pos += 1
        return b

    def take(self, n):
        assert self.pos + n <= len(self.data), "truncated"
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def varint(self):
        shift = value = 0
        while True:
            b = self.byte()
            value |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return value


def zigzag(v):
    return (v >> 1) ^ -(v & 1)


def read_value(buf, wire):
    if wire in (1, 2):  # bool inside a container: one byte
        return buf.byte() == 1
    if wire == 3:
        return struct.unpack("b", buf.take(1))[0]
    if wire in (4, 5, 6):
        return zigzag(buf.varint())
    if wire == 7:
        return struct.unpack("<d", buf.take(8))[0]
    if wire == 8:
        return bytes(buf.take(buf.varint()))
    if wire in (9, 10):
        header = buf.byte()
        n, element = header >> 4, header & 0x0F
        if n == 15:
            n = buf.varint()
        return [read_value(buf, element) for _ in range(n)]
    if wire == 11:
        n = buf.varint()
        if n == 0:
            return {}
        kinds = buf.byte()
        return {read_value(buf, kinds >> 4): read_value(buf, kinds & 0x0F) for _ in range(n)}
    if wire == 12:
        return read_struct(buf)
    raise AssertionError(f"thrift wire type {wire}")


def read_struct(buf):
    fields, last = {}, 0
    while True:
        header = buf.byte()
        if header == 0:
            return fields
        wire, delta = header & 0x0F, header >> 4
        fid = last + delta if delta else zigzag(buf.varint())
        last = fid
        fields[fid] = (wire == 1) if wire in (1, 2) else read_value(buf, wire)


# ---------------------------------------------------------------------------------------
# Snappy (format_description.txt): a varint length, then literals and back-references.


def snappy_decompress(data):
    buf = Buf(data)
    length = buf.varint()
    out = bytearray()
    while buf.pos < len(data):
        tag = buf.byte()
        kind = tag & 3
        if kind == 0:  # literal
            n = tag >> 2
            if n >= 60:
                extra = n - 59
                n = int.from_bytes(buf.take(extra), "little")
            out += buf.take(n + 1)
            continue
        if kind == 1:
            n = ((tag >> 2) & 7) + 4
            offset = ((tag >> 5) << 8) | buf.byte()
        elif kind == 2:
            n = (tag >> 2) + 1
            offset = int.from_bytes(buf.take(2), "little")
        else:
            n = (tag >> 2) + 1
            offset = int.from_bytes(buf.take(4), "little")
        assert 0 < offset <= len(out), "snappy offset"
        for _ in range(n):  # may overlap its own output
            out.append(out[-offset])
    assert len(out) == length, "snappy length"
    return bytes(out)


# ---------------------------------------------------------------------------------------
# RLE / bit-packed hybrid levels.


def hybrid(buf, end, bit_width, count):
    out = []
    while len(out) < count:
        assert buf.pos < end, "levels end early"
        header = buf.varint()
        if header & 1:  # bit-packed groups of 8, LSB first
            groups = header >> 1
            bits = int.from_bytes(buf.take(groups * bit_width), "little")
            for i in range(groups * 8):
                out.append((bits >> (i * bit_width)) & ((1 << bit_width) - 1))
        else:
            value = int.from_bytes(buf.take((bit_width + 7) // 8), "little")
            out += [value] * (header >> 1)
    return out[:count]


def bit_width(max_level):
    return max_level.bit_length()


# ---------------------------------------------------------------------------------------
# The file.

SCHEMA_TYPE, SCHEMA_REPETITION, SCHEMA_NAME, SCHEMA_CHILDREN, SCHEMA_CONVERTED, SCHEMA_LOGICAL = 1, 3, 4, 5, 6, 10
BYTE_ARRAY, DOUBLE = 6, 5
REQUIRED, OPTIONAL, REPEATED = 0, 1, 2


def decode(path):
    data = open(path, "rb").read()
    assert data[:4] == b"PAR1" and data[-4:] == b"PAR1"
    footer_len = struct.unpack("<I", data[-8:-4])[0]
    meta = read_struct(Buf(data, len(data) - 8 - footer_len))
    schema = meta[2]
    columns = {}
    for group in meta[4]:
        for chunk in group[1]:
            cm = chunk[3]
            name = cm[3][0].decode()
            is_list = len(cm[3]) == 3
            values = columns.setdefault(name, [])
            pos, left = cm[9], cm[5]
            while left > 0:
                buf = Buf(data, pos)
                header = read_struct(buf)
                body = data[buf.pos:buf.pos + header[3]]
                pos = buf.pos + header[3]
                assert header[1] == 0, "DATA_PAGE v1"
                dp = header[5]
                assert dp[2] == 0, "PLAIN values"
                if cm[4] == 1:
                    body = snappy_decompress(body)
                else:
                    assert cm[4] == 0
                assert len(body) == header[2]
                n = dp[1]
                left -= n
                page = Buf(body)
                if not is_list:
                    if cm[1] == BYTE_ARRAY:
                        for _ in range(n):
                            values.append(page.take(struct.unpack("<I", page.take(4))[0]).decode())
                    else:
                        values += struct.unpack(f"<{n}d", page.take(8 * n))
                    continue
                assert dp[3] == 3 and dp[4] == 3, "RLE levels"
                rep_len = struct.unpack("<I", page.take(4))[0]
                reps = hybrid(page, page.pos + rep_len, 1, n)
                def_len = struct.unpack("<I", page.take(4))[0]
                defs = hybrid(page, page.pos + def_len, bit_width(1), n)
                present = sum(1 for d in defs if d == 1)
                doubles = struct.unpack(f"<{present}d", page.take(8 * present))
                i = 0
                for r, d in zip(reps, defs):
                    if r == 0:
                        values.append([])
                    if d == 1:
                        values[-1].append(doubles[i])
                        i += 1
    return meta, schema, columns


def run_cli(*args):
    cli = os.environ["COGDRIVE_CLI"]
    subprocess.run([cli, *args], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def make_files(folder):
    data = os.path.join(os.environ["COGDRIVE_SHARED_DATA"], "av2")
    pq, js = os.path.join(folder, "p.parquet"), os.path.join(folder, "p.json")
    for out in (pq, js):
        run_cli("eval", "--data", data, "--predictor", "lane-following", "--save-predictions", out, "--no-progress")
    return pq, js


def test_submission_schema_and_values():
    with tempfile.TemporaryDirectory() as folder:
        pq, js = make_files(folder)
        meta, schema, columns = decode(pq)
        reference = json.load(open(js))

    # Schema: root, three flat required columns, two 3-level LISTs of required doubles.
    assert schema[0][SCHEMA_NAME] == b"schema" and schema[0][SCHEMA_CHILDREN] == 5
    names = [e[SCHEMA_NAME].decode() for e in schema[1:]]
    assert names == ["scenario_id", "track_id", "probability",
                     "predicted_trajectory_x", "list", "element",
                     "predicted_trajectory_y", "list", "element"]
    for e in schema[1:3]:  # strings: BYTE_ARRAY, UTF8 (converted 0), LogicalType STRING (1)
        assert e[SCHEMA_TYPE] == BYTE_ARRAY and e[SCHEMA_REPETITION] == REQUIRED
        assert e[SCHEMA_CONVERTED] == 0 and list(e[SCHEMA_LOGICAL]) == [1]
    assert schema[3][SCHEMA_TYPE] == DOUBLE and schema[3][SCHEMA_REPETITION] == REQUIRED
    for at in (4, 7):
        group, middle, leaf = schema[at], schema[at + 1], schema[at + 2]
        assert SCHEMA_TYPE not in group and group[SCHEMA_REPETITION] == REQUIRED
        assert group[SCHEMA_CHILDREN] == 1 and group[SCHEMA_CONVERTED] == 3  # LIST
        assert list(group[SCHEMA_LOGICAL]) == [3]                              # LogicalType LIST
        assert SCHEMA_TYPE not in middle and middle[SCHEMA_REPETITION] == REPEATED
        assert middle[SCHEMA_CHILDREN] == 1
        assert leaf[SCHEMA_TYPE] == DOUBLE and leaf[SCHEMA_REPETITION] == REQUIRED
        assert SCHEMA_CHILDREN not in leaf
    assert meta[6].decode().startswith("cogdrive ")
    assert len(meta[4]) == 1  # one row group
    for chunk in meta[4][0][1]:
        assert chunk[3][4] == 1  # SNAPPY

    # Values: one row per (scenario, track, mode), in sorted order; the probability of row k
    # is the scenario's (every track carries the same, a predictor's joint ones) over its sum.
    rows = list(zip(columns["scenario_id"], columns["track_id"], columns["probability"],
                    columns["predicted_trajectory_x"], columns["predicted_trajectory_y"]))
    assert meta[3] == len(rows) == meta[4][0][3]
    expected = []
    for scenario in sorted(reference):
        tracks = reference[scenario]
        first = tracks[sorted(tracks)[0]]["probabilities"]
        total = 0.0
        for p in first:
            total += p
        for track in sorted(tracks):
            t = tracks[track]
            assert t["probabilities"] == first
            for k, mode in enumerate(t["trajectories"]):
                expected.append((scenario, track, first[k] / total,
                                 [pt[0] for pt in mode], [pt[1] for pt in mode]))
    assert len(reference) == 4
    assert len(rows) == len(expected)
    for got, want in zip(rows, expected):
        assert got == tuple(want)  # exact: doubles round-trip through both files
        assert len(got[3]) == 60
    for scenario in reference:  # each track's rows: the scenario's K probabilities, sum 1
        for track in reference[scenario]:
            ps = [r[2] for r in rows if r[0] == scenario and r[1] == track]
            assert math.isclose(sum(ps), 1.0, rel_tol=1e-12)


def test_snappy_decoder_on_known_streams():
    # Hand-made streams: a literal, then a 1-byte-offset copy that overlaps its output.
    assert snappy_decompress(bytes([6, 0x00, ord("a"), 0x05, 0x01])) == b"aaaaaa"[:6]
    literal = bytes([3, 0x08, ord("x"), ord("y"), ord("z")])
    assert snappy_decompress(literal) == b"xyz"


if __name__ == "__main__":
    failed = 0
    for name, fn in sorted(globals().items()):
        if name.startswith("test_") and callable(fn):
            try:
                fn()
                print("PASS", name)
            except Exception as e:  # noqa: BLE001 - report and go on
                failed += 1
                print("FAIL", name, repr(e))
    sys.exit(1 if failed else 0)
