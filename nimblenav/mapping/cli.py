"""``generate_map``: an overhead picture to map_server files, from the shell.

    rosrun nimblenav generate_map --image overhead.png --method controlled --scale auto --out maps/arena

writes ``maps/arena.pgm`` and ``maps/arena.yaml`` (map_saver's format) and prints one summary
line on stdout; progress goes to stderr. ``--scale`` takes ``auto`` (find the TurtleBot in the
picture), ``roi:X,Y,W,H`` (the robot's rectangle in pixels, the paper's way), ``gsd:ALT_M,FOCAL_PX``
or ``gsd:ALT_M,FOCAL_MM,SENSOR_WIDTH_MM`` (from the UAV's altitude) or ``mpp:METRES_PER_PIXEL``.
The controlled pipeline's choices take their ``ControlledParams`` names: ``--map-rule paper``
with ``--sigma-rule paper`` is the paper's literal map (default ``refined`` / ``opencv``), and the
YAML records them under ``nimblenav:``.
Exit status: 0 on success, 1 when the map could not be made (the message says why), 2 on bad
arguments.
"""
from __future__ import annotations

import argparse
import logging
import math
import sys
from typing import Any, Dict, List, Optional, Tuple

from nimblenav.mapping.generator import (
    CONTROLLED_OPTIONS,
    DEFAULT_WORK_PX_PER_CELL,
    METHODS,
    GeneratorConfig,
    controlled_params,
    generate_map,
    load_image,
)
from nimblenav.mapping.scale import (
    DEFAULT_FREE_FRACTION,
    DEFAULT_RESOLUTION_M,
    FIT_MODES,
    SCALE_SYNTAX,
    TURTLEBOT3_BURGER_SIZE_M,
    OriginSpec,
)
from nimblenav.segmentation.controlled import MAP_RULES, ROI_MODES, SIGMA_RULES, ControlledParams

LOG = logging.getLogger(__name__)


def _canvas(text: str) -> Tuple[int, int]:
    """``384`` or ``WxH`` -> (height, width)."""
    parts = text.lower().split("x")
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"canvas must be N or WxH cells, got {text!r}") from None
    if len(values) == 1:
        values = values * 2
    if len(values) != 2 or min(values) <= 0:
        raise argparse.ArgumentTypeError(f"canvas must be N or WxH cells > 0, got {text!r}")
    return (values[1], values[0])


