"""The ``fastfeat`` command: detect, lines, render, info, demo.

Exit codes: 0 success, 2 bad arguments or input, 1 anything else, 130 interrupted.
Errors are one line on stderr; ``--debug`` shows the traceback.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time

import numpy as np

from fastfeat import __version__

EXIT_OK, EXIT_ERROR, EXIT_INPUT, EXIT_INTERRUPT = 0, 1, 2, 130


def _add_param_flags(parser):
    from fastfeat.params import Parameters

    g = parser.add_argument_group("detector parameters (see README's table)")
    for f in dataclasses.fields(Parameters):
        flag = "--" + f.name.replace("_", "-")
        kw = {"dest": f.name, "default": None, "help": f"{f.metadata['help']} (default {f.default!r})"}
        if f.type in ("bool", bool):
            kw["type"] = lambda s: s.lower() in ("1", "true", "yes", "on")
            kw["metavar"] = "BOOL"
        elif f.metadata.get("choices"):
            kw["choices"] = f.metadata["choices"]
        else:
            kw["type"] = int if isinstance(f.default, int) and not isinstance(f.default, bool) else float
        g.add_argument(flag, **kw)


def _filter_summary(params, res):
    """The bilateral filter's range sigma (mean spacings) and blend as they ran (defaults resolved)."""
    from fastfeat.filtering import run_filter_settings

    sigma, alpha = run_filter_settings(params, res)
    return {"filter_sigma_range": sigma, "filter_alpha": alpha}


def _params_from(args):
    from fastfeat.params import Parameters

    kw = {f.name: getattr(args, f.name) for f in dataclasses.fields(Parameters)
          if getattr(args, f.name, None) is not None}
    return Parameters(**kw)


class _Progress:
    """tqdm bars per stage on stderr; silent when stderr is not a terminal, with --quiet,
    or without tqdm installed."""

    def __init__(self, enabled):
        self.bars = {}
        self.tqdm = None
        if enabled and sys.stderr.isatty():
            try:
                from tqdm import tqdm

                self.tqdm = tqdm
            except ImportError:
                pass

    def __call__(self, stage, done, total):
        if self.tqdm is None:
            return
        bar = self.bars.get(stage)
        if bar is None:
            bar = self.bars[stage] = self.tqdm(total=total, desc=stage, unit="pt" if stage == "grow" else "pass",
                                               unit_scale=True, leave=False, file=sys.stderr)
        bar.update(done - bar.n)

    def close(self):
        for bar in self.bars.values():
            bar.close()


def _refuse_existing_output(args):
    """Stop before any work when the output exists and --overwrite is not given."""
    if os.path.exists(args.output) and not args.overwrite:
        raise _Usage(f"{args.output}: exists; pass --overwrite to replace it")


