"""The split run's command with rank 1's file of one snapshot unwritable (tests/test_parallel.py):

    mpiexec -n 2 python tests/mpi/failing_write.py K SCENE --out RUN --snapshot-files ranks ...

A directory stands where rank 1 first writes its file of snapshot K (the file's temporary name),
so that warpsph.files.write_atomic fails there as on a full or read-only disk.
"""

import sys

from mpi4py import MPI

from warpsph import files
from warpsph.parallel import run
from warpsph.snapshot_index import rank_file_name

FAIL_AT = int(sys.argv[1])
write_atomic = run.write_atomic


def blocked(path, data, kept=None) -> None:
    if MPI.COMM_WORLD.rank == 1 and path.name == rank_file_name(1) and path.parent.name == f"snap_{FAIL_AT:05d}.ranks":
        files.temporary_name(path).mkdir()
    write_atomic(path, data, kept)


run.write_atomic = blocked

if __name__ == "__main__":
    sys.exit(run.main(sys.argv[2:]))
