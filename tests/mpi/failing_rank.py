"""The split run's command with rank 1 raising at one step (tests/test_parallel.py):

    mpiexec -n 2 python tests/mpi/failing_rank.py STEP SCENE --out RUN ...
"""

import sys

from warpsph.parallel import run
from warpsph.parallel.rank_step import RankStep

FAIL_AT = int(sys.argv[1])
evaluate_forces = RankStep.evaluate_forces


def failing(self) -> None:
    if self.comm.rank == 1 and self.integrator.steps == FAIL_AT:
        raise RuntimeError(f"injected failure at step {FAIL_AT}")
    evaluate_forces(self)


RankStep.evaluate_forces = failing

if __name__ == "__main__":
    sys.exit(run.main(sys.argv[2:]))