def _detect(args) -> int:
    import fastfeat
    from fastfeat.io import check_storable, read_points, write_points
    from fastfeat.io.metadata import result_metadata

    params = _params_from(args)
    merge = _optional_distance("--merge-duplicates", args.merge_duplicates, zero_ok=True)
    thin = _optional_distance("--thin", args.thin, zero_ok=False)
    if merge is not False and thin is not False:
        raise _Usage("--merge-duplicates and --thin: give one (thinning keeps one point of near-duplicates too)")
    _refuse_existing_output(args)
    if _use_tiles(args):
        for flag, given in (("--merge-duplicates", merge), ("--thin", thin)):
            if given is not False:
                raise _Usage(f"{flag} runs in memory only; this file would be tiled (raise --memory-limit "
                             "or reduce the points beforehand with fastfeat.merge_duplicates / fastfeat.thin)")
        return _detect_tiled(args, params)
    t0 = time.perf_counter()
    cloud = read_points(args.input)
    check_storable(args.output, cloud)  # before the work, not after it
    t1 = time.perf_counter()
    keep = inverse = None
    if merge is not False:
        keep, inverse = fastfeat.merge_duplicates(cloud.xyz, merge)
    elif thin is not False:
        keep, inverse = _thinned(cloud.xyz, thin)
    progress = _Progress(not args.quiet)
    try:
        res = fastfeat.detect(cloud.xyz if keep is None else cloud.xyz[keep], params=params, threads=args.threads,
                              nonfinite=args.nonfinite, progress=progress)
    finally:
        progress.close()
    t2 = time.perf_counter()
    fields = res.fields() if inverse is None else {k: v[inverse] for k, v in res.fields().items()}
    write_points(args.output, cloud, fields, overwrite=args.overwrite, metadata=result_metadata(res))
    t3 = time.perf_counter()
    n_features = int(np.count_nonzero(fields["is_feature"]))  # of every point, merged ones included
    summary = {
        "input": args.input, "output": args.output, "points": len(cloud),
        **({("merged_points" if merge is not False else "thinned_points"): len(cloud) - keep.size}
           if keep is not None else {}),
        "features": n_features, "feature_fraction": round(n_features / max(len(cloud), 1), 4),
        "scatter": int(np.count_nonzero(fields["feature_type"] == 2)),
        "mean_spacing": res.spacing, "max_distance": res.max_distance, "threshold": res.threshold,
        "noise_sigma": res.noise_sigma, "denoise_neighbors": res.denoise_neighbors,
        "distance_estimate": res.distance_estimate, "local_noise": res.local_noise,
        **_filter_summary(params, res),
        "seconds": {"read": round(t1 - t0, 3), **{k: round(w, 3) for k, (w, _) in res.timings.items()},
                    "write": round(t3 - t2, 3)},
        "params": params.to_dict(),
    }
    _report(args, summary, "")
    return EXIT_OK


def _optional_distance(flag, value, zero_ok):
    """An optional-distance flag (``--merge-duplicates`` tolerance, ``--thin`` radius): False when
    not given, None for 'auto' (the flag alone), else the distance (>= 0 where ``zero_ok``, else > 0)."""
    if value is None:
        return False
    if value == "auto":
        return None
    try:
        dist = float(value)
    except ValueError:
        dist = math.nan
    if not (math.isfinite(dist) and (dist >= 0 if zero_ok else dist > 0)):
        raise _Usage(f"{flag}: expected a distance {'>=' if zero_ok else '>'} 0 in input units, got {value!r}")
    return dist


def _thinned(xyz, radius):
    """(keep, inverse) for --thin: fastfeat.thin of the finite points (non-finite ones kept, for
    --nonfinite to handle), and for every point the position in ``keep`` of its nearest kept point."""
    import fastfeat
    from pykdtree.kdtree import KDTree

    finite = np.isfinite(xyz).all(axis=1)
    fin = np.flatnonzero(finite)
    kept = fin[fastfeat.thin(xyz[fin], radius)]
    keep = np.sort(np.concatenate([kept, np.flatnonzero(~finite)]))
    inverse = np.arange(len(xyz))
    if fin.size:
        nearest = KDTree(np.ascontiguousarray(xyz[kept], dtype=np.float64)).query(
            np.ascontiguousarray(xyz[fin], dtype=np.float64), k=1)[1]
        inverse[fin] = kept[nearest.astype(np.int64)]
    return keep, np.searchsorted(keep, inverse)


def _report(args, summary, how):
    """Write the JSON summary (atomically) if asked, and one line on stderr unless quiet."""
    if args.summary:
        from fastfeat.io.base import atomic_output

        with atomic_output(args.summary) as tmp, open(tmp, "w") as fh:
            json.dump(summary, fh, indent=2)
    if not args.quiet:
        print(f"{summary['points']:,} points, {summary['features']:,} features "
              f"({100 * summary['feature_fraction']:.1f}%, {summary['scatter']:,} scatter){how} -> {args.output}; "
              + ", ".join(f"{k} {v:.2f}s" for k, v in summary["seconds"].items()), file=sys.stderr)


def _use_tiles(args) -> bool:
    """Tiles when asked (--tile-points) or when the file would not fit the budget in memory."""
    from fastfeat import tiles
    from fastfeat.sources import STREAMED, open_source

    if args.tile_points is not None:
        return True
    if os.path.splitext(args.input)[1].lower() not in STREAMED:
        return False
    limit = tiles.parse_memory(args.memory_limit) if args.memory_limit else tiles.default_memory_limit()
    return tiles.in_memory_bytes(open_source(args.input).count) > limit


