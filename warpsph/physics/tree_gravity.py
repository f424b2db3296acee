"""Gravity past the direct sum: a Barnes-Hut tree of Morton-ordered particles, built on the device.

Build (every call; all passes are parallel and run on the CPU device too; deterministic on the
CPU, while on CUDA the moments' float64 prefix sums below come from wp.utils.array_scan, CUB's
decoupled look-back scan, whose floating-point sums are not promised the same from run to run):
1. 63-bit Morton keys of the positions in their bounding cube (21 bits an axis), sorted with the
   particle indices (wp.utils.radix_sort_pairs).
2. The binary radix tree of the sorted keys (Karras 2012, "Maximizing parallelism in the
   construction of BVHs, octrees and k-d trees"): N - 1 internal nodes, each found independently
   from the keys, each covering a contiguous range [first, last] of sorted particles. Equal keys
   are told apart by their index. A node's particles share the top `level` octree levels of their
   keys, so they lie in one octree cell of side box/2^level: that side is the node's size.
3. Node moments from prefix sums over the sorted particles (wp.utils.array_scan): mass, centre of
   mass and the traceless quadrupole Q_ab = sum m (3 x_a x_b - r^2 delta_ab) about the centre,
   in float64 with positions relative to the box centre, stored for the walk in float32: a
   32-byte WalkNode (centre of mass, the two radii of the tests below, mass, left child and the
   node after its subtree: a visit reads one sector) and the quadrupole in a second record.

Walk, GPU (by groups: the largest tree nodes of WALK_GROUP = 64 particles or fewer): the group's box
takes every decision, so all its particles meet the same nodes. One thread a group walks the tree
and lists the nodes the group accepts, then the particles of the leaves it reaches, each in
depth-first order: a first walk counts them, a scan gives each list its place, a second walk
writes them, in batches of groups whose lists fit LIST_ENTRIES entries a particle (and no fewer than
LIST_ENTRIES_LEAST entries a batch).

A node of size s whose centre of mass lies at distance d from the box (its nearest point), and at
distance delta from its cell's centre, is accepted when d > s/theta + delta (Barnes' criterion,
guarding against a centre of mass near a corner of a large cell) and its cell lies beyond the
near field of every pair between them (d - sqrt(3) s > near h_pair): h_pair from the group's
largest h and the node's (near_h; for the kernel softening max of the two, near = q_max, beyond
which the pair is Newton's exactly; for the Gaussian softenings near = 4 widths of
sqrt(h_k^2 + h_node^2), where erfc(4) ~ 2e-8). The node's largest h is found bottom up after the
moments (node_h_kernel). Taking the largest h of all particles instead, as an earlier version did,
made every group near a condensed core sum the whole of it pair by pair once the outer h had grown:
the near field's cost went as N^2. Both tests are made on d^2. The walk goes depth first without
a stack: from a node to its left child when it is opened, else to the node after its subtree,
which is the right child of the internal node split where the subtree's range ends (for a Karras
tree; none where it ends at the last particle).

Sum, GPU (a block of threads a group, a thread a particle): the block gathers the list's nodes 64 at a
time into shared memory (wp.tile_load_indexed), each thread adds their fields, then the same for
the leaves' particles. An accepted node's field is Newton's, monopole plus quadrupole:

    a = -G M dvec/d^3 + G [Q dvec/d^5 - (5/2) (dvec.Q.dvec) dvec/d^7],
    phi = -G M/d - (G/2) dvec.Q.dvec/d^5,   dvec = r - r_com;

a leaf's particle acts through the softened pair force and energy of physics/gravity.py ((A7)-(A8),
(A13)-(A15) with h per particle, or the kernel's own potential, compact within q_max h), its
separation taken in float64 and
the pair in float32; beyond q_max max(h_k, h_j) the kernel softening's pair is Newton's, taken as
such (on the CPU at N = 10 659 most near pairs: the particle walk 17% faster, its forces unchanged
to the printed digits, tools/BENCH_NOTES.md). All
sums are float32. The near field's pairs so come from the tree's own leaves, not from the SPH hash
grid: every particle within the near radius of a group is reached (with those farther out whose
nodes fail the opening test), and no second structure is built or kept in step with h. (Measured on
the GPU, tools/BENCH_NOTES.md: listing first and then summing is much faster than a walk by the
block itself, whose threads would take each decision together, one node's read after another, with
few walks in flight on the card.)

Walk, CPU, per particle (`walk="particle"`, for individual time steps, whose active particles
are scattered): each sorted particle walks the tree alone (subtree_field), in Morton order, and
sums each node it accepts or leaf it reaches as it goes, with the same node and pair fields as
the GPU's sum (node_field, leaf_field): no lists, no second walk, nothing read back. Each decision
is taken at the particle's own position (the distance d from it to the centre of mass), and the
near radius from its own h and the node's largest h (node_h_kernel): max(h_k, h_node) for the
kernel softening, which is Newton's exactly beyond q_max max(h_k, h_j), so its near field ends at
q_max of them; sqrt(h_k^2 + h_node^2) for the per-particle softening, NEAR_SOFTENING_LENGTHS of
them; in float32, one test against the larger of the two radii. On the CPU the GPU's walk is
slower than the direct sum at N ~ 1e4 (its list machinery, and a group's box that opens more nodes
for all its particles); this one is about 3 times faster than it there. A particle's own distance
accepts more nodes than its group's box does, so at one theta its errors are larger: at 0.5 on the
Evrard sphere a median 2.5e-4 against 6.7e-5 (N = 4000) and 2.9e-4 against 6.7e-5 (N = 10 659),
within the target of 1e-3 (tools/BENCH_NOTES.md).

Walk, CPU, by cells (`walk="cell"`, the default on the CPU): the far field is the same for
neighbouring particles, so a group of at most CELL_GROUP = 32 (the largest tree nodes of that many
or fewer) takes it once, as Phantom does: one thread walks the tree for the group's box with the
group walk's test, and a node that passes it and lies at least 1/CELL_RATIO = 5 box radii from the
box's centre c goes into a Taylor expansion about c of the potential,

    phi(c + e) = phi + phi_a e_a + (1/2) phi_ab e_a e_b + (1/6) phi_abc e_a e_b e_c,
    a(c + e)   = -(phi_a + phi_ab e_b + (1/2) phi_abc e_b e_c),

summed over those nodes (node_taylor: the monopole's derivatives to the third, the quadrupole's to
the second; the acceleration's error so falls as (e/d)^3 and the quadrupole's as (s/d)^2 (e/d)^2,
tested), and each particle of the group evaluates it at its own offset e (taylor_field). A node
the group cannot take, of at most CELL_HANDOVER = 4 box radii (or a leaf), each particle of the
group walks itself as in the particle walk (subtree_field), with its own decisions; a larger one
the group opens. On the Evrard sphere at N = 10 659 (theta 0.5, one thread): 125-128 ms against
the particle walk's 148-155, force errors a median 2.1e-4 and 99th percentile 6.7e-4 against 2.9e-4
and 6.8e-4 (at N = 39 293 500 ms against 658; tools/BENCH_NOTES.md).

On the CPU both walks take a leaf's kernel-softened pair within its support from a table of
PAIR_TABLE = 4096 intervals of q (M(q)/q^3 and the potential's shape, interpolated linearly in
float32: within 2.4e-7 of the pair evaluated, tested), where its erf and exps cost a third of the
cell walk's time: at N = 10 659 the cell walk 125 -> 100 ms, the particle walk 150 -> 121, their
errors unchanged to the digits above. A GPU evaluates the pair (its fast-math erf and exp are cheap
beside a table's reads; not measured). The groups are split over the
CPU's threads, each group's sums its own.
"""

from typing import Any

import numpy as np
import warp as wp

from ..launch import launch, launch_receivers
from ..registry import SOFTENINGS
from .gravity import KERNEL, PER_PARTICLE, half_pair, kernel_cut, kernel_shape, softened_pair

# CUDA only: float32 division, square root, exp and erf by the fast hardware approximations (a few
# ulp; float64 and the CPU are untouched), as in physics/density.py. On an H200 at 8.4 M particles
# the tree went from 163 to 131 ms with this set, its errors unchanged (tools/BENCH_NOTES.md).
wp.set_module_options({"fast_math": True})

