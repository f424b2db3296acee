"""Particles moved to the ranks that own them: every array of a particle travels as one record.

`exchange` sends each particle's row of every array to the rank `destination` names and returns
what this rank received, concatenated in the order of the sending ranks (each sender's rows in
its own order): a deterministic result, and no row created or dropped, so ids and masses are
conserved exactly (tests/test_parallel.py counts them over a thousand migrations).
"""

import numpy as np


def exchange(comm, arrays: dict, destination: np.ndarray) -> dict:
    """The rows of `arrays` (name -> numpy, first axis the particles) sent to rank destination[i]."""
    outgoing = []
    for rank in range(comm.size):
        chosen = np.flatnonzero(destination == rank)
        outgoing.append({name: values[chosen] for name, values in arrays.items()})
    incoming = comm.alltoall(outgoing)
    return {name: np.concatenate([part[name] for part in incoming]) for name in arrays}
