"""robot-model: the linearisation of a MuJoCo model about a joint configuration, printed as
the ``game`` keys of a params file (model: linear), for a game played on that robot.

    python -m nash_cl_ros robot-model MODEL.xml --joints shoulder elbow [--players 1 2] [--position Q...]

x = (q, q') of the named joints (positions first, in that order). Each player's g_i is the
column of B of its joint's actuator, B = [0; M(q*)^-1 tau], from the mass matrix at q*: what a
user takes from the robot's description. A (central differences of MuJoCo's accelerations)
is printed too: it is the reference the result table compares with (the W* of the coupled
Riccati equations); players with the identifier on never use it.
"""
from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError
from ..robot.mujoco_sim import linearise, load_model


def add_arguments(parser) -> None:
    parser.add_argument("model", help="MJCF (.xml) or MJB model file")
    parser.add_argument("--joints", nargs="+", required=True, help="the joints, in the order of the state and the commands")
    parser.add_argument("--players", nargs="+", type=int,
                        help="the player (1..N) of each joint's actuator, in --joints order (default: one player per joint)")
    parser.add_argument("--position", nargs="+", type=float, help="q* of the joints (default: the model's qpos0)")


def _number(value) -> str:
    text = f"{value:.9g}"
    return text if any(c in text for c in ".en") else text + ".0"  # a double for rcl's YAML parser


def _row(values) -> str:
    return "[" + ", ".join(_number(v) for v in np.ravel(values)) + "]"


def run(args) -> int:
    model = load_model(args.model, "model")
    if args.position is not None and len(args.position) != len(args.joints):
        raise ConfigError("--position", f"needs one value per joint ({len(args.joints)}), got {len(args.position)}")
    lin = linearise(model, args.joints, args.position)
    players = args.players or list(range(1, len(args.joints) + 1))
    if len(players) != len(args.joints) or sorted(set(players)) != list(range(1, max(players) + 1)):
        raise ConfigError("--players", f"needs a player 1..N for each joint, every player at least once, got {players}")
    n = 2 * len(args.joints)
    eig = np.linalg.eigvals(lin.A)
    print(f"# robot-model {args.model}: x = ({', '.join('q_' + j for j in args.joints)}, "
          f"{', '.join('dq_' + j for j in args.joints)}) about q* = {_row(lin.position)}, dq = 0, u = 0")
    print(f"# mass matrix M(q*) = {_row(lin.mass_matrix)} (row-major); eigenvalues of A: "
          + ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" if abs(e.imag) > 1e-12 else f"{e.real:.4g}" for e in eig))
    print("# A: central differences of mj_forward's qacc; B = [0; M(q*)^-1 tau_i], tau_i an actuator's force per unit control")
    print("game:")
    print("  model: linear")
    print(f"  state_dim: {n}")
    print(f"  input_dims: [{', '.join(str(players.count(p)) for p in range(1, max(players) + 1))}]")
    print(f"  A: {_row(lin.A)}")
    for p in range(1, max(players) + 1):
        columns = [k for k, owner in enumerate(players) if owner == p]
        print(f"  player_{p}:")
        print(f"    B: {_row(lin.B[:, columns])}   # g_{p}: {', '.join(args.joints[k] for k in columns)}")
    return 0