WALK_GROUP = wp.constant(64)  # particles that walk the tree together: a block of two GPU warps
NEAR_SOFTENING_LENGTHS = 4.0
PAIR_TABLE = 4096  # intervals of the CPU walks' table of the kernel softening's pair over 0 <= q <= q_max
CELL_GROUP = 32  # the CPU cell walk's groups: at most this many particles share one walk
CELL_RATIO = 0.2  # its expansion takes a node whose distance from the box's centre is 5 box radii or more
CELL_HANDOVER = 4.0  # and hands a node it opens of at most 4 box radii to the group's particles
CELL_SPLIT_SMALLEST = 64  # groups, the fewest split over the CPU's threads (a group is up to 32 walks)
LIST_ENTRIES = 32  # interaction-list entries held at once, per particle (128 bytes); more go in batches
LIST_ENTRIES_LEAST = 1 << 26  # but never fewer than this many at once (256 MB; allocated as the lists need)
LIST_ENTRIES_MOST = 1 << 30  # and at most this many (4 GB): a batch's entries are indexed by int32


@wp.func
def spread_bits(v: wp.uint64):
    """Insert two zero bits between each of the low 21 bits of v."""
    x = v & wp.uint64(0x1FFFFF)
    x = (x | (x << wp.uint64(32))) & wp.uint64(0x1F00000000FFFF)
    x = (x | (x << wp.uint64(16))) & wp.uint64(0x1F0000FF0000FF)
    x = (x | (x << wp.uint64(8))) & wp.uint64(0x100F00F00F00F00F)
    x = (x | (x << wp.uint64(4))) & wp.uint64(0x10C30C30C30C30C3)
    x = (x | (x << wp.uint64(2))) & wp.uint64(0x1249249249249249)
    return x


@wp.func
def leading_zeros(v: wp.uint64):
    """Number of leading zero bits of a 64-bit word (64 for zero)."""
    if v == wp.uint64(0):
        return int(64)
    n = int(0)
    x = v
    if (x >> wp.uint64(32)) == wp.uint64(0):
        n += 32
        x = x << wp.uint64(32)
    if (x >> wp.uint64(48)) == wp.uint64(0):
        n += 16
        x = x << wp.uint64(16)
    if (x >> wp.uint64(56)) == wp.uint64(0):
        n += 8
        x = x << wp.uint64(8)
    if (x >> wp.uint64(60)) == wp.uint64(0):
        n += 4
        x = x << wp.uint64(4)
    if (x >> wp.uint64(62)) == wp.uint64(0):
        n += 2
        x = x << wp.uint64(2)
    if (x >> wp.uint64(63)) == wp.uint64(0):
        n += 1
    return n


@wp.func
def compact_bits(v: wp.uint64):
    """Inverse of spread_bits: gather every third bit of v into the low 21 bits."""
    x = v & wp.uint64(0x1249249249249249)
    x = (x | (x >> wp.uint64(2))) & wp.uint64(0x10C30C30C30C30C3)
    x = (x | (x >> wp.uint64(4))) & wp.uint64(0x100F00F00F00F00F)
    x = (x | (x >> wp.uint64(8))) & wp.uint64(0x1F0000FF0000FF)
    x = (x | (x >> wp.uint64(16))) & wp.uint64(0x1F00000000FFFF)
    x = (x | (x >> wp.uint64(32))) & wp.uint64(0x1FFFFF)
    return x


@wp.kernel
def morton_kernel(x: wp.array(dtype=Any), lo: wp.vec3d, scale: wp.float64,
                  keys: wp.array(dtype=wp.uint64), index: wp.array(dtype=wp.int32)):
    i = wp.tid()
    key = wp.uint64(0)
    top = wp.float64(float(2097151))  # 2^21 - 1
    for axis in range(3):
        c = wp.clamp((wp.float64(x[i][axis]) - lo[axis]) * scale, wp.float64(0.0), top)
        key = key | (spread_bits(wp.uint64(int(c))) << wp.uint64(2 - axis))
    keys[i] = key
    index[i] = i


@wp.kernel
def bounds_kernel(x: wp.array(dtype=Any), bounds: wp.array2d(dtype=wp.float64)):
    """Componentwise min (row 0) and max (row 1) of the positions (order-free: deterministic)."""
    i = wp.tid()
    for axis in range(3):
        c = wp.float64(x[i][axis])
        wp.atomic_min(bounds, 0, axis, c)
        wp.atomic_max(bounds, 1, axis, c)


def morton_sort(positions, count: int, keys, index):
    """Sort the first `count` positions by their 63-bit Morton key in their bounding cube: `index`
    gets the order, `keys` the sorted keys. Returns (lower corner, upper corner, cube side) of the
    box, found on the device (one 48-byte read back)."""
    device = positions.device
    bounds = wp.array(np.array([[np.inf] * 3, [-np.inf] * 3]), dtype=wp.float64, device=device)
    launch(bounds_kernel, dim=count, device=device, inputs=[positions, bounds])
    lo, hi = bounds.numpy()
    box = float(max(hi - lo)) * (1.0 + 1e-9) or 1.0
    launch(morton_kernel, dim=count, device=device,
           inputs=[positions, wp.vec3d(*lo), wp.float64(float(1 << 21) / box), keys, index])
    wp.utils.radix_sort_pairs(keys, index, count)
    return lo, hi, box


@wp.func
def common_prefix(keys: wp.array(dtype=wp.uint64), n: int, i: int, j: int):
    """delta(i, j) of Karras: common leading bits of keys i and j, index bits breaking ties; -1 off the ends."""
    if j < 0 or j >= n:
        return int(-1)
    a = keys[i]
    b = keys[j]
    if a == b:
        return 64 + leading_zeros(wp.uint64(i ^ j))
    return leading_zeros(a ^ b)


@wp.kernel
def radix_tree_kernel(keys: wp.array(dtype=wp.uint64), n: int, left: wp.array(dtype=wp.int32),
                      right: wp.array(dtype=wp.int32), first: wp.array(dtype=wp.int32),
                      last: wp.array(dtype=wp.int32), after_split: wp.array(dtype=wp.int32),
                      parent: wp.array(dtype=wp.int32)):
    """Internal node i of the binary radix tree: its range, children (id >= n-1: leaf id-(n-1)),
    its right child as the node that follows, in depth-first order, every subtree ending at its
    split (after_split[split]), and the parent of each child (the root's: -1)."""
    i = wp.tid()
    d = int(1)
    if common_prefix(keys, n, i, i + 1) < common_prefix(keys, n, i, i - 1):
        d = -1
    delta_min = common_prefix(keys, n, i, i - d)
    l_max = int(2)
    while common_prefix(keys, n, i, i + l_max * d) > delta_min:
        l_max = l_max * 2
    l = int(0)
    t = l_max / 2
    while t >= 1:
        if common_prefix(keys, n, i, i + (l + t) * d) > delta_min:
            l = l + t
        t = t / 2
    j = i + l * d
    delta_node = common_prefix(keys, n, i, j)
    s = int(0)
    t = l
    while t > 1:
        t = (t + 1) / 2
        if common_prefix(keys, n, i, i + (s + t) * d) > delta_node:
            s = s + t
    split = i + s * d + wp.min(d, 0)
    begin = wp.min(i, j)
    end = wp.max(i, j)
    left[i] = split
    if begin == split:
        left[i] = split + n - 1
    right[i] = split + 1
    if end == split + 1:
        right[i] = split + 1 + n - 1
    after_split[split] = right[i]
    parent[left[i]] = i
    parent[right[i]] = i
    if i == 0:
        parent[0] = -1
    first[i] = begin
    last[i] = end


@wp.func
def octree_cell(keys: wp.array(dtype=wp.uint64), n: int, begin: int, end: int, box: wp.float64, lo: wp.vec3d):
    """Side and centre of the octree cell that holds sorted particles begin..end (a node's range):
    the top levels their keys share."""
    level = wp.min((wp.min(common_prefix(keys, n, begin, end), 64) - 1) / 3, 21)  # bit 63 is always 0
    side = box / wp.pow(wp.float64(2.0), wp.float64(float(level)))
    cell = keys[begin] >> wp.uint64(3 * (21 - level))  # the shared top `level` levels
    centre = wp.vec3d()
    for axis in range(3):
        index = wp.float64(float(int(compact_bits(cell >> wp.uint64(2 - axis)))))
        centre[axis] = lo[axis] + (index + wp.float64(0.5)) * side
    return side, centre


@wp.kernel
def sorted_copy_kernel(x: wp.array(dtype=Any), m: wp.array(dtype=Any), h: wp.array(dtype=Any),
                       index: wp.array(dtype=wp.int32), centre: wp.vec3d, xs: wp.array(dtype=wp.vec3d),
                       ms: wp.array(dtype=wp.float64), hs: wp.array(dtype=wp.float64)):
    """Sorted float64 copies of position (from the box centre), mass and h."""
    k = wp.tid()
    i = index[k]
    xs[k] = wp.vec3d(wp.float64(x[i][0]), wp.float64(x[i][1]), wp.float64(x[i][2])) - centre
    ms[k] = wp.float64(m[i])
    hs[k] = wp.float64(h[i])


