"""The Barnes-Hut tree against the direct sum on the same particles (on the session's device)."""

import numpy as np
import pytest
import warp as wp

from warpsph.physics.gravity import compute_gravity
from warpsph.physics import gravity, tree_gravity
from warpsph.physics.tree_gravity import GravityTree
from warpsph.config import resolve
from warpsph.kernels import kernel_spec
from warpsph.simulation import Simulation
from warpsph.state import Particles

from conftest import device, on_cuda, tolerance


def cloud(n, seed=1, h=0.05):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3)) * np.array([1.0, 0.7, 0.5])
    return Particles(x, None, rng.uniform(0.5, 1.5, n) / n, rng.uniform(0.5, 1.5, n) * h, device=device())


KERNEL = kernel_spec("gaussian", 3)  # for softening = "kernel"


def field(p, softening, theta=None, walk=None):
    acc, phi = wp.zeros_like(p.acceleration), wp.zeros_like(p.mass)
    h = float(np.max(p.smoothing_length.numpy()))
    if theta is None:
        compute_gravity(p, acc, 1.0, softening, h=h, accumulate=False, potential=phi, include_self=False,
                        kernel=KERNEL)
    else:
        tree = GravityTree(p, theta, walk)
        tree.build()
        tree.walk(acc, 1.0, softening, h, accumulate=False, potential=phi, kernel=KERNEL)
    return acc.numpy(), phi.numpy()


@pytest.fixture(scope="module")
def particles():
    return cloud(3001)  # not a power of two


WALKS = ["group", "particle", "cell"]


@pytest.mark.parametrize("walk", WALKS)
@pytest.mark.parametrize("softening", ["single", "per_particle", "kernel"])
def test_tree_force_errors_against_the_direct_sum(particles, softening, walk):
    """Median relative force error below 1e-3 at theta = 0.5 (the target of issue 6), smaller at
    theta = 0.3; the quadrupole makes the error scale roughly as theta^4 (2^-4 from 0.5 to 0.3 is
    ~0.13; we ask for a factor 2). Both walks, on any device."""
    a_ref, phi_ref = field(particles, softening)
    errors = {}
    for theta in (0.3, 0.5):
        a, phi = field(particles, softening, theta, walk)
        err = np.linalg.norm(a - a_ref, axis=1) / np.linalg.norm(a_ref, axis=1)
        errors[theta] = np.median(err)
        assert np.median(np.abs(phi / phi_ref - 1)) < 1e-4
    assert errors[0.5] < 1e-3
    assert errors[0.3] < 0.5 * errors[0.5]


@pytest.mark.parametrize("walk", WALKS)
def test_tree_with_coincident_particles_and_tiny_sets(walk):
    """Equal Morton keys (particles on top of each other) and N = 1, 2: the direct sum (exact for
    N <= 2, where every interaction is a leaf; for N = 5 the distant particle takes the other four
    as one node, to the quadrupole's accuracy ~(s/d)^3 ~ 1e-3)."""
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.3, 0.2, -0.1], [5.0, 5.0, 5.0]])
    for n in (1, 2, 5):
        p = Particles(x[:n], None, np.ones(n), np.full(n, 0.1), device=device())
        a_ref, _ = field(p, "single")
        a, _ = field(p, "single", 0.5, walk)
        np.testing.assert_allclose(a, a_ref, rtol=1e-12 if n <= 2 else 1e-3, atol=1e-14)


@pytest.mark.parametrize("walk", WALKS)
def test_both_walks_follow_the_direct_sum_on_the_evrard_sphere(walk):
    """The Evrard sphere of 4000 particles (rho ~ 1/r, h = 0.8 (m/rho)^(1/3), the kernel softening),
    theta = 0.5: each walk's force error against the direct sum within the target of issue 6
    (median below 1e-3) and its 99th percentile below 1.5e-3, twice the larger measured on the CPU.
    Measured, median and 99th percentile: group walk 6.7e-5 and 2.5e-4; particle walk (each
    decision at the particle's own position, so more nodes accepted) 2.5e-4 and 7.3e-4; cell walk
    (the CPU's: the particle walk's decisions near a group, its expansion beyond) 2.5e-4 and 7.4e-4."""
    from warpsph.scenes.evrard_sphere import build

    initial = build({"mass": 1.0, "radius": 1.0, "u_factor": 0.05, "n_particles": 4000},
                    {"eos": {"type": "adiabatic"}, "sph": {"dimension": 3}, "smoothing_length": {"eta": 0.8}})
    p = Particles(initial["position"], None, initial["mass"], initial["smoothing_length"], device=device())
    a_ref, _ = field(p, "kernel")
    a, _ = field(p, "kernel", 0.5, walk)
    err = np.linalg.norm(a - a_ref, axis=1) / np.linalg.norm(a_ref, axis=1)
    assert np.median(err) < 1e-3
    assert np.percentile(err, 99) < 1.5e-3


