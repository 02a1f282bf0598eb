#!/usr/bin/python3
"""Independent check of a direx MCAP recording with Debian's python3-protobuf.

Parses the MCAP container record by record (from the public specification,
independently of the C++ reader), decodes every payload with message classes
built from the schema records' FileDescriptorSets, and prints one JSON object
with per-topic counts. Works on truncated files: stops at the first
incomplete record.

    /usr/bin/python3 read_mcap.py FILE [FILE ...] [--steps]

With several files (the segments of a run's recording set) the counts are
summed. With --steps, "steps" holds per topic and robot the sim steps
(SensorSample.step, PoseFrame.step) of the decoded messages, merged over the
files, as sorted inclusive ranges [[first, last], ...].
"""
import json
import struct
import sys
import zlib

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

MAGIC = b"\x89MCAP0\r\n"


def message_class(pool, name):
    desc = pool.FindMessageTypeByName(name)
    if hasattr(message_factory, "GetMessageClass"):
        return message_factory.GetMessageClass(desc)
    return message_factory.MessageFactory(pool).GetPrototype(desc)


class Reader:
    def __init__(self):
        self.pool = descriptor_pool.DescriptorPool()
        self.files = set()
        self.schemas = {}
        self.channels = {}
        self.topics = {}
        self.total = 0
        self.steps = None  # {topic: {robot: set(step)}} with --steps

    def string(self, b, pos):
        (n,) = struct.unpack_from("<I", b, pos)
        return b[pos + 4:pos + 4 + n], pos + 4 + n

    def schema(self, c):
        (sid,) = struct.unpack_from("<H", c, 0)
        name, pos = self.string(c, 2)
        encoding, pos = self.string(c, pos)
        data, pos = self.string(c, pos)
        assert encoding == b"protobuf", encoding
        fds = descriptor_pb2.FileDescriptorSet.FromString(data)
        for f in fds.file:
            if f.name not in self.files:
                self.pool.Add(f)
                self.files.add(f.name)
        self.schemas[sid] = (name.decode(), message_class(self.pool, name.decode()))

    def channel(self, c):
        cid, sid = struct.unpack_from("<HH", c, 0)
        topic, _ = self.string(c, 4)
        self.channels[cid] = (topic.decode(), sid)

    def message(self, c):
        cid, _seq, log_time, publish_time = struct.unpack_from("<HIQQ", c, 0)
        topic, sid = self.channels[cid]
        name, cls = self.schemas[sid]
        t = self.topics.setdefault(topic, {"schema": name, "count": 0, "decoded": 0,
                                           "decode_errors": 0, "tick_sum": "0",
                                           "publish_before_log": 0})
        t["count"] += 1
        self.total += 1
        if publish_time <= log_time:
            t["publish_before_log"] += 1
        try:
            msg = cls.FromString(c[22:])
            t["decoded"] += 1
            if "tick" in msg.DESCRIPTOR.fields_by_name:
                t["tick_sum"] = str(int(t["tick_sum"]) + msg.tick)
            fields = msg.DESCRIPTOR.fields_by_name
            if self.steps is not None and "step" in fields and "robot_id" in fields:
                robots = self.steps.setdefault(topic, {})
                robots.setdefault(msg.robot_id, set()).add(msg.step)
        except Exception:  # a payload that is not the channel's type
            t["decode_errors"] += 1

    def read(self, b):
        # Each file of a set has its own ids.
        self.schemas, self.channels = {}, {}
        if b[:8] != MAGIC:
            raise ValueError("not an MCAP file")
        pos = 8
        while pos + 9 <= len(b):
            op, n = struct.unpack_from("<BQ", b, pos)
            if pos + 9 + n > len(b):
                return False  # truncated
            c = b[pos + 9:pos + 9 + n]
            pos += 9 + n
            if op == 0x03:
                self.schema(c)
            elif op == 0x04:
                self.channel(c)
            elif op == 0x05:
                self.message(c)
            elif op == 0x06:
                _start, _end, size, crc = struct.unpack_from("<QQQI", c, 0)
                compression, p = self.string(c, 28)
                assert compression == b"", compression
                (rlen,) = struct.unpack_from("<Q", c, p)
                records = c[p + 8:p + 8 + rlen]
                assert len(records) == size
                if crc and zlib.crc32(records) != crc:
                    raise ValueError("chunk CRC mismatch")
                q = 0
                while q < len(records):
                    iop, m = struct.unpack_from("<BQ", records, q)
                    ic = records[q + 9:q + 9 + m]
                    q += 9 + m
                    if iop == 0x03:
                        self.schema(ic)
                    elif iop == 0x04:
                        self.channel(ic)
                    elif iop == 0x05:
                        self.message(ic)
            elif op == 0x0F:
                (crc,) = struct.unpack_from("<I", c, 0)
                if crc and zlib.crc32(b[:pos - 9 - n]) != crc:
                    raise ValueError("data section CRC mismatch")
                return b[-8:] == MAGIC
        return False


def ranges(steps):
    out = []
    for s in sorted(steps):
        if out and s == out[-1][1] + 1:
            out[-1][1] = s
        else:
            out.append([s, s])
    return out


def main():
    files = [a for a in sys.argv[1:] if a != "--steps"]
    r = Reader()
    if "--steps" in sys.argv[1:]:
        r.steps = {}
    out = {"mode": "python", "complete": False, "error": None, "files": []}
    for name in files:
        with open(name, "rb") as f:
            data = f.read()
        entry = {"file": name, "complete": False, "error": None}
        try:
            entry["complete"] = r.read(data)
        except Exception as e:  # report, do not crash: the C++ test reads this
            entry["error"] = repr(e)
        out["files"].append(entry)
    out["complete"] = all(e["complete"] for e in out["files"])
    errors = [e["error"] for e in out["files"] if e["error"]]
    out["error"] = "; ".join(errors) if errors else None
    out["total"] = r.total
    out["topics"] = r.topics
    if r.steps is not None:
        out["steps"] = {topic: {str(robot): ranges(s) for robot, s in robots.items()}
                        for topic, robots in r.steps.items()}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