@wp.kernel
def moment_kernel(xs: wp.array(dtype=wp.vec3d), ms: wp.array(dtype=wp.float64), row: int,
                  part: wp.array(dtype=wp.float64)):
    """Moment `row` of each sorted particle: m (0), m x_a (1-3), m x_a x_a (4-6), m x y, m x z,
    m y z (7-9)."""
    k = wp.tid()
    r = xs[k]
    value = ms[k]
    if row >= 1 and row <= 3:
        value = value * r[row - 1]
    elif row >= 4 and row <= 6:
        value = value * r[row - 4] * r[row - 4]
    elif row == 7:
        value = value * r[0] * r[1]
    elif row == 8:
        value = value * r[0] * r[2]
    elif row == 9:
        value = value * r[1] * r[2]
    part[k] = value


@wp.func
def range_sum(prefix: wp.array2d(dtype=wp.float64), row: int, a: int, b: int):
    """sum over sorted particles a..b of a moment, from its inclusive prefix sums."""
    total = prefix[row, b]
    if a > 0:
        total = total - prefix[row, a - 1]
    return total


node_record = wp.types.vector(length=8, dtype=wp.float64)
far_record = wp.types.vector(length=8, dtype=wp.float32)  # a node's quadrupole as the sum reads it


@wp.struct
class WalkNode:
    """An internal node as the walk and the sum read it, in one 32-byte record."""
    com: wp.vec3f  # centre of mass
    open: wp.float32  # s/theta + delta: accepted beyond this distance from a group's box
    reach: wp.float32  # sqrt(3) s: no particle of the node is farther from its centre of mass
    mass: wp.float32
    left: wp.int32  # the left child (id >= n - 1: leaf id - (n - 1))
    after: wp.int32  # the node after its subtree (-1: none)


@wp.kernel
def node_moments_kernel(prefix: wp.array2d(dtype=wp.float64), first: wp.array(dtype=wp.int32),
                        last: wp.array(dtype=wp.int32), left: wp.array(dtype=wp.int32),
                        keys: wp.array(dtype=wp.uint64), box: wp.float64, lo: wp.vec3d, theta: wp.float64,
                        after_split: wp.array(dtype=wp.int32), n: int,
                        nodes: wp.array(dtype=WalkNode), quad: wp.array(dtype=far_record)):
    """Node i packed in float32 for the walk and the sum: its WalkNode (a visit reads one 32-byte
    sector) and its quadrupole (xx, yy, zz, xy, xz, yz; an accepted node's second sector)."""
    i = wp.tid()
    a = first[i]
    b = last[i]
    mt = range_sum(prefix, 0, a, b)
    c = wp.vec3d(range_sum(prefix, 1, a, b), range_sum(prefix, 2, a, b), range_sum(prefix, 3, a, b)) / mt
    sxx = range_sum(prefix, 4, a, b) - mt * c[0] * c[0]
    syy = range_sum(prefix, 5, a, b) - mt * c[1] * c[1]
    szz = range_sum(prefix, 6, a, b) - mt * c[2] * c[2]
    trace = sxx + syy + szz
    three = wp.float64(3.0)
    zero = wp.float64(0.0)
    quad[i] = far_record(node_record(three * sxx - trace, three * syy - trace, three * szz - trace,
                                     three * (range_sum(prefix, 7, a, b) - mt * c[0] * c[1]),
                                     three * (range_sum(prefix, 8, a, b) - mt * c[0] * c[2]),
                                     three * (range_sum(prefix, 9, a, b) - mt * c[1] * c[2]), zero, zero))
    node = WalkNode()
    node.com = wp.vec3f(wp.float32(c[0]), wp.float32(c[1]), wp.float32(c[2]))
    side, centre = octree_cell(keys, n, a, b, box, lo)
    node.open = wp.float32(side / theta + wp.length(c - centre))
    node.reach = wp.float32(wp.float64(1.7320508075688772) * side)
    node.mass = wp.float32(mt)
    node.left = left[i]
    node.after = -1
    if b < n - 1:
        node.after = after_split[b]
    nodes[i] = node


@wp.func
def quadrupole_dot(q: far_record, d: wp.vec3f):
    """Q d for the symmetric node quadrupole packed as (xx, yy, zz, xy, xz, yz)."""
    return wp.vec3f(q[0] * d[0] + q[3] * d[1] + q[4] * d[2],
                    q[3] * d[0] + q[1] * d[1] + q[5] * d[2],
                    q[4] * d[0] + q[5] * d[1] + q[2] * d[2])


@wp.func
def node_field(record: WalkNode, q: far_record, x: wp.vec3f, G: wp.float32):
    """An accepted node's acceleration and potential at x: monopole plus quadrupole (module docstring)."""
    dvec = x - record.com
    inv = wp.float32(1.0) / wp.length(dvec)
    inv2 = inv * inv
    inv3 = inv2 * inv
    qd = quadrupole_dot(q, dvec)
    dqd = wp.dot(dvec, qd)
    inv5 = inv3 * inv2
    return (-G * record.mass * inv3 * dvec + G * (inv5 * qd - wp.float32(2.5) * dqd * inv5 * inv2 * dvec),
            -G * record.mass * inv - wp.float32(0.5) * G * dqd * inv5)


@wp.kernel
def pair_table_kernel(cut: wp.vec3d, table: wp.array(dtype=wp.vec2f)):
    """Entry k of the kernel softening's pair table: M(q)/q^3 and the potential's shape
    q^2 M(q)/q^3 + 4 pi norm B(q) (physics/gravity.py's kernel_shape) at q = k q_max/PAIR_TABLE."""
    k = wp.tid()
    m_q3, shape = kernel_shape(cut[0] * wp.float64(k) / wp.float64(PAIR_TABLE), cut[0], cut[1], cut[2])
    table[k] = wp.vec2f(wp.float32(m_q3), wp.float32(shape))


@wp.func
def tabled_half(table: wp.array(dtype=wp.vec2f), r: wp.vec3f, u: wp.float32, m: wp.float32, h: wp.float32,
                q_max: wp.float32, G: wp.float32):
    """kernel_pair of physics/gravity.py for one of the two h's (half the pair's acceleration and
    potential), its M(q)/q^3 and shape interpolated linearly in the pair table below q_max."""
    q = u / h
    m_q3 = wp.float32(0.0)
    shape = wp.float32(0.0)
    if q >= q_max:
        shape = wp.float32(1.0) / q
        m_q3 = shape * shape * shape
    else:
        x = q * (wp.float32(PAIR_TABLE) / q_max)
        k = wp.min(int(x), PAIR_TABLE - 1)  # q just below q_max may round x up to PAIR_TABLE
        f = x - wp.float32(k)
        a = table[k]
        b = table[k + 1]
        m_q3 = a[0] + f * (b[0] - a[0])
        shape = a[1] + f * (b[1] - a[1])
    return half_pair(r, m_q3, shape, m, h, G)


@wp.func
def leaf_field(r_kj: wp.vec3d, m_j: wp.float64, h_k: wp.float32, h_j: wp.float64, softening: int,
               g_single: wp.float32, G: wp.float32, cut: wp.vec3d, table: wp.array(dtype=wp.vec2f)):
    """A leaf particle j's softened pair at k (physics/gravity.py), its separation taken in float64
    and the pair in float32; beyond the kernel softening's support, q_max max(h_k, h_j), Newton's
    pair itself (what the softened pair is there), the kernel not evaluated; within it, from the
    pair table where one is given (the CPU walks'), else evaluated."""
    r32 = wp.vec3f(wp.float32(r_kj[0]), wp.float32(r_kj[1]), wp.float32(r_kj[2]))
    h_j32 = wp.float32(h_j)
    if softening == KERNEL:
        u = wp.length(r32)
        q_max = wp.float32(cut[0])
        if u > q_max * wp.max(h_k, h_j32):
            inv = wp.float32(1.0) / u
            gm = G * wp.float32(m_j) * inv
            return -gm * inv * inv * r32, -gm
        if table.shape[0] > 0:
            a_k, phi_k = tabled_half(table, r32, u, wp.float32(m_j), h_k, q_max, G)
            a_j, phi_j = tabled_half(table, r32, u, wp.float32(m_j), h_j32, q_max, G)
            return a_k + a_j, phi_k + phi_j
    return softened_pair(r32, wp.float32(m_j), h_k, h_j32, softening, g_single, G, cut)


