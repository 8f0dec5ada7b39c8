#!/usr/bin/env bash
# Builds the seed corpora of the fuzz targets (fuzz/corpus/<target>/) from the repository's samples
# and fixtures and, where present, ../shared/data. Big files become truncated copies (first frames
# or first sequences) so executions stay fast.
#
# The corpora hold dataset bytes (RepCount among them) and are never committed: fuzz/.gitignore
# ignores corpus/ and artifacts/.
#
# Usage: fuzz/seed.sh [PMC_BINARY]   (the binary, default target/release/pmc or $PMC, converts a few
# real files to CSV / NPY / pmc JSON seeds; without one those seeds are skipped with a message)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
data="$root/../shared/data"
out="$here/corpus"
fx="$root/crates/pmc-io/tests/fixtures"
pmc="${1:-${PMC:-$root/target/release/pmc}}"

mkdir -p "$out"
for t in mediapipe openpose alphapose coco csv npy pmc_json repcount deepmimic pennaction program edit_ops library model; do
  mkdir -p "$out/$t"
done
[ -d "$data" ] || echo "seed.sh: $data not found: seeding from the repository's samples only" >&2

python3 - "$root" "$data" "$out" "$fx" <<'PY'
import json, os, struct, sys, glob, csv, io
root, data, out, fx = sys.argv[1:5]

def put(target, name, b):
    if isinstance(b, str):
        b = b.encode()
    with open(os.path.join(out, target, name), "wb") as f:
        f.write(b)

def read(p):
    with open(p, "rb") as f:
        return f.read()

def pack(*parts):
    b = b""
    for k, p in enumerate(parts):
        if k + 1 < len(parts):
            b += struct.pack("<I", len(p))
        b += p
    return b

# --- MediaPipe: fixtures and first-N-frame copies of the sports2d reference keypoints.
for p in glob.glob(os.path.join(fx, "mediapipe_*.json")) + [os.path.join(fx, "sports2d_excerpt_mediapipe.json"),
                                                           os.path.join(fx, "malformed.json"), os.path.join(fx, "nan.json")]:
    put("mediapipe", os.path.basename(p), read(p))
for src in [os.path.join(root, "samples/sports2d/reference_keypoints_mediapipe_box_person.json"),
            os.path.join(data, "sports2d_demo/reference_keypoints_mediapipe_box_person.json")]:
    if not os.path.exists(src):
        continue
    d = json.load(open(src))
    for n in (1, 3, 8):
        e = dict(d, frames=d["frames"][:n])
        put("mediapipe", f"sports2d_first{n}.json", json.dumps(e))
    e = dict(d, frames=d["frames"][10:14:2])  # a gap in the frame numbers
    put("mediapipe", "sports2d_gap.json", json.dumps(e))

# --- OpenPose: fixture folders, frames joined by 0x1E.
for dname in ("openpose_body25", "openpose_coco18", "openpose_bad_count"):
    files = sorted(glob.glob(os.path.join(fx, dname, "*_keypoints.json")))
    put("openpose", dname, b"\x1e".join(read(f) for f in files))
    put("openpose", dname + "_first", read(files[0]))

# --- AlphaPose, COCO: fixtures.
for p in glob.glob(os.path.join(fx, "alphapose_*.json")):
    put("alphapose", os.path.basename(p), read(p))
for p in glob.glob(os.path.join(fx, "coco*.json")):
    put("coco", os.path.basename(p), read(p))

# --- CSV, pmc JSON: fixtures (real-file conversions are added below by the shell).
for p in glob.glob(os.path.join(fx, "*.csv")):
    put("csv", os.path.basename(p), read(p))
for p in glob.glob(os.path.join(fx, "sequence_*.json")):
    put("pmc_json", os.path.basename(p), read(p))

# --- NPY: hand-made arrays of every dtype, byte order and header version the parser reads.
def npy(descr, shape, body, version=1):
    sh = "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
    h = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (descr, sh)
    pre = 10 if version == 1 else 12
    h += " " * ((64 - (pre + len(h) + 1) % 64) % 64) + "\n"
    hb = h.encode()
    lenb = struct.pack("<H", len(hb)) if version == 1 else struct.pack("<I", len(hb))
    return b"\x93NUMPY" + bytes([version, 0]) + lenb + hb + body