def test_the_walk_is_chosen_by_device():
    """The cell walk on the CPU, the group walk on a GPU; an unknown walk is refused by name."""
    p = cloud(10)
    assert GravityTree(p).walk_kind == ("group" if on_cuda() else "cell")
    with pytest.raises(ValueError, match="tree walk 'stack' is unknown; allowed: group, particle, cell"):
        GravityTree(p, 0.5, "stack")


def test_walk_groups_cover_every_particle_once(particles):
    """The walk groups are consecutive runs of the sorted particles, 1 to WALK_GROUP long, that
    cover all of them; each group's box holds its particles."""
    from warpsph.physics.tree_gravity import WALK_GROUP

    tree = GravityTree(particles, 0.5, "group")
    tree.build()
    first = tree.group_first.numpy()[: tree.groups + 1]
    sizes = np.diff(first)
    assert first[0] == 0 and first[-1] == particles.count
    assert sizes.min() >= 1 and sizes.max() <= WALK_GROUP
    assert sizes.mean() > 4  # groups, not single particles
    xs, boxes = tree.xs.numpy(), tree.boxes.numpy()[: tree.groups]
    g = np.repeat(np.arange(tree.groups), sizes)
    assert np.all(np.abs(xs - boxes[g, :3]) <= boxes[g, 3:6] * (1 + 1e-12) + 1e-15)


def test_each_node_skips_to_the_node_after_its_subtree(particles):
    """The stackless walk's links: for every internal node, its record's left child and the node that
    follows its subtree in depth-first order, against a depth-first order found with a stack."""
    tree = GravityTree(particles, 0.5)
    tree.build()
    n = particles.count
    left, right, nodes = tree.left.numpy(), tree.right.numpy(), tree.nodes.numpy()
    order, stack = [], [0]
    while stack:
        node = stack.pop()
        order.append(node)
        if node < n - 1:
            stack += [right[node], left[node]]  # left first
    assert sorted(order) == list(range(2 * n - 1))
    position = {node: k for k, node in enumerate(order)}
    size = {}
    for node in reversed(order):
        size[node] = 1 if node >= n - 1 else 1 + size[left[node]] + size[right[node]]
    for node in range(n - 1):
        following = position[node] + size[node]
        assert nodes[node]["left"] == left[node]
        assert nodes[node]["after"] == (order[following] if following < len(order) else -1)


def test_walk_in_batches_of_groups_gives_the_same_field(particles, monkeypatch):
    """Interaction lists summed a few groups at a time (a capacity far below the total, so that
    many batches are walked, and below the longest lists, which then go alone) give the field of
    one batch bit for bit: each particle's list and its order do not depend on the batching."""
    whole = field(particles, "per_particle", 0.5, "group")
    monkeypatch.setattr(tree_gravity, "LIST_ENTRIES", 0.5)  # 1500 entries a batch; lists: 217 to 2020
    monkeypatch.setattr(tree_gravity, "LIST_ENTRIES_LEAST", 0)
    batches = list(tree_gravity.list_batches(np.array([0, 5, 400, 500, 650, 1000]), 300))
    assert batches == [(0, 1), (1, 2), (2, 4), (4, 5)]
    batched = field(particles, "per_particle", 0.5, "group")
    for w, b in zip(whole, batched):
        np.testing.assert_array_equal(w, b)


def test_two_distant_clusters_meet_each_other_as_one_node():
    """Two clusters of 40 particles 100 apart, each well under WALK_GROUP and 0.01 across: each is
    one walk group, which opens its own node down to its 40 particles and takes the other cluster
    whole, as one node: 41 interactions a particle. Cluster A's particles are light (1e-15), so
    their field is cluster B's node: it must match the direct sum to the quadrupole's truncation,
    (s/d)^3 ~ 1e-11, and float32 rounding of the node's terms (~1e-7; on CUDA fast math's, the
    tree's module setting fast_math: conftest.tolerance); A's own pull on itself is ~1e-12 of
    it."""
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.uniform(0.0, 0.01, (40, 3)), rng.uniform(0.0, 0.01, (40, 3)) + [100.0, 0.0, 0.0]])
    m = np.concatenate([np.full(40, 1e-15), np.full(40, 1.0)])
    p = Particles(x, None, m, np.full(80, 1e-3), device=device())
    a_ref, _ = field(p, "single")
    tree = GravityTree(p, 0.5, "group")
    tree.build()
    acc = wp.zeros_like(p.acceleration)
    tree.walk(acc, 1.0, "single", 1e-3, accumulate=False)
    assert tree.groups == 2
    assert tree.interactions_per_particle() == 41.0
    np.testing.assert_allclose(acc.numpy()[:40], a_ref[:40], rtol=tolerance("float32", 1e-6, fast_math=True), atol=0.0)


