"""The domain split over MPI ranks (mpi4py): one rank per device, the particles shared out by
ranges of a space-filling curve, ghosts exchanged before the passes that read them.

    decomposition.py  Morton keys in the global bounding cube (physics/tree_gravity.py's kernel)
                      and the key ranges of the ranks, balanced by measured cost
    migrate.py        particles moved to the rank that owns their key (ids and masses kept exactly)
    halo.py           the ghosts: other ranks' particles within the halo width of a rank's region,
                      appended after the owned particles; their values refreshed by stage
    reduce.py         the global minimum of dt's bound and sums in a fixed (rank) order
    ring.py           self-gravity by the direct sum: the ranks' particles passed round a ring
    essential_trees.py  self-gravity by the tree: each rank's locally essential tree for the others
    rank_step.py      one rank's Step over owned + ghost particles, rebuilt at each re-sort
    run.py            the run driver (a Simulation) and the command `python -m warpsph.parallel.run`

Nothing outside this package imports it: one-rank runs import no mpi4py. docs/parallel.md
describes the design and its limits.
"""