T, J = 3, 13
vals = [(t * 7 + j * 3 + c) % 50 + 1.5 for t in range(T) for j in range(J) for c in range(2)]
put("npy", "f4_T3_J13_2.npy", npy("<f4", (T, J, 2), struct.pack("<%df" % len(vals), *vals)))
put("npy", "f8_be_T3_J13_2.npy", npy(">f8", (T, J, 2), struct.pack(">%dd" % len(vals), *vals)))
vals3 = [v for t in range(T) for j in range(J) for v in ((t + j) / 40.0, (t * j % 13) / 13.0, 0.9 if j % 5 else 0.0)]
put("npy", "f4_T3_J13_3_unit.npy", npy("<f4", (T, J, 3), struct.pack("<%df" % len(vals3), *vals3)))
ivals = [int(v) for v in vals]
put("npy", "i4_T3_J13_2.npy", npy("<i4", (T, J, 2), struct.pack("<%di" % len(ivals), *ivals)))
put("npy", "i8_T3_J13_2_v2.npy", npy("<i8", (T, J, 2), struct.pack("<%dq" % len(ivals), *ivals), version=2))
put("npy", "u1_T3_J13_2.npy", npy("|u1", (T, J, 2), bytes(ivals)))
put("npy", "u2_T2_J17_2.npy", npy("<u2", (2, 17, 2), struct.pack("<68H", *range(100, 168))))

# --- RepCount: the first sequences of each split (whole, and the first cut to 40 frames), with
# and without the detected file.
def npy_rows(raw, start, end):
    """Rows [start, end) of an NPY array, with the header's first dimension rewritten."""
    major = raw[6]
    hl, pre = (struct.unpack("<H", raw[8:10])[0], 10) if major == 1 else (struct.unpack("<I", raw[8:12])[0], 12)
    header = raw[pre:pre + hl].decode()
    body = raw[pre + hl:]
    shape = eval(header[header.index("'shape'") + 8:].split(")")[0].strip(" :") + ")")
    row = 1
    for s in shape[1:]:
        row *= s
    size = {"u1": 1, "u2": 2}[header.split("'descr':")[1].split("'")[1][1:]]
    descr = header.split("'descr':")[1].split("'")[1]
    return npy(descr, (end - start,) + tuple(shape[1:]), body[start * row * size:end * row * size])

for split in ("repcount_dev", "repcount_dev_mix"):
    d = os.path.join(data, split)
    if not os.path.isdir(d):
        continue
    lines = open(os.path.join(d, "index.csv")).read().splitlines()
    kp = read(os.path.join(d, "keypoints_xy_u16.npy"))
    det = read(os.path.join(d, "detected_u8.npy"))
    header, rows = lines[0], list(csv.reader(lines[1:3]))
    for k in (1, 2):
        end = int(rows[k - 1][2]) + int(rows[k - 1][3])
        idx = "\n".join([header] + lines[1:1 + k]) + "\n"
        put("repcount", f"{split}_first{k}", pack(idx.encode(), npy_rows(kp, 0, end), npy_rows(det, 0, end)))
        put("repcount", f"{split}_first{k}_nodet", pack(idx.encode(), npy_rows(kp, 0, end), b""))
    r = rows[0]
    cyc = [c for c in r[6].split(";") if c and int(c.split("-")[1]) <= 40]
    typ = r[7].split(";")[:len(cyc)]
    s = io.StringIO()
    csv.writer(s, lineterminator="\n").writerow([r[0], r[1], "0", "40", r[4], str(len(cyc)), ";".join(cyc), ";".join(typ), r[8]])
    put("repcount", f"{split}_cut40", pack((header + "\n" + s.getvalue()).encode(), npy_rows(kp, 0, 40), npy_rows(det, 0, 40)))
    # Program seeds: the real transcripts.
    for k, row in enumerate(csv.reader(lines[1:11])):
        put("program", f"{split}_transcript{k}", row[8])

# --- DeepMimic: fixtures, and the first frames of every real clip.
for p in glob.glob(os.path.join(fx, "*deepmimic*")) + glob.glob(os.path.join(fx, "humanoid3d_*")):
    put("deepmimic", os.path.basename(p), read(p))
for p in sorted(glob.glob(os.path.join(data, "deepmimic/motions/*.txt"))):
    d = json.load(open(p))
    put("deepmimic", os.path.basename(p) + ".first4", json.dumps(dict(d, Frames=d["Frames"][:4])))
for p in sorted(glob.glob(os.path.join(data, "deepmimic/joints3d/*.json")))[:5]:
    d = json.load(open(p))
    e = dict(d, positions=d["positions"][:4])
    if "t" in d:
        e["t"] = d["t"][:4]
    put("deepmimic", os.path.basename(p) + ".first4", json.dumps(e))

# --- Penn Action: a few real MAT-files as they are (doubles, and x / y stored as uint8 / uint16;
# 1605's x and y streams lack the zlib end), the same with every variable inflated to a plain
# miMATRIX (so mutations reach the matrix parser, not only zlib), and truncated copies.
import zlib
def mat_inflated(b):
    out, pos = bytearray(b[:128]), 128
    while pos + 8 <= len(b):
        size = struct.unpack_from("<I", b, pos + 4)[0]
        out += zlib.decompressobj().decompress(b[pos + 8:pos + 8 + size])
        pos += 8 + size
    return bytes(out)