def _detect_tiled(args, params) -> int:
    from fastfeat.tiles import detect_tiled

    progress = _Progress(not args.quiet)
    try:
        run = detect_tiled(args.input, output=args.output, memory_limit=args.memory_limit,
                           tile_points=args.tile_points, scratch=args.scratch, params=params, threads=args.threads,
                           nonfinite=args.nonfinite, overwrite=args.overwrite, progress=progress)
    finally:
        progress.close()
    summary = {
        "input": args.input, "output": args.output, "points": run.points, "features": run.features,
        "feature_fraction": round(run.features / max(run.points, 1), 4), "scatter": run.scatter,
        "mean_spacing": run.spacing, "max_distance": run.max_distance, "threshold": run.threshold,
        "noise_sigma": run.noise_sigma, "denoise_neighbors": run.denoise_neighbors,
        "distance_estimate": run.distance_estimate, "local_noise": run.local_noise,
        **_filter_summary(params, run),
        "tiles": run.tiles, "tile_points": run.tile_points, "halo": run.halo,
        "loaded_per_point": round(run.loaded / max(run.points, 1), 4), "rounds": run.rounds,
        "seconds": {k: round(v, 3) for k, v in run.seconds.items()}, "params": params.to_dict(),
    }
    _report(args, summary, f" in {run.tiles} tiles")
    return EXIT_OK


def _render(args) -> int:
    import fastfeat
    from fastfeat.detect_output import read_streamed, streamable_source
    from fastfeat.io import read_points
    from fastfeat.io.metadata import read_metadata
    from fastfeat.render import DRAWN_POINTS, render

    _refuse_existing_output(args)
    out, spacing = None, None
    src = None if args.detect else streamable_source(args.input)
    if src is not None:
        spacing = (read_metadata(args.input) or {}).get("spacing")
        if spacing or not args.lines:  # lines need the spacing: measured over every point where not stored
            out = read_streamed(src, sample=DRAWN_POINTS)
    if out is not None:
        xyz, values, mask, scatter, features = out.xyz, out.filtered, out.is_feature, out.scatter, out.features
        how = "fields of a detect output, streamed"
    else:
        cloud = read_points(args.input)
        xyz = cloud.xyz
        ok = np.isfinite(xyz).all(axis=1)
        if "feature_distance_filtered" in cloud.fields and "is_feature" in cloud.fields and not args.detect:
            values = cloud.fields["feature_distance_filtered"]
            mask = np.asarray(cloud.fields["is_feature"]).astype(bool)
            scatter = np.asarray(cloud.fields["feature_type"]) == 2 if "feature_type" in cloud.fields else None
            how = "fields of a detect output"
            if args.lines:
                spacing = spacing or _robust_spacing(xyz[ok], args.threads)
        else:
            res = fastfeat.detect(xyz, params=_params_from(args), threads=args.threads, nonfinite="drop")
            values, mask, scatter, spacing = res.filtered, res.is_feature, res.feature_type == 2, res.spacing
            how = "detected now"
        features = xyz[mask & ok & (scatter is None or ~np.asarray(scatter, bool))]
    lines = None
    if args.lines:
        from fastfeat.lines import feature_lines

        lines = feature_lines(features, np.ones(features.shape[0], bool), spacing, threads=args.threads)
    render(xyz, values, args.output, is_feature=mask, scatter=scatter, width=args.width, height=args.height,
           views=args.views.split(","), title=args.title or os.path.basename(args.input), lines=lines, up=args.up)
    if not args.quiet:
        print(f"{args.output}: {args.width}x{args.height} PNG ({how}, {features.shape[0]:,} features)",
              file=sys.stderr)
    return EXIT_OK