@wp.func
def write_field(i: int, a_k: wp.vec3f, phi_k: wp.float32, accumulate: int, acc: wp.array(dtype=Any),
                phi: wp.array(dtype=Any)):
    """Add (or write) particle i's acceleration in the particles' precision; its potential if asked."""
    out = acc[i]
    total = type(out)(type(out[0])(a_k[0]), type(out[0])(a_k[1]), type(out[0])(a_k[2]))
    if accumulate != 0:
        acc[i] = out + total
    else:
        acc[i] = total
    if phi.shape[0] > 0:
        phi[i] = type(phi[i])(phi_k)


@wp.kernel
def node_h_kernel(hs: wp.array(dtype=wp.float64), parent: wp.array(dtype=wp.int32), n: int,
                  node_h: wp.array(dtype=wp.float32)):
    """The largest h of each internal node's particles (node_h zeroed first), bottom up: sorted
    particle j climbs from its leaf, raising each ancestor's value to its h (an atomic maximum),
    and stops at the first that already held as much: whoever set that value climbs on with it,
    so every node ends with its particles' largest h, whatever the threads' order. Most climbs stop
    within a few levels (neighbours in Morton order have similar h), where a loop over each
    node's range would cost N times the tree's depth, the root's N on one thread."""
    j = wp.tid()
    h = wp.float32(hs[j])
    node = parent[n - 1 + j]
    while node >= 0:
        if wp.atomic_max(node_h, node, h) >= h:
            node = -1
        else:
            node = parent[node]


@wp.func
def near_h(h_k: Any, h_node: Any, softening: int, g_single: Any):
    """The softening length whose near field decides a node's acceptance for receivers of largest
    h h_k (a particle's, or a group's): the single h; sqrt(h_k^2 + h_node^2) for the per-particle
    softening; max(h_k, h_node) for the kernel's, Newton's exactly beyond q_max of it (h_node: the
    largest h of the node's particles)."""
    if softening == PER_PARTICLE:
        return wp.sqrt(h_k * h_k + h_node * h_node)
    if softening == KERNEL:
        return wp.max(h_k, h_node)
    return type(h_k)(1.0) / g_single


def near_lengths(softening: str, cut) -> float:
    """The near field's reach in those softening lengths: the kernel softening's support q_max
    (Newton's exactly beyond it), the Gaussian softenings' NEAR_SOFTENING_LENGTHS (erfc(4))."""
    return cut[0] if softening == "kernel" else NEAR_SOFTENING_LENGTHS


@wp.kernel
def group_start_kernel(n: int, left: wp.array(dtype=wp.int32), right: wp.array(dtype=wp.int32),
                       first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
                       size: int, start: wp.array(dtype=wp.int32)):
    """Mark the first particle of each walk group: the children of at most `size` particles of
    internal node i when i holds more (the largest nodes of `size` or fewer: they cover every
    particle once)."""
    i = wp.tid()
    if last[i] - first[i] + 1 > size:
        for side in range(2):
            c = left[i]
            if side == 1:
                c = right[i]
            if c >= n - 1:
                start[c - (n - 1)] = 1
            elif last[c] - first[c] + 1 <= size:
                start[first[c]] = 1


@wp.kernel
def group_box_kernel(xs: wp.array(dtype=wp.vec3d), hs: wp.array(dtype=wp.float64), n: int,
                     start: wp.array(dtype=wp.int32), offset: wp.array(dtype=wp.int32),
                     group_first: wp.array(dtype=wp.int32), boxes: wp.array(dtype=node_record)):
    """Group g (the one that starts at sorted particle k): its first particle, and the centre,
    half-sides and largest h of the box round its particles."""
    k = wp.tid()
    if start[k] != 0:
        g = offset[k] - 1  # offset: the inclusive count of group starts
        group_first[g] = k
        lo = xs[k]
        hi = xs[k]
        h_top = hs[k]
        j = k + 1
        while j < n and start[j] == 0:
            lo = wp.min(lo, xs[j])
            hi = wp.max(hi, xs[j])
            h_top = wp.max(h_top, hs[j])
            j += 1
        if j == n:
            group_first[g + 1] = n
        c = wp.float64(0.5) * (lo + hi)
        b = wp.float64(0.5) * (hi - lo)
        boxes[g] = node_record(c[0], c[1], c[2], b[0], b[1], b[2], h_top, wp.float64(0.0))


@wp.func
def box_accepts(record: WalkNode, centre: wp.vec3f, half: wp.vec3f, h_top: wp.float32, h_node: wp.float32,
                near: wp.float32, softening: int, g_single: wp.float32):
    """Whether a box (centre, half-sides; its particles' largest h h_top) takes a node whole:
    the box's nearest point to the centre of mass lies beyond the node's opening radius and its
    near field (module docstring), in float32, one test against the larger of the two."""
    gap = wp.max(wp.vec3f(), wp.abs(record.com - centre) - half)
    bound = wp.max(record.open, record.reach + near * near_h(h_top, h_node, softening, g_single))
    return wp.dot(gap, gap) > bound * bound


@wp.kernel
def group_list_kernel(n: int, boxes: wp.array(dtype=node_record), nodes: wp.array(dtype=WalkNode),
                      node_h: wp.array(dtype=wp.float32), after_split: wp.array(dtype=wp.int32),
                      near: wp.float64, softening: int, g_single: wp.float64,
                      first_group: int, offsets: wp.array(dtype=wp.int64), base: wp.int64, fill: int,
                      counts: wp.array(dtype=wp.int64), far_counts: wp.array(dtype=wp.int32),
                      entries: wp.array(dtype=wp.int32)):
    """Walk the tree for group g = first_group + tid, one thread a group: count (fill == 0, into
    counts[g] and far_counts[g]) or write (fill == 1, from entries[offsets[g] - base]) the nodes it
    accepts and then the particles of the leaves it reaches, each in depth-first order. The
    group's box takes every decision."""
    g = first_group + wp.tid()
    box = boxes[g]
    centre = wp.vec3f(wp.float32(box[0]), wp.float32(box[1]), wp.float32(box[2]))
    half = wp.vec3f(wp.float32(box[3]), wp.float32(box[4]), wp.float32(box[5]))
    h_top = wp.float32(box[6])
    near32 = wp.float32(near)
    g32 = wp.float32(g_single)
    out_far = int(0)
    out_near = int(0)
    if fill != 0:
        out_far = int(offsets[g] - base)
        out_near = out_far + far_counts[g]
    far = int(0)
    leaves = int(0)
    node = int(0)
    if n == 1:
        node = n - 1  # one particle: the root is its leaf
    while node >= 0:  # depth first, without a stack: each node knows the one after its subtree
        after = int(-1)
        if node >= n - 1:
            j = node - (n - 1)
            if fill != 0:
                entries[out_near + leaves] = j
            leaves += 1
            if j < n - 1:
                after = after_split[j]
        else:
            record = nodes[node]
            after = record.left
            if box_accepts(record, centre, half, h_top, node_h[node], near32, softening, g32):
                if fill != 0:
                    entries[out_far + far] = node
                far += 1
                after = record.after
        node = after
    if fill == 0:
        counts[g] = wp.int64(far + leaves)
        far_counts[g] = far


