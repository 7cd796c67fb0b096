"""An independent reader of dyntex motion files, written from schemas/motion.schema.json alone:
decodes the packed sidecar, evaluates the channels at given times and prints node positions as
`dyntex pose` does. Usage: motion_decode.py MOTION.json RIG.json t1,t2,..."""
import json, math, os, struct, sys


def bits(data):
    for byte in data:
        for i in range(7, -1, -1):
            yield (byte >> i) & 1


def read_packed(path):
    data = open(path, "rb").read()
    assert data[:4] == b"DTXQ"
    version, count = struct.unpack_from("<II", data, 4)
    assert version == 1
    pos, channels = 12, []
    for _ in range(count):
        kind, index, parent, mean, step, K, m = struct.unpack_from("<BIiffHB", data, pos)
        pos += struct.calcsize("<BIiffHB")
        stream, nread, values = bits(data[pos:]), 0, []
        for _ in range(2 * K):
            zeros = 0
            while next(stream) == 0:
                zeros += 1
            w = 1
            for _ in range(zeros + m):
                w = (w << 1) | next(stream)
            nread += 2 * zeros + m + 1
            z = w - (1 << m)
            values.append(z // 2 if z % 2 == 0 else -(z // 2) - 1)
        pos += (nread + 7) // 8
        harm = [(values[2 * k] * step, values[2 * k + 1] * step) for k in range(K)]
        channels.append({"kind": ["bone_angle", "bone_local_angle"][kind], "index": index, "parent": parent,
                         "mean": mean, "harmonics": harm})
    assert pos == len(data)
    return channels


def main():
    motion_path, rig_path, times = sys.argv[1], sys.argv[2], [float(t) for t in sys.argv[3].split(",")]
    doc = json.load(open(motion_path))
    rig = json.load(open(rig_path))
    channels = doc["channels"]
    if "packed" in doc:
        channels = channels + read_packed(os.path.join(os.path.dirname(motion_path), doc["packed"]["file"]))
    nodes = [n["pos"] for n in rig["nodes"]]
    bones = [(b["from"], b["to"]) for b in rig["bones"]]
    out = []
    for t in times:
        if doc["periodic"]:
            t = math.fmod(t, doc["period"])
        local, parent = [0.0] * len(bones), [-1] * len(bones)
        for c in channels:
            v = c["mean"] + sum(re * math.cos(2 * math.pi * k * t / doc["period"]) -
                                im * math.sin(2 * math.pi * k * t / doc["period"])
                                for k, (re, im) in enumerate(c["harmonics"], start=1))
            local[c["index"]] = v
            if c["kind"] == "bone_local_angle":
                parent[c["index"]] = c["parent"]
        world = {}
        def angle(b):
            if b not in world:
                world[b] = local[b] + (angle(parent[b]) if parent[b] >= 0 else 0.0)
            return world[b]
        pos = {i: list(p) for i, p in enumerate(nodes)}
        ends = {to for _, to in bones}
        done = {i for i in range(len(nodes)) if i not in ends}  # roots stay at rest
        pending = list(range(len(bones)))
        while pending:  # parents before children
            rest = []
            for b in pending:
                f, to = bones[b]
                if f not in done:
                    rest.append(b)
                    continue
                a = angle(b)
                vx, vy = nodes[to][0] - nodes[f][0], nodes[to][1] - nodes[f][1]
                pos[to] = [pos[f][0] + math.cos(a) * vx - math.sin(a) * vy, pos[f][1] + math.sin(a) * vx + math.cos(a) * vy]
                done.add(to)
            pending = rest
        out.append([pos[i] for i in range(len(nodes))])
    print(json.dumps({"positions": out}))


main()