def _robust_spacing(xyz, threads):
    """The spacing a detect output's lengths were in, where the file does not store it (NPY,
    text, or written by another tool): measured again over every point."""
    from fastfeat.spacing import robust_spacing

    spacing = robust_spacing(xyz, threads=threads)
    if not spacing > 0:
        raise _Usage("all points coincide: no spacing to measure lengths in; pass --spacing")
    return spacing


def _lines(args) -> int:
    import fastfeat
    from fastfeat.detect_output import read_streamed, streamable_source
    from fastfeat.io import read_points
    from fastfeat.io.metadata import read_metadata
    from fastfeat.lines import feature_lines, write_lines

    _refuse_existing_output(args)
    points = None
    src = None if args.detect else streamable_source(args.input)
    if src is not None:
        spacing = args.spacing or (read_metadata(args.input) or {}).get("spacing")
        if spacing:  # the detection's own: no need for every point
            points = read_streamed(src).features
            mask = np.ones(points.shape[0], bool)
            how = "features of a detect output, streamed"
    if points is None:
        cloud = read_points(args.input)
        points = cloud.xyz
        if "is_feature" in cloud.fields and not args.detect:
            mask = np.asarray(cloud.fields["is_feature"]).astype(bool)
            if "feature_type" in cloud.fields:
                mask &= np.asarray(cloud.fields["feature_type"]) != 2
            spacing = args.spacing or _robust_spacing(points[np.isfinite(points).all(axis=1)], args.threads)
            how = "features of a detect output"
        else:
            res = fastfeat.detect(cloud.xyz, params=_params_from(args), threads=args.threads, nonfinite="drop")
            mask, spacing, how = res.is_feature, args.spacing or res.spacing, "detected now"
    ok = np.isfinite(points).all(axis=1)  # rows detect dropped (NaN coordinates) are no feature
    lines = feature_lines(points[ok], mask[ok], spacing, radius=args.radius, step=args.step, link=args.link,
                          min_length=args.min_length, threads=args.threads)
    write_lines(args.output, lines, overwrite=args.overwrite)
    if not args.quiet:
        print(f"{args.output}: {len(lines.polylines):,} polylines, {lines.vertices.shape[0]:,} vertices, "
              f"length {lines.length:.6g} ({how}, {int(mask.sum()):,} feature points, spacing {spacing:.6g})",
              file=sys.stderr)
    return EXIT_OK


def _info(args) -> int:
    """Count, bounds and fields of a point file; LAS/LAZ/PLY/NPY streamed a chunk at a time, so a
    file larger than memory is read without holding it (the spacing from whole grid cells of about
    200,000 points: :func:`fastfeat.spacing_estimate.mean_spacing_streamed`)."""
    from fastfeat.detect_output import CHUNK
    from fastfeat.io import read_points
    from fastfeat.io.metadata import read_metadata
    from fastfeat.sources import STREAMED, open_source
    from fastfeat.spacing_estimate import mean_spacing_streamed

    if os.path.splitext(args.input)[1].lower() in STREAMED:
        src = open_source(args.input)
        n = src.count

        def raw():  # read afresh on every pass
            return (xyz for _, xyz in src.chunks(CHUNK))
        first = next(src.chunks_with(1, src.field_names), (0, None, {}))[2]
        fields = {k: str(np.asarray(v).dtype) for k, v in first.items()}
    else:
        cloud = read_points(args.input)
        n = len(cloud)

        def raw():
            return iter([cloud.xyz])
        fields = {k: str(np.asarray(v).dtype) for k, v in cloud.fields.items()}
    passes, box = [], []  # box: (min, max) of every chunk, taken on the first pass

    def finite_chunks():
        passes.append(len(passes))
        for xyz in raw():
            xyz = xyz[np.isfinite(xyz).all(axis=1)]
            if len(passes) == 1 and xyz.shape[0]:
                box.append((xyz.min(axis=0), xyz.max(axis=0)))
            yield xyz

    spacing = mean_spacing_streamed(finite_chunks, n)
    lo = np.min([b[0] for b in box], axis=0) if box else None
    hi = np.max([b[1] for b in box], axis=0) if box else None
    info = {"file": args.input, "points": n,
            "bounds_min": None if lo is None else lo.tolist(), "bounds_max": None if hi is None else hi.tolist(),
            "fields": fields}
    meta = read_metadata(args.input)
    if meta is not None:
        info["detection"] = meta
    if spacing is not None:
        info["mean_spacing_estimate"] = spacing
    print(json.dumps(info, indent=2))
    return EXIT_OK


