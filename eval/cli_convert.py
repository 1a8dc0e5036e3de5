"""`conplan convert ...`: datasets that users bring, made into conplan recordings."""

from __future__ import annotations

import argparse
from pathlib import Path

from eval import cli_args


def _latlon(text: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LAT,LON such as 50.78,6.06, got {text!r}") from None
    return lat, lon


def _transform(text: str) -> tuple[float, float, float]:
    try:
        dx, dy, rot = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected DX,DY,ROTATION_DEG, got {text!r}") from None
    return dx, dy, rot


def _cmd_convert(args: argparse.Namespace) -> int:
    from sumo_scenarios.convert import highd, ind, ngsim, smarts
    from sumo_scenarios.outdir import RECORDING_FILES, check_output_dir

    inputs = [getattr(args, name) for name in ("recording", "map", "csv", "net", "shf") if hasattr(args, name)]
    check_output_dir(args.out, RECORDING_FILES, what="recording", inputs=inputs, force=args.force)
    common = {"split": args.split, "force": args.force}
    if args.family:
        common["family"] = args.family
    if args.dataset == "ind":
        result = ind.convert_ind(args.recording, args.map, args.out, map_origin=args.map_origin, **common)
    elif args.dataset == "highd":
        result = highd.convert_highd(args.recording, args.out, **common)
    elif args.dataset == "ngsim":
        result = ngsim.convert_ngsim(args.csv, args.net, args.out, transform=args.transform, **common)
    else:
        result = smarts.convert_smarts(args.shf, args.net, args.out, **common)
    print(result.report.format())
    print(f"written to {result.recording.root}")
    return 0


def register(sub) -> None:
    convert = sub.add_parser("convert", help="convert a dataset recording into a conplan recording")
    csub = convert.add_subparsers(dest="dataset", required=True)

    def common(p):
        p.add_argument("--out", type=cli_args.output_dir, required=True, help="the recording directory to write")
        p.add_argument("--force", action="store_true",
                       help="replace a recording conplan wrote there (never other files)")
        p.add_argument("--split", choices=("train", "val", "test"), default=None,
                       help="default: a stable split from the recording id")
        p.add_argument("--family", default=None, help="family name stored in the recording")
        p.set_defaults(func=_cmd_convert)

    p = csub.add_parser("ind", help="inD / rounD (levelX CSV) with a lanelet2 .osm, OpenDRIVE .xodr or .net.xml map")
    p.add_argument("--recording", type=Path, required=True, help="DIR/NN: the prefix of NN_tracks.csv etc.")
    p.add_argument("--map", type=Path, required=True)
    p.add_argument("--map-origin", type=_latlon, default=None, help="LAT,LON of a lanelet2 map's projection origin")
    common(p)
    p = csub.add_parser("highd", help="highD (levelX CSV); the straight highway net comes from the lane markings")
    p.add_argument("--recording", type=Path, required=True, help="DIR/NN: the prefix of NN_tracks.csv etc.")
    common(p)
    p = csub.add_parser("ngsim", help="NGSIM trajectory CSV (feet) with a SUMO net of the road")
    p.add_argument("--csv", type=Path, required=True)
    p.add_argument("--net", type=Path, required=True)
    p.add_argument("--transform", type=_transform, default=(0.0, 0.0, 0.0), help="DX,DY,ROTATION_DEG onto the net")
    common(p)
    p = csub.add_parser("smarts", help="SMARTS traffic history (.shf, SQLite) with a SUMO net of the road")
    p.add_argument("--shf", type=Path, required=True)
    p.add_argument("--net", type=Path, required=True)
    common(p)
