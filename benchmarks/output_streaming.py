"""Peak RSS and seconds of `fastfeat lines` and `fastfeat render` on a LAZ detect output: streamed
(the file holds the detection's spacing) against read whole (the same file without it).

    python benchmarks/output_streaming.py [--points 3000000]

A box with a cylinder is sampled (i.i.d.), written as LAZ with UTM-sized offsets and detected
with `fastfeat detect`; a copy of the output without the fastfeat VLR stands for an output of an
older version or another tool, where the spacing must be measured again over every point. Each
command runs in a fresh process; peak RSS is its VmHWM (interpreter and imports included).
"""
import argparse
import os
import subprocess
import sys
import tempfile

CHILD = """
import sys, time
from fastfeat.cli import main
def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM"):
            return int(line.split()[1]) / 1024
t = time.perf_counter()
code = main(sys.argv[1:] + ["--quiet"])
print(f"{time.perf_counter() - t:.2f} {hwm():.0f} {code}")
"""


def _run(*args):
    out = subprocess.run([sys.executable, "-c", CHILD, *map(str, args)], check=True, capture_output=True, text=True)
    sec, mb, code = out.stdout.split()
    if code != "0":
        raise SystemExit(f"fastfeat {' '.join(map(str, args))} exited {code}")
    return float(sec), float(mb)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=3_000_000)
    args = ap.parse_args()
    import laspy

    from fastfeat import datasets
    from fastfeat.io.metadata import RECORD_ID, USER_ID

    v, f = datasets.box_cylinder_mesh()
    pts = datasets.sample_mesh(v, f, args.points, sampling="uniform", seed=1).points * 100 + [500000, 4000000, 100]
    with tempfile.TemporaryDirectory() as d:
        src, out, bare = (os.path.join(d, n) for n in ("in.laz", "out.laz", "bare.laz"))
        header = laspy.LasHeader(point_format=6, version="1.4")
        header.offsets, header.scales = [500000, 4000000, 0], [1e-4] * 3
        las = laspy.LasData(header)
        las.x, las.y, las.z = pts.T
        las.write(src)
        del pts, las
        sec, mb = _run("detect", src, "-o", out)
        print(f"{args.points:,} points: detect {sec:.1f} s, peak RSS {mb:.0f} MB")
        las = laspy.read(out)
        las.header.vlrs = [x for x in las.header.vlrs if not (x.user_id == USER_ID and x.record_id == RECORD_ID)]
        las.write(bare)
        del las
        print("| command | streamed: s / peak MB | whole file: s / peak MB | peak ratio |")
        print("|---|---:|---:|---:|")
        for name, extra in (("lines", ("-o", os.path.join(d, "l.obj"))),
                            ("render", ("-o", os.path.join(d, "r.png"), "--lines"))):
            a = _run(name, out, *extra, "--overwrite")
            b = _run(name, bare, *extra, "--overwrite")
            print(f"| {name} | {a[0]:.1f} / {a[1]:.0f} | {b[0]:.1f} / {b[1]:.0f} | {a[1] / b[1]:.2f} |", flush=True)


if __name__ == "__main__":
    main()