@wp.kernel
def list_force_kernel(xs: wp.array(dtype=wp.vec3d), ms: wp.array(dtype=wp.float64), hs: wp.array(dtype=wp.float64),
                      index: wp.array(dtype=wp.int32), group_first: wp.array(dtype=wp.int32),
                      first_group: int, offsets: wp.array(dtype=wp.int64), base: wp.int64,
                      far_counts: wp.array(dtype=wp.int32), entries: wp.array(dtype=wp.int32),
                      nodes: wp.array(dtype=WalkNode), quad: wp.array(dtype=far_record), G: wp.float64,
                      softening: int, g_single: wp.float64, cut: wp.vec3d, table: wp.array(dtype=wp.vec2f),
                      accumulate: int, acc: wp.array(dtype=Any), phi: wp.array(dtype=Any)):
    """Acceleration and potential of the sorted particle of lane t mod WALK_GROUP of group
    first_group + t / WALK_GROUP (written at its original index), from its group's list. A block
    is a group: its threads gather WALK_GROUP nodes (or particles) of the list at a time into
    shared memory, and each sums them all. Lanes past the group's end write nothing."""
    t = wp.tid()
    local = t / WALK_GROUP
    g = first_group + local
    begin = group_first[g]
    k = begin + wp.min(t - local * WALK_GROUP, group_first[g + 1] - 1 - begin)
    xk = xs[k]
    hk = wp.float32(hs[k])
    x32 = wp.vec3f(wp.float32(xk[0]), wp.float32(xk[1]), wp.float32(xk[2]))
    a_k = wp.vec3f()  # float32 sums: the pairs' separations are taken in float64 first
    phi_k = wp.float32(0.0)
    G32 = wp.float32(G)
    g32 = wp.float32(g_single)
    start = int(offsets[g] - base)
    middle = start + far_counts[g]
    end = int(offsets[g + 1] - base)
    for chunk in range(start, middle, WALK_GROUP):
        ids = wp.tile_load(entries, shape=WALK_GROUP, offset=chunk, storage="shared")
        records = wp.tile_load_indexed(nodes, indices=ids, shape=(WALK_GROUP,), offset=(0,), axis=0, storage="shared")
        quads = wp.tile_load_indexed(quad, indices=ids, shape=(WALK_GROUP,), offset=(0,), axis=0, storage="shared")
        for s in range(wp.min(int(WALK_GROUP), middle - chunk)):
            a_kn, phi_kn = node_field(records[s], quads[s], x32, G32)
            a_k += a_kn
            phi_k += phi_kn
    for chunk in range(middle, end, WALK_GROUP):
        ids = wp.tile_load(entries, shape=WALK_GROUP, offset=chunk, storage="shared")
        x_near = wp.tile_load_indexed(xs, indices=ids, shape=(WALK_GROUP,), offset=(0,), axis=0, storage="shared")
        m_near = wp.tile_load_indexed(ms, indices=ids, shape=(WALK_GROUP,), offset=(0,), axis=0, storage="shared")
        h_near = wp.tile_load_indexed(hs, indices=ids, shape=(WALK_GROUP,), offset=(0,), axis=0, storage="shared")
        for s in range(wp.min(int(WALK_GROUP), end - chunk)):
            if ids[s] != k:
                a_kj, phi_kj = leaf_field(xk - x_near[s], m_near[s], hk, h_near[s], softening, g32, G32, cut, table)
                a_k += a_kj
                phi_k += phi_kj
    if t - local * WALK_GROUP < group_first[g + 1] - begin:
        write_field(index[k], a_k, phi_k, accumulate, acc, phi)


@wp.kernel
def sorted_of_kernel(index: wp.array(dtype=wp.int32), sorted_of: wp.array(dtype=wp.int32)):
    """The inverse of the tree's order: sorted_of[index[k]] = k."""
    k = wp.tid()
    sorted_of[index[k]] = k


@wp.func
def subtree_field(k: int, xk: wp.vec3d, hk: wp.float64, start: int, end: int, xs: wp.array(dtype=wp.vec3d),
                  ms: wp.array(dtype=wp.float64), hs: wp.array(dtype=wp.float64), n: int,
                  nodes: wp.array(dtype=WalkNode), quad: wp.array(dtype=far_record),
                  node_h: wp.array(dtype=wp.float32), after_split: wp.array(dtype=wp.int32),
                  near: wp.float64, softening: int, g_single: wp.float64, G32: wp.float32, cut: wp.vec3d,
                  table: wp.array(dtype=wp.vec2f)):
    """Sorted particle k's walk of the subtree from node `start` (the nodes before `end`, the node
    after that subtree: -1 for the whole tree), each decision at its own position with the near
    radius from its own h and the node's largest ("Walk, CPU"): its acceleration, potential and
    the nodes and particles it met."""
    x32 = wp.vec3f(wp.float32(xk[0]), wp.float32(xk[1]), wp.float32(xk[2]))
    hk32 = wp.float32(hk)
    g32 = wp.float32(g_single)
    near32 = wp.float32(near)
    a_k = wp.vec3f()
    phi_k = wp.float32(0.0)
    met = int(0)
    node = start
    while node != end:  # depth first, without a stack, as group_list_kernel
        after = int(-1)
        if node >= n - 1:
            j = node - (n - 1)
            if j != k:
                a_kj, phi_kj = leaf_field(xk - xs[j], ms[j], hk32, hs[j], softening, g32, G32, cut, table)
                a_k += a_kj
                phi_k += phi_kj
            met += 1
            if j < n - 1:
                after = after_split[j]
        else:
            record = nodes[node]
            dvec = x32 - record.com
            d2 = wp.dot(dvec, dvec)
            bound = wp.max(record.open, record.reach + near32 * near_h(hk32, node_h[node], softening, g32))
            after = record.left
            if d2 > bound * bound:
                a_kn, phi_kn = node_field(record, quad[node], x32, G32)
                a_k += a_kn
                phi_k += phi_kn
                met += 1
                after = record.after
        node = after
    return a_k, phi_k, met


@wp.kernel
def particle_walk_kernel(xs: wp.array(dtype=wp.vec3d), ms: wp.array(dtype=wp.float64),
                         hs: wp.array(dtype=wp.float64), index: wp.array(dtype=wp.int32), n: int,
                         nodes: wp.array(dtype=WalkNode), quad: wp.array(dtype=far_record),
                         node_h: wp.array(dtype=wp.float32), after_split: wp.array(dtype=wp.int32),
                         near: wp.float64, softening: int, g_single: wp.float64, G: wp.float64, cut: wp.vec3d,
                         table: wp.array(dtype=wp.vec2f), accumulate: int, acc: wp.array(dtype=Any),
                         phi: wp.array(dtype=Any), counts: wp.array(dtype=wp.int32), sorted_of: wp.array(dtype=wp.int32),
                         receivers: wp.array(dtype=wp.int32)):
    """The walk for one thread of a CPU (module docstring, "Walk, CPU"): sorted particle k walks
    the tree alone and sums as it goes, each decision taken at its own position, with the near
    radius from its own h and the node's largest. Thread t walks for particle receivers[t] where
    that list is given (individual time steps; sorted_of: a particle's place in the tree's order),
    else for sorted particle t."""
    k = wp.tid()
    if receivers.shape[0] > 0:
        k = sorted_of[receivers[k]]
    root = int(0)
    if n == 1:
        root = n - 1  # one particle: the root is its leaf
    a_k, phi_k, met = subtree_field(k, xs[k], hs[k], root, -1, xs, ms, hs, n, nodes, quad, node_h, after_split,
                                    near, softening, g_single, wp.float32(G), cut, table)
    counts[k] = met
    write_field(index[k], a_k, phi_k, accumulate, acc, phi)


taylor_record = wp.types.vector(length=20, dtype=wp.float32)  # phi, its gradient (3), second (6), third (10) derivatives


@wp.func
def node_taylor(record: WalkNode, q: far_record, c: wp.vec3f, G: wp.float32):
    """An accepted node's potential at c and its derivatives there to the third (the cell walk's
    expansion; module docstring): phi; d_a phi; d_ab phi as (xx, yy, zz, xy, xz, yz); d_abc phi
    as (xxx, yyy, zzz, xxy, xxz, xyy, yyz, xzz, yzz, xyz), the monopole's to the third, the
    quadrupole's to the second."""
    x = c - record.com
    r2 = wp.dot(x, x)
    inv = wp.float32(1.0) / wp.sqrt(r2)
    inv2 = inv * inv
    gm3 = G * record.mass * inv * inv2  # G M / r^3
    g5 = G * inv * inv2 * inv2  # G / r^5
    qx = quadrupole_dot(q, x)
    s = wp.dot(x, qx)
    s7 = wp.float32(2.5) * s * g5 * inv2  # (5/2) G s / r^7
    grad = gm3 * x - g5 * qx + s7 * x
    # second: G M (delta/r^3 - 3 x x/r^5) - G Q/r^5 + 5 G (q x + x q)/r^7 + (5/2) G s delta/r^7 - (35/2) G s x x/r^9
    m5 = wp.float32(3.0) * gm3 * inv2
    q7 = wp.float32(5.0) * g5 * inv2
    xx9 = wp.float32(7.0) * s7 * inv2 + m5
    diag = gm3 + s7
    # third (monopole): -3 G M (delta x + ...)/r^5 + 15 G M x x x/r^7
    a = -m5
    b = wp.float32(5.0) * m5 * inv2
    t = taylor_record()
    t[0] = -G * record.mass * inv - wp.float32(0.5) * s * g5
    t[1] = grad[0]
    t[2] = grad[1]
    t[3] = grad[2]
    t[4] = diag - xx9 * x[0] * x[0] - g5 * q[0] + wp.float32(2.0) * q7 * qx[0] * x[0]
    t[5] = diag - xx9 * x[1] * x[1] - g5 * q[1] + wp.float32(2.0) * q7 * qx[1] * x[1]
    t[6] = diag - xx9 * x[2] * x[2] - g5 * q[2] + wp.float32(2.0) * q7 * qx[2] * x[2]
    t[7] = -xx9 * x[0] * x[1] - g5 * q[3] + q7 * (qx[0] * x[1] + qx[1] * x[0])
    t[8] = -xx9 * x[0] * x[2] - g5 * q[4] + q7 * (qx[0] * x[2] + qx[2] * x[0])
    t[9] = -xx9 * x[1] * x[2] - g5 * q[5] + q7 * (qx[1] * x[2] + qx[2] * x[1])
    t[10] = x[0] * (wp.float32(3.0) * a + b * x[0] * x[0])
    t[11] = x[1] * (wp.float32(3.0) * a + b * x[1] * x[1])
    t[12] = x[2] * (wp.float32(3.0) * a + b * x[2] * x[2])
    t[13] = x[1] * (a + b * x[0] * x[0])
    t[14] = x[2] * (a + b * x[0] * x[0])
    t[15] = x[0] * (a + b * x[1] * x[1])
    t[16] = x[2] * (a + b * x[1] * x[1])
    t[17] = x[0] * (a + b * x[2] * x[2])
    t[18] = x[1] * (a + b * x[2] * x[2])
    t[19] = b * x[0] * x[1] * x[2]
    return t