def test_a_simulation_with_the_tree_follows_the_direct_sum():
    """A self-gravitating gas cloud of 2000 particles (per-particle softening, h rule fixed), 12
    steps with gravity.method = 'tree' against 'direct': the runs differ only in the tree's force
    error (a median below 1e-3 of the field at theta 0.5, the target, and of the potential below
    1e-4, tested above), so the first step's accelerations, the potential energy and the positions
    after 12 steps must agree to those. (Measured: 1.6e-5, 2.4e-6 and 5.6e-6; some 1400
    interactions a particle, nodes among them.)"""
    def config(method):
        return resolve({
            "scene": {"name": "tree_cloud"},
            "run": {"end_time": 10.0, "max_steps": 12, "courant": 0.2},
            "sph": {"dimension": 3, "kernel": "gaussian", "pressure_force": "symmetric"},
            "smoothing_length": {"rule": "fixed", "h": 0.08},
            "eos": {"type": "isothermal", "sound_speed": 0.3},
            "gravity": {"enabled": True, "method": method, "softening": "per_particle", "opening_angle": 0.5},
            "initial": {"builder": "random_blob", "n_particles": 2000, "radius": 1.0, "seed": 3,
                        "velocity_dispersion": 0.0},
        })

    runs = {}
    for method in ("direct", "tree"):
        sim = Simulation(config(method), device=device())
        sim.step.evaluate_forces()
        first = sim.particles.acceleration.numpy().copy()
        last = sim.run(figure=False)
        runs[method] = (first, last, sim.particles.position.numpy())
    (a_d, last_d, x_d), (a_t, last_t, x_t) = runs["direct"], runs["tree"]
    scale = np.median(np.linalg.norm(a_d, axis=1))
    assert np.median(np.linalg.norm(a_t - a_d, axis=1)) < 1e-3 * scale
    assert abs(last_t["gravitational"] / last_d["gravitational"] - 1) < 1e-4
    assert np.max(np.abs(x_t - x_d)) < 1e-4 * np.max(np.abs(x_d))


@pytest.mark.parametrize("method", ["direct", "particle"])
def test_a_list_of_receivers_gets_the_whole_sums_own_values(method):
    """Individual time steps sum gravity for the active particles only (block_steps.py): for every
    third particle, listed in a shuffled order, the direct sum and the particle walk give exactly
    the values the sum over all receivers gives them (the same sources in the same order: bit for
    bit on this device), and leave every other entry as it was."""
    p = cloud(500, seed=3)
    receivers = np.random.default_rng(4).permutation(np.arange(0, 500, 3)).astype(np.int32)
    fields = []
    for listed in (None, wp.array(receivers, dtype=wp.int32, device=p.device)):
        acc = wp.array(np.full((500, 3), 7.0), dtype=p.vector, device=p.device)
        phi = wp.array(np.full(500, 7.0), dtype=p.scalar, device=p.device)
        if method == "direct":
            compute_gravity(p, acc, 1.0, "kernel", accumulate=False, potential=phi, include_self=False,
                            kernel=KERNEL, receivers=listed)
        else:
            tree = GravityTree(p, 0.5, "particle")
            tree.build()
            tree.walk(acc, 1.0, "kernel", None, accumulate=False, potential=phi, kernel=KERNEL, receivers=listed)
        fields.append((acc.numpy(), phi.numpy()))
    (acc_all, phi_all), (acc_some, phi_some) = fields
    others = np.setdiff1d(np.arange(500), receivers)
    assert np.array_equal(acc_some[receivers], acc_all[receivers]) and np.array_equal(phi_some[receivers],
                                                                                      phi_all[receivers])
    assert np.all(acc_some[others] == 7.0) and np.all(phi_some[others] == 7.0)


