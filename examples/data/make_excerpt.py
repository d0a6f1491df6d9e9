#!/usr/bin/env python3
"""Makes cmu_002_05_excerpt.bvh from the CMU clip 02_05 (BVH conversion with the CC_Base skeleton).

Run by hand, once; nothing in the build, the tests or the examples runs it or reads its source.
    python3 make_excerpt.py SOURCE.bvh OUTPUT.bvh

What it keeps (examples/data/README.md says why):
  * the joints in KEEP and every joint between them and the root, in the source's order; the
    other joints are leaf subtrees (fingers, toes, face, twist and share bones, ribs) and do not
    move any kept joint;
  * a kept joint whose children are all dropped ends in an End Site: at the OFFSET of the
    dropped child named in END_SITE_FROM (so the End Site is exactly where that joint was), or
    at END_SITE_ESTIMATED (the head top, which the source skeleton does not have);
  * source frames FIRST, FIRST + STEP, ... (COUNT of them), values copied verbatim.
"""
import sys

KEEP = [
    "CC_Base_Hip", "CC_Base_Pelvis",
    "CC_Base_L_Thigh", "CC_Base_L_Calf", "CC_Base_L_Foot", "CC_Base_L_ToeBase",
    "CC_Base_R_Thigh", "CC_Base_R_Calf", "CC_Base_R_Foot", "CC_Base_R_ToeBase",
    "CC_Base_Waist", "CC_Base_Spine01", "CC_Base_Spine02",
    "CC_Base_NeckTwist01", "CC_Base_NeckTwist02", "CC_Base_Head",
    "CC_Base_L_Clavicle", "CC_Base_L_Upperarm", "CC_Base_L_Forearm", "CC_Base_L_Hand",
    "CC_Base_R_Clavicle", "CC_Base_R_Upperarm", "CC_Base_R_Forearm", "CC_Base_R_Hand",
]
END_SITE_FROM = {
    "CC_Base_L_ToeBase": "CC_Base_L_MidToe1",  # the middle toe's base joint
    "CC_Base_R_ToeBase": "CC_Base_R_MidToe1",
    "CC_Base_L_Hand": "CC_Base_L_Mid1",        # the middle finger's knuckle
    "CC_Base_R_Hand": "CC_Base_R_Mid1",
}
# In CC_Base_Head's frame +y is up along the neck and +z forward; the source's eyes are at
# y = 8.2, z = 8.2. The head top is placed 12.3 above them, over the joint: an estimate.
END_SITE_ESTIMATED = {"CC_Base_Head": ["0.000000", "20.500000", "0.000000"]}
FIRST, STEP, COUNT = 0, 2, 180


def read(path):
    lines = open(path).read().split("\n")
    nodes, stack, channel_count, i = [], [], 0, 0
    while lines[i].split()[:1] != ["MOTION"]:
        t = lines[i].split()
        if t and t[0] in ("ROOT", "JOINT", "End"):
            node = {"name": t[1] if t[0] != "End" else None, "parent": stack[-1] if stack else -1,
                    "children": [], "channels": [], "first": channel_count}
            if node["parent"] >= 0:
                nodes[node["parent"]]["children"].append(len(nodes))
            nodes.append(node)
        elif t and t[0] == "{":
            stack.append(len(nodes) - 1)
        elif t and t[0] == "}":
            stack.pop()
        elif t and t[0] == "OFFSET":
            nodes[-1]["offset"] = t[1:4]
        elif t and t[0] == "CHANNELS":
            nodes[-1]["channels"] = t[2:2 + int(t[1])]
            nodes[-1]["first"] = channel_count
            channel_count += int(t[1])
        i += 1
    frame_time = float(lines[i + 2].split()[2])
    rows = [l.split() for l in lines[i + 3:] if l.strip()]
    assert all(len(r) == channel_count for r in rows)
    return nodes, frame_time, rows


def main(source, output):
    nodes, frame_time, rows = read(source)
    index = {n["name"]: k for k, n in enumerate(nodes) if n["name"]}
    kept = set()
    for name in KEEP:
        k = index[name]
        while k >= 0:
            kept.add(k)
            k = nodes[k]["parent"]
    out, columns = ["HIERARCHY"], []

    def emit(k, depth):
        n, pad = nodes[k], "    " * depth
        out.append(pad + ("ROOT " if n["parent"] < 0 else "JOINT ") + n["name"])
        out.append(pad + "{")
        out.append(pad + "    OFFSET " + " ".join(n["offset"]))
        out.append(pad + "    CHANNELS %d %s" % (len(n["channels"]), " ".join(n["channels"])))
        columns.extend(range(n["first"], n["first"] + len(n["channels"])))
        children = [c for c in n["children"] if c in kept]
        for c in children:
            emit(c, depth + 1)
        if not children:
            if n["name"] in END_SITE_FROM:
                offset = nodes[index[END_SITE_FROM[n["name"]]]]["offset"]
            else:
                offset = END_SITE_ESTIMATED[n["name"]]
            out.append(pad + "    End Site")
            out.append(pad + "    {")
            out.append(pad + "        OFFSET " + " ".join(offset))
            out.append(pad + "    }")
        out.append(pad + "}")

    emit(0, 0)
    picked = [rows[FIRST + STEP * f] for f in range(COUNT)]
    out.append("MOTION")
    out.append("Frames: %d" % COUNT)
    out.append("Frame Time: %.6f" % (STEP / round(1.0 / frame_time)))  # 1/30 s, not 2 x 0.016667
    out.extend(" ".join(r[c] for c in columns) for r in picked)
    open(output, "w").write("\n".join(out) + "\n")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
