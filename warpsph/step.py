"""The physics of one step on the device: the passes from x^n to x^(n+1), in the order they run.

One step (Appendix a, d), `Step.take(t_target)`:

    leapfrog   dt^(n+1) from (A12), cut to land on t_target; kick with Lax damping (A9)/(A10);
               the (A5) h update where the rule asks for it; drift to x^(n+1)   (integrate.py)
    forces     at x^(n+1), the gas first re-sorted on every sort_interval-th step (ordering.py):
               h from its rule (Sec. 4)  ->  the neighbour grid  ->  density (2.5)/(4.5)
               ->  pressure (EOS)  ->  pressure force (2.19/2.21/2.23)  ->  grad-h terms (2.26)
               ->  self-gravity (direct sum or tree)  ->  smoothed velocity (A11)
               (the adiabatic gas: density -> EOS of the predicted u -> div v and curl v where the
               viscosity's switch or limiter asks -> force and du/dt with viscosity, physics/hydro.py)

A Step owns what these passes need (the kernel, EOS, neighbour grid, h rule, integrator with its
clock, gravity tree) and nothing of time, output or files: the run driver (simulation.py) asks it
for steps up to each output time. The captured step (step_graph.py) replays `leapfrog` and
`forces` as one CUDA graph.
"""

import numpy as np
import warp as wp

from .block_steps import BlockSteps, block_length
from .config import ConfigError
from .diagnostics import Diagnostics
from .eos import EosSpec, compute_pressure
from .integrate import Leapfrog
from .kernels import kernel_spec
from .launch import set_cpu_threads
from .neighbors import NeighbourGrid
from .ordering import CellOrder
from .physics.adaptive_h import AdaptiveH
from .physics.density import compute_density
from .physics.grad_h import GradH
from .physics.hydro import Hydro
from .physics.gravity import compute_gravity, gravitational_energy
from .physics.pressure import compute_pressure_force
from .physics.smoothing import compute_smoothed_velocity
from .physics.smoothing_length import SmoothingLength
from .physics.tree_gravity import GravityTree
from .reach import SearchReach, no_reach
from .registry import H_RULES
from .state import Particles