def test_the_group_walk_refuses_a_list_of_receivers():
    p = cloud(50)
    tree = GravityTree(p, 0.5, "group")
    tree.build()
    with pytest.raises(ValueError, match="needs the tree walk 'particle'"):
        tree.walk(wp.zeros_like(p.acceleration), 1.0, "kernel", None, kernel=KERNEL,
                  receivers=wp.array(np.arange(5, dtype=np.int32), device=p.device))


def test_each_nodes_largest_h_found_bottom_up_is_its_ranges_maximum(particles):
    """node_h_kernel's climb (atomic maxima from the leaves, each climb stopping at an ancestor that
    already holds as much) gives every internal node the largest h of its range of sorted
    particles, as a loop over the range finds it: exactly, in float32."""
    tree = GravityTree(particles, 0.5, "group")
    tree.build()
    hs, first, last = tree.hs.numpy(), tree.first.numpy(), tree.last.numpy()
    expected = np.array([hs[a:b + 1].max() for a, b in zip(first, last)]).astype(np.float32)
    np.testing.assert_array_equal(tree.node_h.numpy(), expected)


def test_the_group_walks_near_field_reaches_each_nodes_own_h_not_the_largest_of_all():
    """A core of 2000 particles (h = 0.02, a unit cube) and a halo of 60 at radius 10 with h = 3:
    the near field of a core group meets the core's nodes at the core's h (near_h), so it lists a
    fraction of the core; with the largest h of all (3, its near field 9 wide) every group summed
    all 2060 particles pair by pair. Measured: 803 interactions a particle against 2060 before;
    the kernel softening's force against the direct sum, median 1.2e-4 and 99th percentile 8.5e-4
    (the target: a median below 1e-3)."""
    rng = np.random.default_rng(2)
    halo = rng.normal(size=(60, 3))
    x = np.concatenate([rng.uniform(-0.5, 0.5, (2000, 3)), 10.0 * halo / np.linalg.norm(halo, axis=1)[:, None]])
    p = Particles(x, None, np.full(2060, 1.0 / 2060), np.concatenate([np.full(2000, 0.02), np.full(60, 3.0)]),
                  device=device())
    a_ref, _ = field(p, "kernel")
    tree = GravityTree(p, 0.5, "group")
    tree.build()
    acc = wp.zeros_like(p.acceleration)
    tree.walk(acc, 1.0, "kernel", None, accumulate=False, kernel=KERNEL)
    assert tree.interactions_per_particle() < 1000
    err = np.linalg.norm(acc.numpy() - a_ref, axis=1) / np.linalg.norm(a_ref, axis=1)
    assert np.median(err) < 1e-3 and np.percentile(err, 99) < 2e-3


@wp.kernel
def expansion_error_kernel(records: wp.array(dtype=tree_gravity.WalkNode), quads: wp.array(dtype=tree_gravity.far_record),
                           centre: wp.vec3f, offsets: wp.array(dtype=wp.vec3f), errors: wp.array(dtype=wp.vec2f)):
    """|a_expansion - a_node| / |a_node| and the same for phi at centre + offsets[t]."""
    t = wp.tid()
    one = wp.float32(1.0)
    expansion = tree_gravity.node_taylor(records[0], quads[0], centre, one)
    a_e, phi_e = tree_gravity.taylor_field(expansion, offsets[t])
    a_n, phi_n = tree_gravity.node_field(records[0], quads[0], centre + offsets[t], one)
    errors[t] = wp.vec2f(wp.length(a_e - a_n) / wp.length(a_n), wp.abs(phi_e - phi_n) / wp.abs(phi_n))


