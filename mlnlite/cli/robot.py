"""``mlnlite robot run``: the Sorter robot (thesis 4.4) in simulation, instructed by pointing.

    mlnlite robot run [--gui] [--episodes N] [--seed S] [--out DIR]
        [--instructor optimal|noisy|oblivious|person] [--zeta Z] [--cutoff C]
        [--pointing-noise M] [--max-steps N] [--learner follow|if] [--train-episodes N]
        [--confidence egreedy|softmax|calibrated] [--ties q|models] [--fixed-start]
        [--structure templates|learned]

Each episode the robot scans a seeded arena, a person points (scripted by the
framework's instructor, or you with a key or a click in the window with
``--gui --instructor person``)
and SMDP-Q that follows the instructions acts (``--learner follow``), or thesis
Algorithm 2 (``--learner if``): the first ``--train-episodes`` episodes are
instructed, the pi- and Phi-MLN are learned from what the robot read, and then
the most confident of pi-MLN, Phi-MLN and Q-learner chooses each option (with
no more instructions unless ``--cutoff`` says so); equal confidences go to the
instruction models unless ``--ties q`` (see docs/DOMAINS.md, "Eq. 4.1 on the
robot, and the tie rule"). One line per episode goes to
stderr; the summary (per-option simulated, wall and CPU seconds, the files
written) to stdout. Headless runs write to ``--out`` the robot's camera images of
the first episode (its three scan views, then one after every option, looking
down at the thing in front) and a GIF of that episode seen from above; with
``--gui`` they are written only when ``--out`` is given, and the GIF and six
``window_NNN.png`` show what the window showed (a frame every 2 simulated
seconds). ``--cutoff`` holds for every instructor, the person included. The
robot package (and pybullet, open3d) is imported only here, so the engine
never depends on it.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mlnlite.cli.common import positive_int
from mlnlite.errors import MLNError


def register(subparsers: Any) -> None:
    """Add the ``robot`` parser with its ``run`` subcommand."""
    p = subparsers.add_parser(
        "robot",
        help="the simulated Sorter robot of thesis 4.4 (pybullet, open3d)",
        description="Run the Sorter robot in simulation: scan, point, learn, act.",
    )
    sub = p.add_subparsers(dest="robot_command", metavar="SUBCOMMAND")
    p.set_defaults(run=lambda args: _usage(p))
    r = sub.add_parser("run", help="run episodes on the robot (headless unless --gui)")
    r.add_argument("--gui", action="store_true", help="open a pybullet window")
    r.add_argument("--episodes", type=positive_int, default=3, help="episodes [3]")
    r.add_argument("--seed", type=int, default=0, help="seed of scenes, noise and learner [0]")
    r.add_argument("--out", default=None,
                   help="frames and GIF directory [robot_run; with --gui: none]")
    r.add_argument(
        "--instructor", choices=("optimal", "noisy", "oblivious", "person"), default="optimal",
        help="who decides what to point at [optimal]; 'person' = keys 1-6 or a click "
        "on a thing in the window",
    )
    r.add_argument("--zeta", type=_probability, default=1.0,
                   help="probability of an instruction per decision [1.0]")
    r.add_argument("--cutoff", type=positive_int, default=None,
                   help="no instructions from this episode on [never]")
    r.add_argument("--pointing-noise", type=_nonnegative, default=0.02,
                   help="skeleton tracker noise per joint coordinate, metres [0.02]")
    r.add_argument("--max-steps", type=positive_int, default=40,
                   help="options before an episode is truncated [40]")
    r.add_argument(
        "--learner", choices=("follow", "if"), default="follow",
        help="SMDP-Q that follows instructions, or Algorithm 2 with MLN models [follow]",
    )
    r.add_argument("--train-episodes", type=positive_int, default=1,
                   help="instructed episodes before Algorithm 2 learns its models [1]")
    r.add_argument(
        "--confidence", choices=("egreedy", "softmax", "calibrated"), default="egreedy",
        help="Algorithm 2's confidence: thesis eq. 4.1 over an epsilon-greedy Q-learner, "
        "or the Boltzmann or calibrated variants [egreedy]",
    )
    r.add_argument(
        "--ties", choices=("q", "models"), default="models",
        help="Algorithm 2: who wins equal confidences, the instruction models (pi, then "
        "Phi) or the Q-learner (then pi; the compiled Sorter learner's rule) [models]",
    )
    r.add_argument(
        "--structure", choices=("templates", "learned"), default="learned",
        help="Algorithm 2's MLN clauses: the hand-written templates, or found by structure "
        "learning from the gestures read (thesis 4.2.2); learned falls back to the templates, "
        "and says so, when no two objects share a colour in the instructions [learned]",
    )
    r.add_argument("--fixed-start", action="store_true",
                   help="every episode starts with O1..B3 coloured red, yellow, green, yellow, "
                   "green, red and the robot at O1 (only the small offsets of the things "
                   "are drawn) [colours and start drawn per episode]")
    r.set_defaults(run=_run)


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _probability(text: str) -> float:
    v = _float(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], got {v}")
    return v


def _nonnegative(text: str) -> float:
    v = _float(text)
    if v < 0.0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {v}")
    return v


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 1


def _run(args: argparse.Namespace) -> int:
    if args.max_steps < 11:
        raise MLNError(
            f"--max-steps must be at least 11 (an optimal episode); got {args.max_steps}."
        )
    try:
        from robot.loop import mean_seconds, run
    except ImportError as err:  # pybullet or open3d missing
        raise MLNError(
            f"the robot needs pybullet and open3d ({err}); install them with "
            "pip install -e '.[robot]' (on Debian also apt-get install libusb-1.0-0 libgl1)"
        ) from None

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    res = run(
        episodes=args.episodes, seed=args.seed, gui=args.gui,
        out_dir=args.out if args.gui or args.out else "robot_run",
        instructor=args.instructor, zeta=args.zeta,
        cutoff=args.cutoff, pointing_noise=args.pointing_noise, max_steps=args.max_steps,
        log=log, learner=args.learner, train_episodes=args.train_episodes,
        confidence=args.confidence, ties=args.ties, random_start=not args.fixed_start,
        structure=args.structure,
    )
    stats = res["episodes"]
    solved = sum(s.solved for s in stats)
    print(f"episodes: {len(stats)}, solved: {solved}")
    print(f"{'option':10s} {'count':>5s} {'sim s':>7s} {'wall s':>7s} {'cpu s':>7s}")
    for name, (sim_s, wall_s, cpu_s, n) in mean_seconds(stats).items():
        print(f"{name:10s} {n:5d} {sim_s:7.2f} {wall_s:7.2f} {cpu_s:7.2f}")
    for s in stats:
        print(f"episode {s.episode}: {s.options} options, return {s.return_:g}, "
              f"{s.sim_seconds:.1f} sim s, {s.wall_seconds:.1f} wall s")
    if res["model_sources"] is not None:
        from mlnlite.instruct.sorter._kernels import SOURCES

        for k, counts in enumerate(res["model_sources"]):
            chosen = ", ".join(f"{name} {n}" for name, n in zip(SOURCES, counts, strict=True))
            print(f"episode {k} decisions: {chosen}")
    if res.get("model_warning"):
        print(res["model_warning"])
    n_point = len(res["pointing"])
    print(f"gestures read: {n_point}, read as another thing than meant: {res['pointing_errors']}")
    saved = res["saved"]
    if saved:
        out = args.out or "robot_run"
        print(f"wrote {len(saved['pngs'])} camera images and {saved['gif']} "
              f"({saved['frames']} frames) to {out}")
        if saved["window_pngs"]:
            print(f"window frames: {', '.join(saved['window_pngs'])}")
    return 0
