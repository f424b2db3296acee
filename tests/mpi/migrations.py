"""A small moving set shared out again and again over the ranks (tests/test_parallel.py runs it
under mpiexec): ids and masses after every migration, ghosts against a brute-force search.

    mpiexec -n 3 python tests/mpi/migrations.py MIGRATIONS

Prints one line on rank 0: the migrations, particles moved, and "ok", or raises.
"""

import sys

import numpy as np
from mpi4py import MPI

from warpsph.parallel import decomposition
from warpsph.parallel.halo import Halo
from warpsph.parallel.migrate import exchange
from warpsph.runtime import init_warp

N, WIDTH = 48, 0.15


def main(migrations: int) -> None:
    init_warp()
    comm = MPI.COMM_WORLD
    rng = np.random.default_rng(21)
    start = rng.uniform(0.0, 1.0, (N, 3))
    speed = rng.uniform(-0.05, 0.05, (N, 3))
    mass = rng.uniform(0.5, 2.0, N)  # distinct values: a lost or doubled particle shows in the sum
    mine = np.arange(comm.rank, N, comm.size)
    owned = {"id": mine.astype(np.int32), "mass": mass[mine], "position": start[mine]}
    moved = 0
    for k in range(migrations):
        ids = owned["id"]
        owned["position"] = (start[ids] + k * speed[ids]) % 1.0  # some cross the box: long jumps
        lo, box = decomposition.global_cube(comm, owned["position"])
        keys = decomposition.morton_keys(owned["position"], lo, box, "cpu")
        cost = np.ones(len(keys)) if k % 2 == 0 else np.full(len(keys), rng.uniform(0.5, 2.0))
        destination = decomposition.owners(keys, decomposition.splitters(comm, keys, cost))
        moved += comm.allreduce(int(np.count_nonzero(destination != comm.rank)))
        owned = exchange(comm, {**owned, "key": keys}, destination)
        keys = owned.pop("key")
        held = comm.allgather(len(owned["id"]))
        assert sum(held) == N, f"migration {k}: {sum(held)} particles held, not {N}"
        if k % 2 == 0:  # the balance by count: every rank within one particle of N/R
            assert max(held) - min(held) <= 1, f"migration {k}: counts {held}"
        if k % 50 == 0:
            check_ghosts(comm, owned, keys, k)
    ids = comm.gather(owned["id"], root=0)
    masses = comm.gather(owned["mass"], root=0)
    if comm.rank == 0:
        ids, masses = np.concatenate(ids), np.concatenate(masses)
        assert np.array_equal(np.sort(ids), np.arange(N)), "ids lost or duplicated"
        assert np.array_equal(masses[np.argsort(ids)], mass), "a mass changed"
        print(f"migrations {migrations} moved {moved} ok")


def check_ghosts(comm, owned: dict, keys: np.ndarray, k: int) -> None:
    """Every particle of another rank within WIDTH of an owned one came as a ghost, no owned
    particle did, and none came twice."""
    halo = Halo(comm, owned["position"], keys, WIDTH)
    ghosts = halo.gather(owned)["id"]
    every_id = np.concatenate(comm.allgather(owned["id"]))
    every_x = np.concatenate(comm.allgather(owned["position"]))
    others = ~np.isin(every_id, owned["id"])
    gaps = np.linalg.norm(every_x[others][:, None, :] - owned["position"][None, :, :], axis=2)
    needed = every_id[others][(gaps < WIDTH).any(axis=1)] if len(owned["id"]) else np.zeros(0, np.int32)
    assert len(np.unique(ghosts)) == len(ghosts), f"migration {k}: a ghost came twice"
    assert not np.isin(ghosts, owned["id"]).any(), f"migration {k}: an owned particle came as a ghost"
    assert np.isin(needed, ghosts).all(), f"migration {k}: a neighbour within the halo was not sent"


if __name__ == "__main__":
    main(int(sys.argv[1]))