@wp.func
def taylor_field(t: taylor_record, e: wp.vec3f):
    """The expansion's acceleration -grad phi and potential phi at offset e from its centre."""
    ex = e[0]
    ey = e[1]
    ez = e[2]
    half = wp.float32(0.5)
    hx = half * (t[10] * ex * ex + t[15] * ey * ey + t[17] * ez * ez) + t[13] * ex * ey + t[14] * ex * ez + t[19] * ey * ez
    hy = half * (t[13] * ex * ex + t[11] * ey * ey + t[18] * ez * ez) + t[15] * ex * ey + t[19] * ex * ez + t[16] * ey * ez
    hz = half * (t[14] * ex * ex + t[16] * ey * ey + t[12] * ez * ez) + t[19] * ex * ey + t[17] * ex * ez + t[18] * ey * ez
    gx = t[1] + t[4] * ex + t[7] * ey + t[8] * ez
    gy = t[2] + t[7] * ex + t[5] * ey + t[9] * ez
    gz = t[3] + t[8] * ex + t[9] * ey + t[6] * ez
    second = half * (t[4] * ex * ex + t[5] * ey * ey + t[6] * ez * ez) + t[7] * ex * ey + t[8] * ex * ez + t[9] * ey * ez
    third = (hx * ex + hy * ey + hz * ez) / wp.float32(3.0)
    phi = t[0] + t[1] * ex + t[2] * ey + t[3] * ez + second + third
    return -wp.vec3f(gx + hx, gy + hy, gz + hz), phi


@wp.kernel
def cell_walk_kernel(xs: wp.array(dtype=wp.vec3d), ms: wp.array(dtype=wp.float64), hs: wp.array(dtype=wp.float64),
                     index: wp.array(dtype=wp.int32), n: int, boxes: wp.array(dtype=node_record),
                     group_first: wp.array(dtype=wp.int32), nodes: wp.array(dtype=WalkNode),
                     quad: wp.array(dtype=far_record), node_h: wp.array(dtype=wp.float32),
                     after_split: wp.array(dtype=wp.int32), near: wp.float64, softening: int,
                     g_single: wp.float64, G: wp.float64, cut: wp.vec3d, table: wp.array(dtype=wp.vec2f),
                     ratio: wp.float32, handover: wp.float32,
                     accumulate: int, acc: wp.array(dtype=Any), phi: wp.array(dtype=Any),
                     near_acc: wp.array(dtype=wp.vec3f), near_phi: wp.array(dtype=wp.float32),
                     counts: wp.array(dtype=wp.int32), receivers: wp.array(dtype=wp.int32)):
    """The cell walk for one thread of a CPU (module docstring, "Walk, CPU"), group receivers[t]
    (or t): the group's box walks the tree; a node it accepts, whose distance from the box's centre
    is at least its radius / `ratio`, goes into the expansion about that centre; one it does not, of
    radius handover times the box's or less (or a leaf), each particle of the group walks itself
    (subtree_field, into near_acc, near_phi by sorted particle); larger ones it opens."""
    g = wp.tid()
    if receivers.shape[0] > 0:
        g = receivers[g]
    box = boxes[g]
    first = group_first[g]
    last = group_first[g + 1]
    centre = wp.vec3f(wp.float32(box[0]), wp.float32(box[1]), wp.float32(box[2]))
    half = wp.vec3f(wp.float32(box[3]), wp.float32(box[4]), wp.float32(box[5]))
    radius2 = wp.dot(half, half)
    small = handover * handover * radius2
    h_top = wp.float32(box[6])
    near32 = wp.float32(near)
    g32 = wp.float32(g_single)
    G32 = wp.float32(G)
    for k in range(first, last):
        near_acc[k] = wp.vec3f()
        near_phi[k] = wp.float32(0.0)
        counts[k] = 0
    expansion = taylor_record()
    far = int(0)
    node = int(0)
    if n == 1:
        node = n - 1
    while node >= 0:
        after = int(-1)
        hand = int(0)
        if node >= n - 1:
            hand = 1
            j = node - (n - 1)
            if j < n - 1:
                after = after_split[j]
        else:
            record = nodes[node]
            x = centre - record.com
            after = record.left
            if (box_accepts(record, centre, half, h_top, node_h[node], near32, softening, g32)
                    and radius2 < ratio * ratio * wp.dot(x, x)):
                expansion = expansion + node_taylor(record, quad[node], centre, G32)
                far += 1
                after = record.after
            elif record.reach * record.reach <= small:
                hand = 1
                after = record.after
        if hand != 0:
            for k in range(first, last):
                a_k, phi_k, met = subtree_field(k, xs[k], hs[k], node, after, xs, ms, hs, n, nodes, quad, node_h,
                                                after_split, near, softening, g_single, G32, cut, table)
                near_acc[k] = near_acc[k] + a_k
                near_phi[k] = near_phi[k] + phi_k
                counts[k] = counts[k] + met
        node = after
    for k in range(first, last):
        xk = xs[k]
        e = wp.vec3f(wp.float32(xk[0]), wp.float32(xk[1]), wp.float32(xk[2])) - centre
        a_far, phi_far = taylor_field(expansion, e)
        counts[k] = counts[k] + far
        write_field(index[k], a_far + near_acc[k], phi_far + near_phi[k], accumulate, acc, phi)


@wp.kernel
def essential_nodes_kernel(ids: wp.array(dtype=wp.int32), nodes: wp.array(dtype=WalkNode),
                           quad: wp.array(dtype=far_record), centre: wp.vec3d, com: wp.array(dtype=wp.vec3d),
                           mass: wp.array(dtype=wp.float64), moments: wp.array(dtype=far_record)):
    """The listed nodes' centres of mass (from the origin, no longer the tree's centre), masses
    and quadrupoles, for another rank (GravityTree.essential)."""
    t = wp.tid()
    node = nodes[ids[t]]
    com[t] = wp.vec3d(wp.float64(node.com[0]), wp.float64(node.com[1]), wp.float64(node.com[2])) + centre
    mass[t] = wp.float64(node.mass)
    moments[t] = quad[ids[t]]


@wp.kernel
def essential_field_kernel(x: wp.array(dtype=Any), h: wp.array(dtype=Any), origin: wp.vec3d,
                           com: wp.array(dtype=wp.vec3d), mass: wp.array(dtype=wp.float64),
                           moments: wp.array(dtype=far_record), xs: wp.array(dtype=wp.vec3d),
                           ms: wp.array(dtype=wp.float64), hs: wp.array(dtype=wp.float64), G: wp.float64,
                           softening: int, g_single: wp.float64, cut: wp.vec3d, table: wp.array(dtype=wp.vec2f),
                           acc: wp.array(dtype=Any), phi: wp.array(dtype=Any)):
    """Particle k's acceleration and potential from another rank's essential tree (its accepted
    nodes, then its leaves' particles: the fields of the walks, node_field and leaf_field), added
    to acc[k] and phi[k]; node distances taken in float32 from `origin` (a point near the receivers)."""
    k = wp.tid()
    xk = wp.vec3d(wp.float64(x[k][0]), wp.float64(x[k][1]), wp.float64(x[k][2]))
    near = xk - origin
    x32 = wp.vec3f(wp.float32(near[0]), wp.float32(near[1]), wp.float32(near[2]))
    G32 = wp.float32(G)
    a_k = wp.vec3f()
    phi_k = wp.float32(0.0)
    for i in range(com.shape[0]):
        record = WalkNode()
        d = com[i] - origin
        record.com = wp.vec3f(wp.float32(d[0]), wp.float32(d[1]), wp.float32(d[2]))
        record.mass = wp.float32(mass[i])
        a_n, phi_n = node_field(record, moments[i], x32, G32)
        a_k += a_n
        phi_k += phi_n
    hk = wp.float32(h[k])
    for j in range(xs.shape[0]):
        a_kj, phi_kj = leaf_field(xk - xs[j], ms[j], hk, hs[j], softening, wp.float32(g_single), G32, cut, table)
        a_k += a_kj
        phi_k += phi_kj
    out = acc[k]
    acc[k] = out + type(out)(type(out[0])(a_k[0]), type(out[0])(a_k[1]), type(out[0])(a_k[2]))
    phi[k] = phi[k] + type(phi[k])(phi_k)


