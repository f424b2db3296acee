"""What the GPU's group walk sums, read from snapshots: the lengths of its interaction lists against
what its groups' boxes and its particles' own softening spheres need.

    python tools/tree_lists.py runs/evrard_resolution_small/n10659/snapshots/snap_000{00,10,20}.h5

For each snapshot the tree is built on the CPU from the snapshot's positions, masses and h (kernel
softening, the Gaussian kernel's cut q_max = 3, opening angle --theta), walked by groups as a GPU
walks it (warpsph/physics/tree_gravity.py, `walk="group"`: a list of nodes and particles a group
of up to 64 particles shares) and by particles (`walk="particle"`: each particle's own walk).
Per particle, averaged over all:

    far          nodes in its group's list (taken whole, as multipoles)
    near         particles in its group's list (summed pair by pair with the softened kernel)
    box bound    particles j within q_max max(h_top, h_j) of its group's box (h_top the group's
                 largest h): what a group list must hold at least, whatever the tree
    own bound    particles j within q_max max(h_i, h_j) of some member i of its group: what the
                 members' own softening spheres need (the near list of an ideal walk of that group)
    particle     the particle walk's interactions (nodes and particles, its own decisions)

near / box bound is what the tree's opening adds to a group; box bound / own bound what sharing
one box and one h_top costs. The bounds are brute force (O(N^2)): for snapshots of ~1e4 particles.

`--device cuda:0 --repeats R` walks on that device and adds what the group walk costs there: the
batches its lists are written and summed in (GravityTree.list_capacity) and ms, the median of R
evaluations (build + walk, the device synchronised around each, after one untimed);
`--least-entries E` sets the batches' floor (tree_gravity.LIST_ENTRIES_LEAST; 0: 32 entries a
particle, as before it had one), to time both in one sitting:

    python tools/tree_lists.py --device cuda:0 --repeats 5 --least-entries 0 SNAPSHOTS
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench.py's timing and device helpers

import warp as wp  # noqa: E402
from bench import chosen_device, median_time  # noqa: E402

from warpsph.io import load_snapshot  # noqa: E402
from warpsph.kernels import kernel_spec  # noqa: E402
from warpsph.physics import tree_gravity  # noqa: E402
from warpsph.physics.tree_gravity import GravityTree, list_batches  # noqa: E402
from warpsph.runtime import init_warp  # noqa: E402
from warpsph.state import Particles  # noqa: E402

Q_MAX = 3.0  # the Gaussian kernel's cut, in h


def group_bounds(xs: np.ndarray, hs: np.ndarray, first: np.ndarray) -> tuple[float, float]:
    """The box bound and the own bound (module docstring) per particle, for groups
    first[g]:first[g + 1] of the tree's sorted rows xs, hs."""
    box_total = own_total = 0
    for lo, hi in zip(first[:-1], first[1:]):
        x, h = xs[lo:hi], hs[lo:hi]
        centre, half = 0.5 * (x.min(0) + x.max(0)), 0.5 * (x.max(0) - x.min(0))
        gap = np.linalg.norm(np.maximum(0.0, np.abs(xs - centre) - half), axis=1)
        box_total += (hi - lo) * np.count_nonzero(gap < Q_MAX * np.maximum(h.max(), hs))
        d = np.linalg.norm(xs[None, :, :] - x[:, None, :], axis=2)
        own_total += (hi - lo) * np.count_nonzero(np.any(d < Q_MAX * np.maximum(h[:, None], hs[None, :]), axis=0))
    return box_total / len(xs), own_total / len(xs)


def evaluate(tree: GravityTree, acceleration) -> None:
    """One evaluation as a step makes it: the tree built, then walked (kernel softening)."""
    tree.build()
    tree.walk(acceleration, 1.0, "kernel", None, kernel=kernel_spec("gaussian", 3, Q_MAX))


def lists(path: str, theta: float, device: str = "cpu", repeats: int = 0) -> dict:
    """The per-particle figures of one snapshot (module docstring), walked on `device`; with
    `repeats`, the group walk's batches and ms too."""
    snap = load_snapshot(path)
    x, m, h = (snap.restart[name] for name in ("position", "mass", "smoothing_length"))
    particles = Particles(x, np.zeros_like(x), m, h, device=device)
    row = {"time": snap.time, "n": len(m), "h median": float(np.median(h)), "h max": float(h.max())}
    acceleration = wp.zeros(len(m), dtype=wp.vec3d, device=device)
    for walk in ("group", "particle"):
        tree = GravityTree(particles, theta=theta, walk=walk)
        evaluate(tree, acceleration)
        if walk == "particle":
            row["particle"] = tree.interactions_per_particle()
            continue
        first = tree.group_first.numpy()[: tree.groups + 1]
        sizes = np.diff(first)
        counts, far = tree.counts.numpy()[: tree.groups], tree.far_counts.numpy()[: tree.groups]
        row["groups"] = tree.groups
        row["far"] = float(np.sum(far * sizes) / len(m))
        row["near"] = float(np.sum((counts - far) * sizes) / len(m))
        row["box bound"], row["own bound"] = group_bounds(tree.xs.numpy(), tree.hs.numpy(), first)
        if repeats:
            offsets = tree.offsets.numpy()[: tree.groups + 1]
            row["batches"] = len(list(list_batches(offsets, tree.list_capacity())))
            row["ms"] = 1e3 * median_time(lambda: evaluate(tree, acceleration), device, repeats, 1)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("snapshots", nargs="+", help="snapshot files (HDF5, as a run writes them)")
    ap.add_argument("--theta", type=float, default=0.5, help="opening angle (default 0.5, the Evrard scene's)")
    ap.add_argument("--device", default="cpu", help="where the trees are built and walked (default cpu)")
    ap.add_argument("--repeats", type=int, default=0, help="time the group walk over this many evaluations (0: not)")
    ap.add_argument("--least-entries", type=int, default=None,
                    help="the list batches' floor in entries (default: tree_gravity.LIST_ENTRIES_LEAST)")
    args = ap.parse_args(argv)
    if args.repeats < 0 or (args.least_entries is not None and args.least_entries < 0):
        print("tree_lists: --repeats and --least-entries must be 0 or more", file=sys.stderr)
        return 2
    init_warp()
    device = chosen_device(args.device, "tree_lists.py")
    if args.least_entries is not None:
        tree_gravity.LIST_ENTRIES_LEAST = args.least_entries
    timing = " batches | ms |" if args.repeats else ""
    print("| t | N | h median | h max | groups | far | near | box bound | own bound | particle walk |" + timing)
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|" + "---:|" * (2 if args.repeats else 0))
    for path in args.snapshots:
        try:
            r = lists(path, args.theta, device, args.repeats)
        except (OSError, KeyError, ValueError, RuntimeError) as err:
            print(f"tree_lists: {path}: {err}", file=sys.stderr)
            return 2
        times = f" {r['batches']} | {r['ms']:.1f} |" if args.repeats else ""
        print(f"| {r['time']:.2f} | {r['n']} | {r['h median']:.3g} | {r['h max']:.3g} | {r['groups']} | {r['far']:.0f} "
              f"| {r['near']:.0f} | {r['box bound']:.0f} | {r['own bound']:.0f} | {r['particle']:.0f} |" + times)
    return 0


if __name__ == "__main__":
    sys.exit(main())