class Step:
    """The passes of one step for a Particles set under one resolved configuration (code units).

    `integ` is the integrator's restart state (dt_previous, and the h rules' constants; empty for
    a new run), `grid_shape` and `grid_radius` the interrupted run's neighbour grid (None for a
    new run), `time` and `steps` where the clock starts; `share` a domain split's share of this
    process (SmoothingLength)."""

    def __init__(self, code: dict, particles: Particles, domain, integ: dict, time: float, steps: int,
                 grid_shape=None, grid_radius=None, share=None):
        run, sph, hcfg, gravity = code["run"], code["sph"], code["smoothing_length"], code["gravity"]
        set_cpu_threads(run["cpu_threads"] if not wp.get_device(particles.device).is_cuda else 1)
        self.code, self.particles, self.domain = code, particles, domain
        self.kernel = kernel_spec(sph["kernel"], sph["dimension"], sph["gaussian_cutoff"])
        self.eos = EosSpec.from_config(code["eos"])
        domain.wrap(particles.position)
        h_max = float(np.max(particles.smoothing_length.numpy()))
        # h unequal: each particle's search reach (warpsph/reach.py) and a grid of h levels, its
        # table sized for the median h, the h solve's and re-sort's cells (warpsph/neighbors.py)
        self.reach = None if H_RULES[hcfg["rule"]].one_h else SearchReach(particles, self.kernel.q_max,
                                                                           hcfg["rule"] == "fixed")
        levels = {} if self.reach is None else {"cell_radius": self.cell_radius(),
                                                "smoothing_length": particles.smoothing_length,
                                                "q_max": self.kernel.q_max}
        try:
            self.grid = NeighbourGrid(particles.position, sph["dimension"], self.kernel.q_max * h_max, grid_shape,
                                      particles.gas_count, run["cells_per_radius"], domain, **levels)
            domain.check_radius(self.kernel.q_max * h_max)
        except ValueError as e:
            raise ConfigError(f"[domain] {e}") from None
        if grid_radius is not None:  # the radius (and cells) the interrupted run's next re-sort builds with
            self.grid.radius = grid_radius
            self.grid.cell_radius = integ.get("grid_cell_radius") or grid_radius
        self.entry_grid = (self.grid.radius, self.grid.cell_radius)  # what a restart at this state re-sorts with
        self.hydro = None
        if self.eos.evolves_energy:
            self.hydro = Hydro(particles, code["viscosity"], gravity["enabled"], fresh=grid_shape is None,
                               gradient=run["time_steps"] == "individual")
        adaptive = None
        if hcfg["rule"] == "adaptive":
            try:
                # div v and curl v summed at the solve's root where they are read: no pass of their own
                adaptive = AdaptiveH(particles, self.grid, self.kernel, hcfg["eta"], gravity["enabled"],
                                     gradient=self.hydro is not None and self.hydro.needs_gradient)
            except ValueError as e:
                raise ConfigError(str(e)) from None
        self.smoothing = SmoothingLength(hcfg["rule"], hcfg["method"], sph["gaussian_cutoff"], particles, self.grid,
                                         integ, adaptive, share)
        self.integrator = Leapfrog(particles, run["courant"], integ["dt_previous"], run["damping"], time, steps,
                                   domain, code["viscosity"] if self.eos.evolves_energy else None)
        self.grad_h = GradH(particles) if hcfg["rule"] == "global" and hcfg["grad_h_terms"] else None
        self.potential = None
        self.tree = None
        if gravity["enabled"]:
            self.potential = wp.zeros(particles.count, dtype=particles.scalar, device=particles.device)
            if gravity["method"] == "tree":
                # individual time steps walk for the active particles: the particle walk, on any device
                self.tree = GravityTree(particles, gravity["opening_angle"],
                                        "particle" if run["time_steps"] == "individual" else None)
        self.diagnostics = Diagnostics(particles, self.eos, self.potential)
        self.ordering = CellOrder(particles, self.grid) if run["sort_interval"] > 0 else None
        self.blocks = None
        if run["time_steps"] == "individual":
            if particles.gas_count != particles.count:
                raise ConfigError("[run] time_steps = 'individual' steps gas particles; allowed: a scene without "
                                  "point masses, or time_steps = 'global'")
            self.blocks = BlockSteps(particles, run["courant"], code["viscosity"], sph["dimension"],
                                     integ.get("shortest_step") or 0.0)
        # The domain split's ghost exchange (warpsph/parallel/rank_step.py, RankStep.refresh), None on
        # one rank: called with the name of each stage of `forces` whose results the ghosts need.
        self.ghosts = None
        # The domain split's direct-sum gravity over every rank's particles (warpsph/parallel/ring.py),
        # None on one rank: called as ring(acceleration, potential, softening, h_max, kernel).
        self.ring = None

    def cell_radius(self):
        """The radius the grid's cells are sized for as one level: q_max times the median h where h
        varies (warpsph/reach.py), None (the search radius) for the rules of one h."""
        return self.reach.cell_radius() if self.reach is not None else None

    # ---- the passes ----------------------------------------------------------------------------
    def leapfrog(self) -> None:
        """x^n -> x^(n+1) on the device, no read back: dt^(n+1), kick, the (A5) h update, drift, clock."""
        it = self.integrator
        it.step(self.code["sph"]["lax_alpha"], lambda: self.smoothing.advance(it.clock))

    def forces(self, receivers=None) -> None:
        """h, density, pressure and acceleration at the present positions (no re-sort), of every
        particle or (individual time steps) of the gas particles `receivers` lists."""
        p, k, gravity = self.particles, self.kernel, self.code["gravity"]
        gather = self.smoothing.rule == "adaptive"  # the solve gathers the density itself
        # and the search reach with it, where it solves every particle whose sphere reaches one
        # (not the active ones alone, nor without the ghosts of a domain split)
        solved_reach = gather and self.reach is not None and receivers is None and self.ghosts is None
        h_max = self.smoothing.solve(receivers, self.reach if solved_reach else None)
        if self.smoothing.rule != "fixed":
            self.refresh_ghosts("h")
            h_max = self.smoothing.h_max  # the split's: the largest over every rank
        self.grid.build(k.q_max * h_max, self.cell_radius())
        if self.reach is None:
            reach = no_reach(p)
        else:
            reach = self.reach.reach if solved_reach else self.reach.compute(self.grid)
        if not gather:
            compute_density(p, self.grid, k, h_max, reach)
            self.refresh_ghosts("density")
        compute_pressure(self.eos, p)
        if self.hydro is not None:
            if self.hydro.needs_gradient:
                if not gather:
                    self.hydro.velocity_gradient(self.grid, k, h_max, receivers, reach)
                self.refresh_ghosts("gradient")
            self.hydro.forces(self.grid, k, h_max, receivers, reach)
        else:
            compute_pressure_force(p, self.grid, k, self.code["sph"]["pressure_force"], h_max, gather, reach)
        if self.grad_h is not None:
            self.grad_h.add(self.grid, k, self.smoothing, gravity["enabled"] and gravity["softening"] == "single")
            self.grid.build(k.q_max * h_max)
        if gravity["enabled"]:
            # G = 1 in code units; the pair energies j != k feed the diagnostics.
            if self.tree is not None:
                self.tree.build()
                self.tree.walk(p.acceleration, 1.0, gravity["softening"], h_max, accumulate=True,
                               potential=self.potential, kernel=k, receivers=receivers)
            elif self.ring is not None:
                self.ring(p.acceleration, self.potential, gravity["softening"], h_max, k)
            else:
                compute_gravity(p, p.acceleration, 1.0, gravity["softening"], h=h_max, accumulate=True,
                                potential=self.potential, include_self=False, kernel=k, receivers=receivers)
        if self.code["sph"]["lax_alpha"] < 1.0:
            compute_smoothed_velocity(p, self.grid, k, h_max, reach)
        self.refresh_ghosts("forces")

    def refresh_ghosts(self, stage: str) -> None:
        """The ghosts' copies of what `stage` ("h": the h solve's, "density", "gradient": div v
        and curl v, "forces") computed, from the ranks that own them (nothing on one rank)."""
        if self.ghosts is not None:
            self.ghosts.refresh(stage)

    # ---- a step from the host ------------------------------------------------------------------
    def evaluate_forces(self) -> None:
        """The forces at the present positions, the gas re-sorted first on every sort_interval-th step."""
        if self.ordering is not None and self.integrator.steps % self.code["run"]["sort_interval"] == 0:
            self.ordering.apply()
        self.forces()

    def advance(self, t_target: float) -> None:
        """The leapfrog of one step, cut so as not to pass t_target, and the clock read back."""
        self.integrator.set_target(t_target)
        self.leapfrog()
        self.integrator.read()

    def take(self, t_target: float) -> None:
        """One whole step toward t_target: the leapfrog, then the forces at the new positions
        (individual time steps: one block, below)."""
        if self.blocks is not None:
            self.take_block(t_target)
            return
        self.advance(t_target)
        self.entry_grid = (self.grid.radius, self.grid.cell_radius)
        self.evaluate_forces()

    def take_block(self, t_target: float) -> None:
        """One block of individual time steps toward t_target (block_steps.py): from a synchronised
        state whose forces are known, each particle's steps within the block, the forces of the
        active ones after each drift, every particle's at the block's end (the gas re-sorted first
        on every sort_interval-th block), and the closing kick."""
        it, blocks, run = self.integrator, self.blocks, self.code["run"]
        gap = t_target - it.time
        if gap <= 0.0:
            return
        blocks.open(block_length(gap, run["block_step"]))
        reach = self.reach.reach if self.reach is not None else no_reach(self.particles)  # the last forces'
        while True:
            blocks.kick(self.grid, self.kernel, self.smoothing.h_max, reach)
            blocks.drift(self.domain)
            if blocks.ended:
                break
            self.forces(blocks.receivers())
        self.entry_grid = (self.grid.radius, self.grid.cell_radius)
        if self.ordering is not None and (it.steps + 1) % run["sort_interval"] == 0:
            self.ordering.apply()
            blocks.reorder(self.ordering.order)
        self.forces()
        blocks.close()
        it.finish_block(t_target if blocks.block >= gap else it.time + blocks.block)

    # ---- what the driver reads -----------------------------------------------------------------
    def synchronise(self, arrays: dict, du_dt=None) -> None:
        """Add v^n (and the adiabatic gas's u^n) to numpy copies of the particle arrays: the
        half-step values brought to the positions' time, v^(n-1/2) + (dt^n/2) a^n (fixed particles
        keep theirs). `du_dt`: the rows' du/dt (numpy; default this Step's particles')."""
        half = 0.5 * self.integrator.dt_previous
        moving = arrays["fixed"] == 0
        arrays["velocity"] = arrays["velocity_half_step"] + half * arrays["acceleration"] * moving[:, None]
        if self.particles.evolves_energy:
            du = self.particles.du_dt.numpy() if du_dt is None else du_dt
            arrays["internal_energy"] = arrays["internal_energy_half_step"] + half * du * moving

    def restart_state(self) -> dict:
        """What a restart from the present state needs beyond the particles (snapshots keep it)."""
        return {"time_code": self.integrator.time, "dt_previous": self.integrator.dt_previous,
                "grid_shape": list(self.grid.shape), "grid_radius": self.entry_grid[0],
                "grid_cell_radius": self.entry_grid[1], **self.smoothing.constants(),
                "shortest_step": self.blocks.shortest if self.blocks is not None else None}

    def gas_gravitational_energy(self, gravitational: float, point_mass_potential: float) -> float:
        """W of the gas alone: the logged W less the point masses' share, W_gg = W - sum_pm m phi
        + W_pp, with W_pp, the point masses' mutual energy, from the direct sum over them alone
        (there are few; float64)."""
        p = self.particles
        if p.gas_count == p.count:
            return gravitational
        points = Particles(p.position[p.gas_count:].numpy(), None, p.mass[p.gas_count:].numpy(),
                           p.smoothing_length[p.gas_count:].numpy(), precision="float64", device=p.device)
        phi = wp.zeros_like(points.mass)
        compute_gravity(points, wp.zeros_like(points.acceleration), 1.0, self.code["gravity"]["softening"],
                        h=self.smoothing.h_max, accumulate=False, potential=phi, include_self=False,
                        kernel=self.kernel)
        return gravitational - point_mass_potential + gravitational_energy(points, phi)

    @property
    def logged_dt(self) -> float:
        """The step the log shows: dt^n, or the shortest step of the last block (individual steps)."""
        return self.integrator.dt_previous if self.blocks is None else self.blocks.shortest

    def steps_too_short(self) -> int:
        """Particles that asked for a step below a block's 2^-30 in the last block (0 for global steps)."""
        return self.blocks.too_short() if self.blocks is not None else 0

    def h_solve_failures(self) -> int:
        """Particles whose last h solve did not converge (rule 'adaptive'; 0 for the others)."""
        adaptive = self.smoothing.adaptive
        return adaptive.failures() if adaptive is not None else 0