def essential_field(x, h, essential: dict, acceleration, potential, G: float, softening: str, h_single: float,
                    kernel=None) -> None:
    """Add the field of another rank's essential tree (GravityTree.essential's dict) to the
    acceleration and potential of the particles at x with smoothing lengths h (Warp arrays)."""
    if len(x) == 0 or len(essential["com"]) + len(essential["position"]) == 0:
        return
    dev = x.device
    as_array = lambda values, dtype: wp.array(values, dtype=dtype, device=dev)
    origin = wp.vec3d(*np.asarray(x.numpy(), dtype=np.float64).mean(axis=0))
    launch(essential_field_kernel, dim=len(x), device=dev,
           inputs=[x, h, origin, as_array(essential["com"], wp.vec3d), as_array(essential["mass"], wp.float64),
                   as_array(essential["moments"], far_record), as_array(essential["position"], wp.vec3d),
                   as_array(essential["particle_mass"], wp.float64), as_array(essential["particle_h"], wp.float64),
                   wp.float64(G), SOFTENINGS[softening].id, wp.float64(1.0 / h_single if softening == "single" else 0.0),
                   kernel_cut(softening, kernel), no_table(dev), acceleration, potential])


class GravityTree:
    """Barnes-Hut gravity for one Particles set: build() then walk() each evaluation.

    walk: "group" (the lists of groups, made for a GPU) or "particle" (one thread a particle, made
    for the CPU); None chooses by the device, "particle" on the CPU."""

    WALKS = ("group", "particle", "cell")

    def __init__(self, particles, theta: float = 0.5, walk: str | None = None):
        self.particles = particles
        self.theta = theta
        n, dev = particles.count, particles.device
        if walk is None:
            walk = "group" if wp.get_device(dev).is_cuda else "cell"
        if walk not in self.WALKS:
            raise ValueError(f"tree walk {walk!r} is unknown; allowed: {', '.join(self.WALKS)}")
        self.walk_kind = walk
        self.keys = wp.zeros(2 * n, dtype=wp.uint64, device=dev)
        self.index = wp.zeros(2 * n, dtype=wp.int32, device=dev)
        internal = max(n - 1, 1)
        self.left = wp.zeros(internal, dtype=wp.int32, device=dev)
        self.right = wp.zeros(internal, dtype=wp.int32, device=dev)
        self.first = wp.zeros(internal, dtype=wp.int32, device=dev)
        self.last = wp.zeros(internal, dtype=wp.int32, device=dev)
        self.nodes = wp.zeros(internal, dtype=WalkNode, device=dev)
        self.quad = wp.zeros(internal, dtype=far_record, device=dev)
        self.after_split = wp.zeros(internal, dtype=wp.int32, device=dev)
        self.parent = wp.zeros(internal + n, dtype=wp.int32, device=dev)  # of internal nodes, then of leaves
        self.node_h = wp.zeros(internal, dtype=wp.float32, device=dev)
        self.xs = wp.zeros(n, dtype=wp.vec3d, device=dev)
        self.ms = wp.zeros(n, dtype=wp.float64, device=dev)
        self.hs = wp.zeros(n, dtype=wp.float64, device=dev)
        self.part = wp.zeros(n, dtype=wp.float64, device=dev)
        self.prefix = wp.zeros((10, n), dtype=wp.float64, device=dev)
        self.group_start = wp.zeros(n, dtype=wp.int32, device=dev)
        self.group_offset = wp.zeros(n, dtype=wp.int32, device=dev)
        self.group_first = wp.zeros(n + 1, dtype=wp.int32, device=dev)
        self.groups = 0
        self.boxes = wp.zeros(0, dtype=node_record, device=dev)
        self.counts = wp.zeros(0, dtype=wp.int64, device=dev)
        self.far_counts = wp.zeros(0, dtype=wp.int32, device=dev)
        self.offsets = wp.zeros(1, dtype=wp.int64, device=dev)
        self.entries = wp.zeros(1, dtype=wp.int32, device=dev)
        own_walks = walk != "group"  # each particle (or a cell's) walks: counts by particle
        self.particle_counts = wp.zeros(n if own_walks else 0, dtype=wp.int32, device=dev)
        self.sorted_of = wp.zeros(n if walk == "particle" else 0, dtype=wp.int32, device=dev)
        self.near_acc = wp.zeros(n if walk == "cell" else 0, dtype=wp.vec3f, device=dev)
        self.near_phi = wp.zeros(n if walk == "cell" else 0, dtype=wp.float32, device=dev)
        self._table, self._table_key = None, None  # the pair table (pair_table) and the kernel cut it is for

    def build(self) -> None:
        p = self.particles
        n, dev = p.count, p.device
        lo, hi, box = morton_sort(p.position, n, self.keys, self.index)
        self.centre = wp.vec3d(*(0.5 * (lo + hi)))
        corner = wp.vec3d(*(lo - 0.5 * (lo + hi)))  # the bounding cube's lowest corner, from its centre
        if n > 1:
            launch(radix_tree_kernel, dim=n - 1, device=dev,
                   inputs=[self.keys, n, self.left, self.right, self.first, self.last, self.after_split,
                           self.parent])
        launch(sorted_copy_kernel, dim=n, device=dev,
               inputs=[p.position, p.mass, p.smoothing_length, self.index, self.centre, self.xs, self.ms, self.hs])
        for row in range(10):  # one moment at a time through one scratch row
            launch(moment_kernel, dim=n, device=dev, inputs=[self.xs, self.ms, row, self.part])
            wp.utils.array_scan(self.part, self.prefix[row], inclusive=True)
        if n > 1:
            launch(node_moments_kernel, dim=n - 1, device=dev,
                   inputs=[self.prefix, self.first, self.last, self.left, self.keys, wp.float64(box), corner,
                           wp.float64(self.theta), self.after_split, n, self.nodes, self.quad])
            self.node_h.zero_()
            launch(node_h_kernel, dim=n, device=dev, inputs=[self.hs, self.parent, n, self.node_h])
        if self.walk_kind != "particle":
            self._find_groups(int(WALK_GROUP) if self.walk_kind == "group" else CELL_GROUP)
        else:
            launch(sorted_of_kernel, dim=n, device=dev, inputs=[self.index, self.sorted_of])

    def _find_groups(self, size: int) -> None:
        """The walk groups of at most `size` particles (group_start_kernel) in sorted order, with
        their boxes; one read back."""
        n, dev = self.particles.count, self.particles.device
        self.group_start.zero_()
        self.group_start[0:1].fill_(1)
        if n > 1:
            launch(group_start_kernel, dim=n - 1, device=dev,
                   inputs=[n, self.left, self.right, self.first, self.last, size, self.group_start])
        wp.utils.array_scan(self.group_start, self.group_offset, inclusive=True)
        self.groups = int(self.group_offset[n - 1:n].numpy()[0])
        if len(self.boxes) < self.groups:
            self.boxes = wp.zeros(self.groups + self.groups // 8, dtype=node_record, device=dev)
        launch(group_box_kernel, dim=n, device=dev,
               inputs=[self.xs, self.hs, n, self.group_start, self.group_offset, self.group_first, self.boxes])

    def walk(self, acceleration, G: float, softening: str, h: float | None, accumulate: bool = True,
             potential=None, kernel=None, receivers=None) -> None:
        """Add (or write) the tree's gravity to `acceleration`; fill `potential` (pairs j != k) if given.

        Each group's interaction list is counted by one walk, then written by a second and summed,
        in batches of groups whose lists fit LIST_ENTRIES N entries, at least LIST_ENTRIES_LEAST and
        at most LIST_ENTRIES_MOST (one read back: the offsets). A batch's writing walk runs one
        thread a group, each a long chain of dependent reads: the fewer the batches, the more walks
        in flight at once (tools/BENCH_NOTES.md: a condensed Evrard sphere of 1e4 particles needed
        six batches of 32 N entries). The particle walk sums as it walks (nothing read back), for every
        particle or for the particles `receivers` lists (int32 indices: the particle walk only)."""
        p = self.particles
        if softening == "single" and (h is None or not h > 0.0):
            raise ValueError("softening 'single' needs the smoothing length h > 0")
        if receivers is not None and self.walk_kind != "particle":
            raise ValueError("a list of receivers needs the tree walk 'particle'")
        n, dev, groups = p.count, p.device, self.groups
        phi = potential if potential is not None else wp.empty(0, dtype=p.scalar, device=dev)
        cut = kernel_cut(softening, kernel)
        if self.walk_kind == "particle":
            launch_receivers(particle_walk_kernel, n, receivers, device=dev,
                             inputs=[self.xs, self.ms, self.hs, self.index, n, self.nodes, self.quad, self.node_h,
                                     self.after_split, wp.float64(near_lengths(softening, cut)), SOFTENINGS[softening].id,
                                     wp.float64(1.0 / h if softening == "single" else 0.0), wp.float64(G), cut,
                                     self.pair_table(cut), int(accumulate), acceleration, phi, self.particle_counts,
                                     self.sorted_of])
            return
        if self.walk_kind == "cell":
            launch_receivers(cell_walk_kernel, groups, None, device=dev,
                             inputs=[self.xs, self.ms, self.hs, self.index, n, self.boxes, self.group_first, self.nodes,
                                     self.quad, self.node_h, self.after_split, wp.float64(near_lengths(softening, cut)),
                                     SOFTENINGS[softening].id, wp.float64(1.0 / h if softening == "single" else 0.0),
                                     wp.float64(G), cut, self.pair_table(cut), wp.float32(CELL_RATIO),
                                     wp.float32(CELL_HANDOVER),
                                     int(accumulate), acceleration, phi, self.near_acc, self.near_phi,
                                     self.particle_counts], smallest=CELL_SPLIT_SMALLEST)
            return
        g_single = wp.float64(1.0 / h if softening == "single" else 0.0)
        walk_inputs = [n, self.boxes, self.nodes, self.node_h, self.after_split,
                       wp.float64(near_lengths(softening, cut)), SOFTENINGS[softening].id, g_single]
        if len(self.counts) < groups:
            self.counts = wp.zeros(len(self.boxes), dtype=wp.int64, device=dev)
            self.far_counts = wp.zeros(len(self.boxes), dtype=wp.int32, device=dev)
            self.offsets = wp.zeros(len(self.boxes) + 1, dtype=wp.int64, device=dev)
        launch(group_list_kernel, dim=groups, device=dev,
               inputs=walk_inputs + [0, self.offsets, wp.int64(0), 0, self.counts, self.far_counts, self.entries])
        wp.utils.array_scan(self.counts[:groups], self.offsets[1:groups + 1], inclusive=True)
        offsets = self.offsets[:groups + 1].numpy()
        for g0, g1 in list_batches(offsets, self.list_capacity()):
            base = int(offsets[g0])
            if len(self.entries) < offsets[g1] - base:
                self.entries = wp.zeros(int(offsets[g1] - base), dtype=wp.int32, device=dev)
            launch(group_list_kernel, dim=g1 - g0, device=dev,
                   inputs=walk_inputs + [g0, self.offsets, wp.int64(base), 1, self.counts, self.far_counts, self.entries])
            launch(list_force_kernel, dim=(g1 - g0) * int(WALK_GROUP), block_dim=int(WALK_GROUP), device=dev,
                   inputs=[self.xs, self.ms, self.hs, self.index, self.group_first, g0, self.offsets, wp.int64(base),
                           self.far_counts, self.entries, self.nodes, self.quad, wp.float64(G),
                           SOFTENINGS[softening].id, g_single, cut, no_table(dev), int(accumulate), acceleration, phi])

    def pair_table(self, cut: wp.vec3d):
        """The kernel softening's pair table for the walks by particle (pair_table_kernel; made once
        per kernel cut), on the CPU, where it is faster than the pair's erf and exp (tools/BENCH_NOTES.md);
        empty (the pair evaluated) on a GPU and for the other softenings."""
        dev = self.particles.device
        if cut[0] == 0.0 or wp.get_device(dev).is_cuda:
            return no_table(dev)
        key = (float(cut[0]), float(cut[1]), float(cut[2]))
        if self._table_key != key:
            self._table = wp.zeros(PAIR_TABLE + 1, dtype=wp.vec2f, device=dev)
            launch(pair_table_kernel, dim=PAIR_TABLE + 1, device=dev, inputs=[cut, self._table])
            self._table_key = key
        return self._table

    def essential(self, lower, upper, h_top: float, h: float | None, softening: str, kernel=None) -> dict:
        """This tree's part that every point of the box [lower, upper] needs (its locally essential
        tree, for another rank whose particles' largest h is h_top): the nodes the group walk's test
        accepts for the whole box, as centre of mass, mass and quadrupole, and the particles of the
        leaves it reaches, as position, mass and h (numpy, positions from the origin). h: the
        softening 'single''s h, as in walk()."""
        p = self.particles
        n, dev = p.count, p.device
        centre = np.array([float(c) for c in self.centre])
        lower, upper = np.asarray(lower, dtype=np.float64) - centre, np.asarray(upper, dtype=np.float64) - centre
        box = np.concatenate([0.5 * (lower + upper), 0.5 * (upper - lower), [h_top, 0.0]])
        cut = kernel_cut(softening, kernel)
        counts = wp.zeros(1, dtype=wp.int64, device=dev)
        far_counts = wp.zeros(1, dtype=wp.int32, device=dev)
        offsets = wp.zeros(2, dtype=wp.int64, device=dev)
        inputs = [n, wp.array([box], dtype=node_record, device=dev), self.nodes, self.node_h, self.after_split,
                  wp.float64(near_lengths(softening, cut)), SOFTENINGS[softening].id,
                  wp.float64(1.0 / h if softening == "single" else 0.0), 0, offsets, wp.int64(0)]
        launch(group_list_kernel, dim=1, device=dev, inputs=[*inputs, 0, counts, far_counts, wp.zeros(1, dtype=wp.int32, device=dev)])
        total, far = int(counts.numpy()[0]), int(far_counts.numpy()[0])
        entries = wp.zeros(max(total, 1), dtype=wp.int32, device=dev)
        launch(group_list_kernel, dim=1, device=dev, inputs=[*inputs, 1, counts, far_counts, entries])
        ids = entries.numpy()[:total]
        com = wp.zeros(far, dtype=wp.vec3d, device=dev)
        mass = wp.zeros(far, dtype=wp.float64, device=dev)
        moments = wp.zeros(far, dtype=far_record, device=dev)
        if far:
            launch(essential_nodes_kernel, dim=far, device=dev,
                   inputs=[entries, self.nodes, self.quad, self.centre, com, mass, moments])
        leaves = ids[far:]
        return {"com": com.numpy(), "mass": mass.numpy(), "moments": moments.numpy(),
                "position": self.xs.numpy()[leaves] + centre, "particle_mass": self.ms.numpy()[leaves],
                "particle_h": self.hs.numpy()[leaves]}

    def bytes(self) -> int:
        """Device memory the tree's arrays hold (build and walk scratch included)."""
        return sum(v.size * wp.types.type_size_in_bytes(v.dtype) for v in vars(self).values()
                   if isinstance(v, wp.array))

    def list_capacity(self) -> int:
        """The interaction-list entries the group walk writes and sums in one batch (walk)."""
        return min(max(int(LIST_ENTRIES * self.particles.count), LIST_ENTRIES_LEAST), LIST_ENTRIES_MOST)

    def interactions_per_particle(self) -> float:
        """The nodes and particles each particle met in the last walk, averaged over the particles
        (its group's list length, or its own walk's; reads the counts back)."""
        if self.walk_kind != "group":
            return float(self.particle_counts.numpy().mean())
        counts = self.counts.numpy()[: self.groups]
        sizes = np.diff(self.group_first.numpy()[: self.groups + 1])
        return float((counts * sizes).sum() / self.particles.count)


_NO_TABLE = {}


def no_table(device) -> wp.array:
    """The empty pair table: leaf_field evaluates the kernel softening's pair."""
    key = str(device)
    if key not in _NO_TABLE:
        _NO_TABLE[key] = wp.empty(0, dtype=wp.vec2f, device=device)
    return _NO_TABLE[key]


def list_batches(offsets: np.ndarray, capacity: int):
    """Ranges [g0, g1) of groups whose lists (offsets: their exclusive prefix sums, one past the
    last) hold at most `capacity` entries together; a group with more goes alone."""
    g0, groups = 0, len(offsets) - 1
    while g0 < groups:
        g1 = int(np.searchsorted(offsets, offsets[g0] + capacity, side="right")) - 1
        g1 = min(max(g1, g0 + 1), groups)
        yield g0, g1
        g0 = g1