def _demo(args) -> int:
    import fastfeat
    from fastfeat import datasets

    v, f = datasets.generated_mesh(args.shape, seed=args.seed)
    t0 = time.perf_counter()
    sample = datasets.sample_mesh(v, f, args.points, seed=0)
    t1 = time.perf_counter()
    res = fastfeat.detect(sample.points, threads=args.threads)
    t2 = time.perf_counter()
    truth = sample.edge_distance <= 2 * sample.spacing
    tp = int(np.count_nonzero(res.is_feature & truth))
    f1 = 2 * tp / max(res.n_features + int(truth.sum()), 1)
    summary = {
        "shape": args.shape, "seed": args.seed, "points": int(len(sample.points)), "features": res.n_features,
        "f1_vs_2_spacings": round(f1, 4), "mean_spacing": res.spacing,
        "distance_estimate": res.distance_estimate, "threshold_spacings": round(res.threshold / res.spacing, 4),
        "sample_seconds": round(t1 - t0, 3), "detect_seconds": round(t2 - t1, 3),
        "stages": {k: round(w, 3) for k, (w, _) in res.timings.items()},
    }
    if args.output:
        from fastfeat.io import PointFile, write_points
        from fastfeat.io.metadata import result_metadata

        os.makedirs(args.output, exist_ok=True)
        out = os.path.join(args.output, f"{args.shape}_features.ply")
        write_points(out, PointFile.from_xyz(sample.points), res.fields(), overwrite=True,
                     metadata=result_metadata(res))
        summary["result_file"] = out
        try:
            from fastfeat.render import render

            png = os.path.join(args.output, f"{args.shape}_features.png")
            render(sample.points, res.filtered, png, is_feature=res.is_feature, title=f"fastfeat demo: {args.shape}")
            summary["picture"] = png
        except ImportError:
            summary["picture"] = "not drawn: pip install 'fastfeat[render]' for matplotlib"
    print(json.dumps(summary, indent=2))
    return EXIT_OK