for clip in ("0002", "0115", "0100", "1605", "2173"):
    p = os.path.join(data, "penn_action/labels", clip + ".mat")
    if not os.path.exists(p):
        continue
    b = read(p)
    put("pennaction", clip + ".mat", b)
    put("pennaction", clip + "_inflated.mat", mat_inflated(b))
    if clip == "0002":
        for n in (127, 128, 200, len(b) // 2, len(b) - 3):
            put("pennaction", f"{clip}_cut{n}.mat", b[:n])

# --- Programs and edit operations: every form of the grammars.
for k, s in enumerate([
    "jump_jack x5; squat x3", "squat", "squat x 2, push_up*3", "squatx3", "jump_jack ×4;", "  situp X12 ; pull_up x1000",
    '{"blocks": [{"concept": "squat", "count": 3}, {"concept": "jump_jack", "count": 1}]}',
    '[{"concept": "push_up", "count": 2}]', "squat x0", "squat; ; jump_jack", "bench_pressing x7,front_raise x2,pommelhorse",
]):
    put("program", f"hand{k}", s)
for k, s in enumerate([
    "count 1 8; delete 2", "insert 1 squat x2", "replace 1 squat", "speed 1 1.5", "count 2 3; speed 1 0.05; insert 3 jump_jack",
    "delete 1;;", "speed 2 20", "insert 0 push_up x1000; replace 4 situp",
]):
    put("edit_ops", f"hand{k}", s)

# --- Concept library: the bundled one, and a one-concept, one-group cut of it.
lib = json.load(open(os.path.join(root, "models/default/concepts.json")))
put("library", "default_concepts.json", json.dumps(lib))
small = dict(lib, concepts=[dict(lib["concepts"][0])])
small["concepts"][0].pop("modes", None)
put("library", "one_concept.json", json.dumps(small))
two = dict(lib, concepts=lib["concepts"][:2])
put("library", "two_concepts.json", json.dumps(two))

# --- Description model: the bundled model (config + weights).
m = os.path.join(root, "models/default")
put("model", "default", pack(read(os.path.join(m, "config.json")), read(os.path.join(m, "model.safetensors"))))
PY

# Real files through pmc's own writers: CSV, NPY and pmc JSON seeds.
if [ -x "$pmc" ]; then
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' EXIT
  src="$out/mediapipe/sports2d_first8.json"
  if [ -f "$src" ]; then
    "$pmc" convert "$src" -o "$tmp/s.csv" && cp "$tmp/s.csv" "$out/csv/sports2d_first8.csv"
    "$pmc" convert "$src" -o "$tmp/s.npy" && cp "$tmp/s.npy" "$out/npy/sports2d_first8.npy"
    "$pmc" convert "$src" -o "$tmp/s.json" && cp "$tmp/s.json" "$out/pmc_json/sports2d_first8.json"
    "$pmc" convert "$src" -o "$tmp/c13.csv" --to-layout common13 && cp "$tmp/c13.csv" "$out/csv/sports2d_first8_common13.csv"
  fi
  dm="$out/deepmimic/humanoid3d_walk.txt.first4"
  if [ -f "$dm" ]; then
    cp "$dm" "$tmp/humanoid3d_walk.txt"
    "$pmc" convert "$tmp/humanoid3d_walk.txt" -o "$tmp/w.npy" && cp "$tmp/w.npy" "$out/npy/deepmimic_walk_first4.npy"
    "$pmc" convert "$tmp/humanoid3d_walk.txt" -o "$tmp/w.json" && cp "$tmp/w.json" "$out/pmc_json/deepmimic_walk_first4.json"
  fi
  if [ -d "$data/repcount_dev" ]; then
    # A labelled pmc JSON (labels, cycles): the first sequence of repcount_dev, cut to 40 frames.
    mkdir -p "$tmp/rc"
    python3 - "$out/repcount/repcount_dev_cut40" "$tmp/rc" <<'PY'
import struct, sys, os
b = open(sys.argv[1], "rb").read()
parts = []
for _ in range(2):
    n = struct.unpack("<I", b[:4])[0]; parts.append(b[4:4 + n]); b = b[4 + n:]
parts.append(b)
for name, p in zip(["index.csv", "keypoints_xy_u16.npy", "detected_u8.npy"], parts):
    open(os.path.join(sys.argv[2], name), "wb").write(p)
PY
    "$pmc" convert "$tmp/rc" -o "$tmp/rc_json" --to json >/dev/null && cp "$tmp"/rc_json/*.json "$out/pmc_json/" 
    "$pmc" convert "$tmp/rc" -o "$tmp/rc_csv" --to csv >/dev/null && for f in "$tmp"/rc_csv/*.csv; do cp "$f" "$out/csv/repcount_$(basename "$f")"; done
  fi
else
  echo "seed.sh: no pmc binary at $pmc: CSV / NPY / pmc JSON seeds from real files skipped" >&2
fi

for t in "$out"/*/; do
  printf '%-10s %3d files %8d bytes\n' "$(basename "$t")" "$(ls "$t" | wc -l)" "$(cat "$t"/* 2>/dev/null | wc -c)"
done
