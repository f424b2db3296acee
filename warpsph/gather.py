"""The neighbour loop, written once: every SPH pass sums a pair function over it.

`neighbour_sum(pair)` makes a Warp function

    acc = loop(cells, positions, xi, radius, floor, data, own, i, acc)

that walks the cell-list query of point xi (neighbors.py: rows of contiguous slot spans; on a grid
of h levels each level's query in turn, of radius neighbors.level_radius: `radius` for a gather,
whose floor is its radius; for a pair pass, radius q_max H_i and floor q_max h_i), takes
each candidate's separation r_ij = xi - x_j with the domain's minimum image (neighbors.separation)
and, for those within the level's radius (at most `radius`), calls

    acc = pair(data, own, i, j, k, record, r_ij, r2, acc)

with i the particle the sum is for, j the candidate's particle index, k its slot in the grid's sorted order, `record` what
`positions` holds for it (below) and r2 = |r_ij|^2. `data` is the pass's own Warp struct (what its
pairs read: arrays, kernel constants), `own` what the pairs need of particle i (its h, its pressure
term: worked out once before the loop), `acc` its running sum of any Warp type (a scalar, a vector,
a tuple of sums packed in a vector). The loop adds nothing else, so a pass gives the same sums, in
the same order, as the loop it replaced.

`positions` is read in one of two ways, fixed when the loop is made:

    by_slot=True    positions[k]: a copy in slot order (physics/slot_data.py, (x, y, z, h)),
                    contiguous for the cells' spans: the density and force passes;
    by_slot=False   positions[j]: the particle array itself (x, y, z).

The per-particle prologue and epilogue (the pressure term of i before its sum, a Newton update
after it, the write of the result) stay in each pass's kernel, which may call its loop several
times (the h solve does, once per Newton iteration). CUDA's fast-math option is a property of the
module that compiles a kernel, so each pass module sets it for its kernels, not this one.

`precision_struct` makes the pass structs: one Warp struct per floating-point precision from one
field list, cached.
"""

from typing import Any, Callable

import warp as wp

from .neighbors import CellGrid, cell_query, level_radius, query_span, separation


@wp.func
def record_point(record: Any):
    """The position (x, y, z) of a positions record (a 3-vector, or (x, y, z, h) from the slots)."""
    return wp.vector(record[0], record[1], record[2])


def neighbour_sum(pair: Callable, by_slot: bool = False):
    """The neighbour loop (module docstring) that sums `pair` (a @wp.func with the signature
    pair(data, own, i, j, k, record, rij, r2, acc) -> acc) over the neighbours within the radius."""

    @wp.func
    def loop(cells: CellGrid, positions: wp.array(dtype=Any), xi: Any, radius: Any, floor: Any, data: Any, own: Any,
             i: int, acc: Any):
        for level in range(cells.levels):
            r = level_radius(cells, level, radius, floor)
            if r > radius - radius:
                query = cell_query(cells, level, xi, r)
                for span in range(query.spans):
                    slots = query_span(cells, query, span)
                    for k in range(slots[0], slots[1]):
                        j = cells.order[k]
                        if wp.static(by_slot):
                            record = positions[k]
                        else:
                            record = positions[j]
                        rij = separation(cells, xi, record_point(record))
                        r2 = wp.dot(rij, rij)
                        # The spans hold every particle of the nearby cells: the distance first, the
                        # neighbour's other data only within the radius.
                        if r2 < r * r:
                            acc = pair(data, own, i, j, k, record, rij, r2, acc)
        return acc

    return loop


def listing_sum(pair: Callable, capacity: int):
    """The neighbour loop of `pair` (neighbour_sum's, positions by particle) that also lists, in
    the loop's order, the candidates of its query within a larger `reach` (up to `capacity` of
    them), and a loop over such a list: a pass that sums the same particle again (the h solve's
    Newton steps) walks the grid's candidates once.

        acc, found, count = first(cells, positions, xi, radius, reach, data, own, i, acc)
        acc = again(cells, positions, xi, radius2, found, count, data, own, i, acc)

    `again` adds the same pairs in the same order as neighbour_sum's loop at radius2, so the sums
    are the same to the last bit, where count <= capacity (else the list is incomplete),
    radius2 <= reach and a query of radius2 visits the same cells as one of `radius` (neighbors.same_query)."""
    listed = wp.types.vector(length=capacity, dtype=wp.int32)

    @wp.func
    def first(cells: CellGrid, positions: wp.array(dtype=Any), xi: Any, radius: Any, reach: Any, data: Any, own: Any,
              i: int, acc: Any):
        found = listed()
        count = int(0)
        for level in range(cells.levels):
            if level_radius(cells, level, radius, radius) > radius - radius:
                query = cell_query(cells, level, xi, radius)
                for span in range(query.spans):
                    slots = query_span(cells, query, span)
                    for k in range(slots[0], slots[1]):
                        j = cells.order[k]
                        record = positions[j]
                        rij = separation(cells, xi, record_point(record))
                        r2 = wp.dot(rij, rij)
                        if r2 < reach * reach:
                            if count < capacity:
                                found[count] = j
                            count += 1
                            if r2 < radius * radius:
                                acc = pair(data, own, i, j, k, record, rij, r2, acc)
        return acc, found, count

    @wp.func
    def again(cells: CellGrid, positions: wp.array(dtype=Any), xi: Any, radius: Any, found: listed, count: int,
              data: Any, own: Any, i: int, acc: Any):
        for q in range(count):
            j = found[q]
            record = positions[j]
            rij = separation(cells, xi, record_point(record))
            r2 = wp.dot(rij, rij)
            if r2 < radius * radius:
                acc = pair(data, own, i, j, -1, record, rij, r2, acc)
        return acc

    return first, again


_STRUCTS: dict = {}


def precision_struct(name: str, fields: Callable) -> Callable:
    """A function scalar -> Warp struct class named `name`_<scalar> whose fields are
    fields(scalar) (a dict name -> Warp type), made once per scalar type."""

    def struct_for(scalar):
        key = (name, scalar)
        if key not in _STRUCTS:
            cls = type(f"{name}_{scalar.__name__}", (), {"__annotations__": dict(fields(scalar)),
                                                        "__module__": __name__})
            _STRUCTS[key] = wp.struct(cls)
        return _STRUCTS[key]

    return struct_for


def fill(struct_class, **values):
    """An instance of a Warp struct class with the given field values."""
    instance = struct_class()
    for name, value in values.items():
        setattr(instance, name, value)
    return instance
