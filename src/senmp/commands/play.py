"""``senmp play``: a run's network or an exported policy file, played on its task without
evolving (``senmp.run.play``), its video drawn by ``senmp.viz.play`` (docs/policy.md)."""

from __future__ import annotations

import argparse
import math

from senmp.arguments import generation_choice, network_choice, positive, positive_float
from senmp.run.controller import BEST, CHAMPION

NO_MEAN = ("seed", "a", "b", "target", "output", "theta1_rad")
"""Columns whose mean over the episodes says nothing."""


def _seed(text: str) -> int:
    if text.isascii() and text.isdigit() and len(text) <= 18:
        return int(text)
    raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a seed (an integer >= 0)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "play", help="play a run's network or a policy file on its task (no evolution)",
        description="Run one controller — a run directory's network (default: the champion "
                    "of its best generation) or an exported policy file — on its task "
                    "without evolving: per-episode and mean return, balanced steps or "
                    "distance; for the double pole also the 100,000-step (33-minute) test "
                    "and the 625 generalisation starts; a video with --video.")
    p.add_argument("source", metavar="RUN|FILE",
                   help="a run directory, or a policy file (.json, .npz, .onnx)")
    p.add_argument("--episodes", type=positive, metavar="K",
                   help="episodes to play (default: the run's own episodes of this network; "
                        "5 with --seed)")
    p.add_argument("--seed", type=_seed, metavar="S",
                   help="seed of the episodes' starts (Gymnasium env seeds S, S+1, …; the "
                        "double pole's start angles) instead of the run's own")
    p.add_argument("--video", metavar="OUT.mp4|OUT.gif",
                   help="write the first episode as a video (its first 20 s for the double "
                        "pole and navigation)")
    p.add_argument("--world", metavar="W",
                   help="navigation: drive in this world (a shipped name or a .world/.yaml "
                        "file) instead of the run's")
    p.add_argument("--duration", type=positive_float, metavar="S",
                   help="navigation: seconds of simulated time per drive (default: the run's "
                        "turn)")
    p.add_argument("--sim-to-real", dest="sim_to_real", metavar="FILE",
                   help="navigation: drive in the world and with the sim-to-real model of this "
                        "file's <robotserver> (e.g. examples/navigation/real-world.xml)")
    p.add_argument("--generation", type=generation_choice, default=BEST, metavar="G|best",
                   help="of a run directory: the generation (default: best)")
    p.add_argument("--network", type=network_choice, default=CHAMPION, metavar="I|champion",
                   help="of a run directory: the network, 0-based (default: champion)")
    p.set_defaults(func=cmd_play)


def _number(value: float) -> str:
    if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.6g}"


def cmd_play(args: argparse.Namespace) -> int:
    from senmp.run.play import play

    if args.video is not None:
        from senmp.viz.play import check_video_path

        check_video_path(args.video)  # before playing: a bad suffix or missing extra is quick
    played = play(args.source, episodes=args.episodes, seed=args.seed, world=args.world,
                  generation=args.generation, network=args.network, duration=args.duration,
                  video=args.video is not None, sim_to_real=args.sim_to_real)
    print(played.source)
    print(f"episodes: {played.episodes_from}")
    print("  ".join(["episode", *played.columns]))
    for k, row in enumerate(played.rows, 1):
        print("  ".join([str(k), *(_number(row[c]) for c in played.columns)]))
    print(f"mean {played.headline}: {played.mean(played.headline):.6g}"
          + "".join(f", mean {c}: {played.mean(c):.6g}" for c in played.columns
                    if c not in (played.headline, *NO_MEAN)))
    if played.recorded is not None and math.isfinite(played.recorded):
        what = "mean return" if played.system == "gymnasiumsystem" else "fitness"
        print(f"recorded by the run: {what} {played.recorded:.6g}")
    t = played.tests
    if t:
        verdict = "passed" if t["long_test_passed"] else "failed"
        print(f"30-minute test: {verdict}, balanced {t['long_test_steps']} of "
              f"{t['long_test_of']} steps of 0.02 s from theta1 = {t['long_test_theta1']:.6g} "
              f"rad")
        verdict = "passed" if t["generalisation_passed"] else "failed"
        print(f"generalisation: {t['generalisation']} of {t['generalisation_of']} starts "
              f"balanced for 1,000 steps ({verdict}: {t['generalisation_pass']} needed)")
    if args.video is not None:
        from senmp.viz.play import write_video

        assert played.video is not None  # every system that play() plays with a video draws
        frames = write_video(played.video, args.video)
        print(f"video: {args.video} ({frames} frames)")
    return 0