def _origin(text: str) -> OriginSpec:
    """``centre``, ``lower-left`` or ``X,Y`` (metres, the lower-left corner of the map)."""
    if text.strip().lower() in ("centre", "center", "lower-left", "lower_left"):
        return text.strip().lower()
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"origin must be centre, lower-left or X,Y, got {text!r}") from None
    return (x, y)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and ``--help``)."""
    parser = argparse.ArgumentParser(
        prog="generate_map",
        description="Turn an overhead UAV picture into map_server files (PGM + YAML) at "
                    "TurtleBot scale: segment free space, scale to metres, centre in the map canvas.")
    parser.add_argument("--image", required=True, help="overhead picture (PNG, JPEG, ...)")
    parser.add_argument("--method", choices=METHODS, default="controlled",
                        help="segmentation: controlled (OpenCV pipeline), unet (shipped weights unless "
                             "--checkpoint), or mask (the picture is already a binary map, white = free); "
                             "default %(default)s")
    parser.add_argument("--checkpoint", help="U-Net weights (--method unet; default: the ones NimbleNav ships)")
    parser.add_argument("--fast", action="store_true", help="the controlled pipeline's fast path")
    parser.add_argument("--scale", default="auto", help=f"{SCALE_SYNTAX}; default %(default)s")
    parser.add_argument("--robot-size", type=float, default=TURTLEBOT3_BURGER_SIZE_M, metavar="M",
                        help="robot's longest side for roi/auto scales, m (default %(default)s)")
    parser.add_argument("--resolution", type=float, default=DEFAULT_RESOLUTION_M, metavar="M",
                        help="map resolution, m/cell (default %(default)s)")
    parser.add_argument("--canvas", type=_canvas, default=(384, 384), metavar="N|WxH",
                        help="map size in cells (default 384)")
    parser.add_argument("--fit", choices=FIT_MODES, default="error",
                        help="when the scaled picture exceeds the canvas: error, crop its middle, "
                             "or grow the canvas (default %(default)s)")
    parser.add_argument("--yaw", type=float, default=0.0, metavar="DEG",
                        help="rotate the picture by this angle, degrees counter-clockwise (the map "
                             "frame angle of the picture's rightward axis); default 0")
    parser.add_argument("--origin", type=_origin, default="centre", metavar="centre|lower-left|X,Y",
                        help="map (0,0) at the canvas centre (default), at its lower-left corner, "
                             "or the lower-left corner's map coordinates X,Y in metres")
    parser.add_argument("--free-fraction", type=float, default=DEFAULT_FREE_FRACTION, metavar="F",
                        help="share of a cell that must be free for it to be free (default %(default)s)")
    parser.add_argument("--work-px-per-cell", type=float, default=DEFAULT_WORK_PX_PER_CELL, metavar="N",
                        help="segment frames finer than N pixels per map cell at a reduced resolution "
                             "(integer box mean) so the work follows the map; 0 = full resolution "
                             "(default %(default)s)")
    _add_controlled_options(parser)
    parser.add_argument("--keep-robot", action="store_true",
                        help="leave the robot's own rectangle as segmented (default: mark it free)")
    parser.add_argument("--format", choices=("pgm", "png"), default="pgm", help="map image format")
    parser.add_argument("--debug", metavar="DIR", help="also write <name>_mask/_overlay/_map.png to DIR")
    parser.add_argument("--out", required=True, metavar="STEM",
                        help="output path without extension: writes STEM.pgm and STEM.yaml")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors on stderr")
    return parser


def _add_controlled_options(parser: argparse.ArgumentParser) -> None:
    """``--map-rule`` ...: the ControlledParams of :data:`CONTROLLED_OPTIONS`, under their own names."""
    d = ControlledParams()
    # Defaults are None ("the pipeline's default"), so that only what the user gave is passed on:
    # GeneratorConfig refuses non-default controlled options for the other methods.
    group = parser.add_argument_group(
        "controlled segmentation (--method controlled; the paper's §III-A pipeline)",
        "Kernel sizes, --sigma and --fill-holes-px are in working pixels (see --work-px-per-cell).")
    group.add_argument("--map-rule", choices=MAP_RULES,
                       help=f"refined (shadow-invariant, thin walls) or paper (free = ROI and below Otsu, "
                            f"the paper's literal map); default {d.map_rule}")
    group.add_argument("--sigma-rule", choices=SIGMA_RULES,
                       help=f"the blurs' sigma: opencv (8.6 for 55, what the paper's code ran) or paper "
                            f"(the printed formula, 7.8); default {d.sigma_rule}")
    group.add_argument("--sigma", type=float, metavar="PX", help="explicit sigma for both blurs (overrides the rule)")
    group.add_argument("--roi-mode", choices=ROI_MODES,
                       help=f"region of interest: the largest contour, the one containing --roi-point, or "
                            f"none (the whole frame); default {d.roi_mode}")
    group.add_argument("--roi-point", type=int, nargs=2, metavar=("X", "Y"),
                       help="a pixel of the input picture inside the arena (implies --roi-mode point)")
    group.add_argument("--relative-threshold", type=float, metavar="T",
                       help=f"refined rule: obstacle where darker than (1 - T) x its background; "
                            f"default {d.relative_threshold}")
    group.add_argument("--fill-holes-px", type=int, metavar="N",
                       help="refined rule: enclosed free regions up to N px become obstacles "
                            "(default blur kernel squared; 0 = off)")
    group.add_argument("--no-roi-hull", dest="roi_hull", action="store_const", const=False,
                       help="refined rule: do not clip the ROI to its convex hull (a non-convex arena)")
    for name, default in (("dilate_ksize", d.dilate_ksize), ("blur_ksize", d.blur_ksize),
                          ("second_blur_ksize", d.second_blur_ksize)):
        group.add_argument("--" + name.replace("_", "-"), type=int, metavar="K",
                           help=f"{name.split('_ksize')[0].replace('_', ' ')} kernel side, px; default {default}")


def controlled_from_args(args: argparse.Namespace) -> Dict[str, Any]:
    """``{name: value}`` of the controlled options given on the command line (None = not given)."""
    return {name: getattr(args, name) for name in CONTROLLED_OPTIONS if getattr(args, name, None) is not None}


def config_from_args(args: argparse.Namespace) -> GeneratorConfig:
    """The :class:`GeneratorConfig` the parsed arguments describe (raises ValueError if bad)."""
    if not math.isfinite(args.yaw):
        raise ValueError(f"--yaw must be finite, got {args.yaw}")
    return GeneratorConfig(
        method=args.method, checkpoint=args.checkpoint, scale=args.scale, robot_size_m=args.robot_size,
        resolution=args.resolution, canvas_cells=args.canvas, fit=args.fit, yaw=math.radians(args.yaw),
        origin=args.origin, free_fraction=args.free_fraction, clear_robot=not args.keep_robot,
        fast=args.fast, image_format=args.format, work_px_per_cell=args.work_px_per_cell,
        controlled=controlled_params(controlled_from_args(args)))


def main(argv: Optional[List[str]] = None) -> int:
    """Run the CLI; returns the exit status (and exits with it when run as a script)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
    except ValueError as exc:
        parser.error(str(exc))  # exits with status 2
    # Progress from this module and the generator goes to stderr; the root logger is left alone.
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("generate_map: %(message)s"))
    logger = logging.getLogger("nimblenav.mapping")
    saved = (logger.level, logger.propagate)
    logger.addHandler(handler)
    logger.setLevel(logging.ERROR if args.quiet else logging.INFO)
    logger.propagate = False
    try:
        return _run(args, config)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(saved[0])
        logger.propagate = saved[1]


def _run(args: argparse.Namespace, config: GeneratorConfig) -> int:
    try:
        LOG.info("reading %s", args.image)
        image = load_image(args.image)
        result = generate_map(image, config, args.out, debug_dir=args.debug)
    except (OSError, ValueError, ImportError) as exc:
        LOG.error("error: %s", exc)
        return 1
    print(result.summary())
    LOG.info("done in %.0f ms", result.timings_ms["total"])
    return 0


def run() -> None:
    """Entry point for ``scripts/generate_map``."""
    sys.exit(main())