@pytest.mark.parametrize("part", ["monopole", "quadrupole"])
def test_the_cell_walks_expansion_has_its_order(part):
    """The cell walk's expansion of one node's field about a group's centre, against the node's
    field itself at offsets e of 0.2, 0.1, 0.05 of the distance (float32, the worst of 24
    directions): the monopole's acceleration is expanded to second order in e and its potential to
    third, so their errors fall as e^3 and e^4 (measured 8.3-8.6x and 16.4-16.6x a halving; asked
    6.5-10x and 13-20x); the quadrupole's (its mass zero) one order less, e^2 and e^3 (measured
    4.4-4.9x and 8.9-9.9x; asked 3.2-6x and 6.5-12x). A wrong derivative of either leaves an error
    of lower order: its ratio falls to 2 or 4."""
    record = tree_gravity.WalkNode()
    record.com = wp.vec3f(0.1, -0.2, 0.05)
    record.mass = 0.0 if part == "quadrupole" else 1.0
    q = np.array([0.3, -0.1, -0.2, 0.15, -0.05, 0.08]) if part == "quadrupole" else np.zeros(6)
    quads = wp.array([np.concatenate([q, [0.0, 0.0]])], dtype=tree_gravity.far_record, device=device())
    records = wp.array([record], dtype=tree_gravity.WalkNode, device=device())
    centre = np.array([1.1, 0.5, -0.6], dtype=np.float32)
    distance = np.linalg.norm(centre - np.array([0.1, -0.2, 0.05]))
    directions = np.random.default_rng(7).normal(size=(24, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    scales = np.array([0.2, 0.1, 0.05]) * distance
    offsets = (scales[:, None, None] * directions[None]).reshape(-1, 3).astype(np.float32)
    errors = wp.zeros(len(offsets), dtype=wp.vec2f, device=device())
    wp.launch(expansion_error_kernel, dim=len(offsets), device=device(),
              inputs=[records, quads, wp.vec3f(*centre), wp.array(offsets, dtype=wp.vec3f, device=device()), errors])
    err = errors.numpy().reshape(len(scales), len(directions), 2).max(axis=1)  # the worst direction
    ratios = err[:-1] / err[1:]  # per halving of e
    (a_low, a_high), (phi_low, phi_high) = ((6.5, 10.0), (13.0, 20.0)) if part == "monopole" else ((3.2, 6.0), (6.5, 12.0))
    assert np.all((ratios[:, 0] > a_low) & (ratios[:, 0] < a_high)), ratios[:, 0]
    assert np.all((ratios[:, 1] > phi_low) & (ratios[:, 1] < phi_high)), ratios[:, 1]


@wp.kernel
def pair_table_error_kernel(table: wp.array(dtype=wp.vec2f), cut: wp.vec3d, u: wp.array(dtype=wp.float32),
                            errors: wp.array(dtype=wp.vec2f)):
    """The tabled half pair against kernel_pair's in float64, at separation u[t] for h = 1."""
    t = wp.tid()
    r = wp.vec3f(u[t], 0.0, 0.0)
    a_t, phi_t = tree_gravity.tabled_half(table, r, u[t], wp.float32(1.0), wp.float32(1.0), wp.float32(cut[0]),
                                          wp.float32(1.0))
    r64 = wp.vec3d(wp.float64(u[t]), 0.0, 0.0)
    a_e, phi_e = gravity.kernel_pair(r64, wp.float64(u[t]), wp.float64(1.0), wp.float64(1.0), cut[0], cut[1], cut[2],
                                     wp.float64(1.0))
    errors[t] = wp.vec2f(wp.float32(wp.abs(wp.float64(a_t[0]) - a_e[0]) / wp.abs(a_e[0] + wp.float64(1e-300))),
                         wp.float32(wp.abs(wp.float64(phi_t) - phi_e) / wp.abs(phi_e)))


def test_the_cpu_walks_pair_table_is_the_kernel_softenings_pair():
    """The CPU walks' table of the kernel softening's pair (PAIR_TABLE intervals of q, interpolated
    linearly in float32) against the pair evaluated in float64 (physics/gravity.py's kernel_pair) at
    20 000 separations over 0 < q < 3.3 (across the cut): largest relative error of the
    acceleration and of the potential 2.4e-7 and 1.5e-7 measured (asked 1e-6: float32's rounding
    ~6e-8 a term, the interpolation's ~(dq)^2/8 |f''/f| ~ 7e-8 at dq = 3/4096); beyond the cut,
    Newton's pair."""
    cut = gravity.kernel_cut("kernel", KERNEL)
    p = cloud(10)
    tree = GravityTree(p, 0.5, "particle")
    table = tree.pair_table(cut)
    if on_cuda():
        table = wp.zeros(tree_gravity.PAIR_TABLE + 1, dtype=wp.vec2f, device=device())
        wp.launch(tree_gravity.pair_table_kernel, dim=len(table), device=device(), inputs=[cut, table])
    u = np.linspace(1e-3, 1.1 * KERNEL.q_max, 20000).astype(np.float32)
    u = np.append(u, np.nextafter(np.float32(KERNEL.q_max), np.float32(0.0)))  # the table's last interval
    errors = wp.zeros(len(u), dtype=wp.vec2f, device=device())
    wp.launch(pair_table_error_kernel, dim=len(u), device=device(),
              inputs=[table, cut, wp.array(u, dtype=wp.float32, device=device()), errors])
    err = errors.numpy()
    assert np.all(err.max(axis=0) < 1e-6), err.max(axis=0)