class _Usage(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser (detector flags are derived from :class:`fastfeat.Parameters`)."""
    p = _Parser(prog="fastfeat", description="Sharp features on 3-D point clouds.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--version", action="version", version=f"fastfeat {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    d = sub.add_parser("detect", help="add feature fields to a point file")
    d.add_argument("input", help="LAS/LAZ, PLY, XYZ/TXT/CSV or NPY/NPZ file")
    d.add_argument("-o", "--output", required=True, help="output file (format by extension)")
    d.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    d.add_argument("--threads", type=int, default=None)
    d.add_argument("--summary", help="write a JSON summary here")
    d.add_argument("--quiet", action="store_true", help="no progress bars, nothing printed on success")
    d.add_argument("--nonfinite", choices=["raise", "drop"], default="raise",
                   help="points with NaN/inf coordinates: an error (default) or dropped, with NaN/-1/0 outputs")
    d.add_argument("--memory-limit", default=None, metavar="SIZE",
                   help="working-memory budget, e.g. 2GB (default: half the available memory); LAS/LAZ/PLY/NPY "
                        "files that would not fit are processed in tiles, with exactly the same result")
    d.add_argument("--tile-points", type=int, default=None, metavar="N",
                   help="process in tiles of at most N core points (overrides --memory-limit)")
    d.add_argument("--scratch", default=None, metavar="DIR",
                   help="folder for temporary tile files (default: the system's temporary folder)")
    d.add_argument("--merge-duplicates", nargs="?", const="auto", default=None, metavar="DISTANCE",
                   help="detect on one point of each group of points at most DISTANCE apart (input units; "
                        "default 0.02 x the median 24th-neighbour distance) and give every point its group's "
                        "result: for near-duplicates (in memory only)")
    d.add_argument("--thin", nargs="?", const="auto", default=None, metavar="RADIUS",
                   help="detect on an even subsample, no two points closer than RADIUS (input units; default "
                        "0.8 x the gap between scan lines, fastfeat.scan_line_gap), and give every point its "
                        "nearest kept point's result: for scan lines far apart (in memory only)")
    _add_param_flags(d)
    d.set_defaults(func=_detect)
    ln = sub.add_parser("lines", help="feature lines (polylines along the creases) as OBJ or PLY")
    ln.add_argument("input", help="a detect output (uses its is_feature field; a LAS/LAZ/PLY one with the "
                                  "detection's stored spacing is streamed, only its feature points held) or any "
                                  "point file (detects first)")
    ln.add_argument("-o", "--output", required=True, help=".obj (v/l records) or .ply (vertex and edge elements)")
    ln.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    ln.add_argument("--detect", action="store_true", help="detect again even if the file has feature fields")
    ln.add_argument("--spacing", type=float, default=None,
                    help="mean spacing the lengths below are in (default: the detection's, stored in a LAS/LAZ/PLY "
                         "detect output, else the cloud's mean nearest-neighbour distance)")
    ln.add_argument("--radius", type=float, default=2.5, help="line-fit radius, in spacings (default 2.5)")
    ln.add_argument("--step", type=float, default=1.0, help="vertex spacing along the lines, in spacings (default 1)")
    ln.add_argument("--link", type=float, default=3.0,
                    help="nodes at most this many steps apart may be joined (x the feature points' unevenness; "
                         "default 3)")
    ln.add_argument("--min-length", type=float, default=8.0,
                    help="shorter side branches and pieces are dropped, in spacings (default 8)")
    ln.add_argument("--threads", type=int, default=None)
    ln.add_argument("--quiet", action="store_true")
    _add_param_flags(ln)
    ln.set_defaults(func=_lines)
    r = sub.add_parser("render", help="PNG of the distance function and the features")
    r.add_argument("input", help="a detect output (uses its fields) or any point file (detects first)")
    r.add_argument("-o", "--output", required=True, help="PNG file")
    r.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    r.add_argument("--width", type=int, default=1600)
    r.add_argument("--height", type=int, default=900)
    r.add_argument("--views", default="front,side,top,iso", help="comma-separated: front, side, top, iso")
    r.add_argument("--up", default="z", choices=["z", "y", "x"],
                   help="the axis that points up (default z; y for most meshes from graphics)")
    r.add_argument("--title")
    r.add_argument("--detect", action="store_true", help="detect again even if the file has feature fields")
    r.add_argument("--lines", action="store_true", help="draw the feature lines over the features")
    r.add_argument("--threads", type=int, default=None)
    r.add_argument("--quiet", action="store_true")
    _add_param_flags(r)
    r.set_defaults(func=_render)
    i = sub.add_parser("info", help="point count, bounds, fields, mean spacing")
    i.add_argument("input")
    i.set_defaults(func=_info)
    m = sub.add_parser("demo", help="sample a generated CAD model, detect its edges, print a summary")
    m.add_argument("--shape", default="box_cylinder", choices=["box_cylinder", "cube", "convex", "lathe", "prism"],
                   help="a generated model (fastfeat.datasets.generated_mesh); convex, lathe and prism are random families")
    m.add_argument("--seed", type=int, default=0, help="member of a random family (default 0)")
    m.add_argument("--points", type=int, default=100_000)
    m.add_argument("--threads", type=int, default=None)
    m.add_argument("-o", "--output", help="folder for the result file and its picture")
    m.set_defaults(func=_demo)
    return p


def main(argv=None) -> int:
    """Run the command line; returns the exit code."""
    from fastfeat.io import InputError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("fastfeat: interrupted; no output written", file=sys.stderr)
        return EXIT_INTERRUPT
    except (InputError, _Usage, ValueError, TypeError) as exc:
        if args.debug:
            raise
        print(f"fastfeat: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:  # noqa: BLE001 - the CLI's promise: one line, exit 1
        if args.debug:
            raise
        print(f"fastfeat: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
