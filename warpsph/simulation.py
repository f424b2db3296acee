"""The run driver: initial particles -> steps on the device -> snapshots, log and figure.

A Simulation owns what a run has beyond the physics of a step (step.py): the configuration and
its units, the run folder, the output times, the log and the progress bar. It asks its Step for
steps up to each output time; steps are cut to land exactly on output times, so a restart from
any snapshot repeats the uninterrupted run bit for bit on the same device. On a GPU the steps
between outputs are replayed from a captured graph (step_graph.py) where the step allows.
"""

import math
from pathlib import Path

import numpy as np
import warp as wp

from . import runtime
from .config import ConfigError, load_scene, section_keys
from .diagnostics import LOG, LOG_COLUMNS
from .domain import Domain
from .io import load_snapshot, snapshot_image
from .kernels import kernel_spec
from .memory import check_fits
from .progress import Progress
from .run_folder import RunFolder
from .scenes import build_initial
from .sinks import SinkRule, joined_rows, joined_spins, may_join, plan_joins
from .state import Particles
from .step import Step
from .step_graph import StepGraph, graph_blocker
from .units import Units, config_to_code

GRAPH_BLOCK = 64  # most steps replayed between two read backs


class SimulationError(RuntimeError):
    """A run that cannot go on (non-finite values); the message names the step."""


class Simulation:
    """An SPH run of one resolved configuration on one device.

    Build with `Simulation.from_scene(path)` or `Simulation.from_snapshot(path)` (restart), then
    `run()`. `particles` holds the Warp arrays (code units); `state()` returns them as numpy.
    `config` is the resolved configuration in the scene's units, `code` the same in code units.
    A run folder `out` is claimed before any work (warpsph.run_folder: locked for this run, refused
    if it holds another run unless `overwrite`) and given up when run() ends; a restart into the
    folder of its own snapshot continues that run there.
    """

    def __init__(self, config: dict, device: str | None = None, out=None, snapshot=None, overwrite: bool = False):
        try:
            self.device = runtime.check_device(device if device is not None else config["run"]["device"])
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.claim(out, snapshot, overwrite)
        try:
            self._set_up(config, snapshot)
        except BaseException:
            if self.out is not None:
                self.out.release(discard=True)
            raise

    def claim(self, out, snapshot, overwrite: bool) -> None:
        """Take the run folder `out` (none if None); a restart into its own snapshot's folder continues there."""
        self.out, self.continuing = None, False
        if out is not None:
            self.continuing = snapshot is not None and Path(out).resolve() == snapshot_folder(snapshot.path)
            self.out = RunFolder(out)
            self.out.claim(overwrite, self.continuing)

    def _set_up(self, config: dict, snapshot) -> None:
        config = {**config, "run": {**config["run"], "device": self.device}}
        self.config = config
        self.units = Units.from_config(config)
        self.code = code = config_to_code(config, section_keys(config))
        run, hcfg = code["run"], code["smoothing_length"]
        self.origin = None

        if snapshot is None:
            check_fits(code, self.device)
            initial = build_initial(code)
            h = initial.get("smoothing_length", hcfg["h"])
            if (code["eos"]["type"] == "adiabatic") != ("internal_energy" in initial):
                raise ConfigError(f"[initial] builder = {code['initial']['builder']!r} gives "
                                  + ("no internal energy; allowed with [eos] type = 'adiabatic': a builder of "
                                     "an adiabatic gas" if "internal_energy" not in initial else
                                     "an adiabatic gas; allowed: [eos] type = 'adiabatic'"))
            self.particles = Particles(initial["position"], initial["velocity"], initial["mass"], h,
                                       initial.get("fixed"), None, run["precision"], self.device,
                                       initial.get("point_masses", 0), initial.get("internal_energy"))
            time, steps, self.next_output = 0.0, 0, 0
            integ, grid_shape = {"dt_previous": 0.0, "sigma": hcfg["sigma"] or None}, None
            grid_radius = None
            self.accreted = 0.0
        else:
            arrays = snapshot.in_run_order(snapshot.restart)
            flags = snapshot.in_run_order({k: snapshot.particles[k] for k in ("fixed", "id")})
            self.particles = self.particles_of({**arrays, **flags}, int(snapshot.particles["point_mass"].sum()))
            integ = snapshot.integrator
            self.accreted = integ.get("accreted", 0.0)
            time, steps = integ["time_code"], snapshot.step
            self.next_output = integ["next_output_index"]
            grid_shape = tuple(integ["grid_shape"])
            grid_radius = integ.get("grid_radius")
            if self.out is not None and not self.continuing:
                self.origin = RunFolder(snapshot_folder(snapshot.path)).origin_of_restart(snapshot.path)
        if hcfg["rule"] == "gravitational" and self.particles.gas_count < 2:
            raise ConfigError("[smoothing_length] rule = 'gravitational' needs a gas of non-zero gravitational "
                              "energy (h = h0 W0/W); allowed: at least 2 gas particles, or another rule")
        self.step = self.make_step(code, self.particles, Domain.from_config(code["domain"]), integ, time, steps,
                                   grid_shape, grid_radius)
        p = self.particles  # the log's sink_mass, from the point masses' rows alone
        self.point_mass_total = float(p.mass[p.gas_count:].numpy().sum()) if p.count > p.gas_count else 0.0
        spins = integ.get("sink_spin") if snapshot is not None else None  # none in a snapshot written before spins
        self.sink_spin = np.zeros((p.count - p.gas_count, 3)) if spins is None else np.reshape(spins, (-1, 3))
        sph = code["sph"]
        self.sinks = SinkRule.from_config(code["sinks"], kernel_spec(sph["kernel"], sph["dimension"],
                                                                     sph["gaussian_cutoff"]).q_max)
        self._restarted_at = None if snapshot is None else steps
        self.graph = self._step_graph(run["graph"])
        self._stepped = False  # whether a step was launched from Python (its kernels are loaded)

    def particles_of(self, rows: dict, point_masses: int) -> Particles:
        """Particles holding `rows` (Particles.numpy()'s arrays, point masses last) bit for bit."""
        run = self.code["run"]
        particles = Particles(rows["position"], rows["velocity_half_step"], rows["mass"], rows["smoothing_length"],
                              rows["fixed"], rows["id"], run["precision"], self.device, point_masses,
                              rows.get("internal_energy_half_step"))
        particles.set_arrays({k: v for k, v in rows.items() if k not in ("fixed", "id")})
        return particles

    def make_step(self, code, particles, domain, integ, time, steps, grid_shape, grid_radius):
        """The Step of this run (the domain split's driver, warpsph/parallel/run.py, makes its own)."""
        return Step(code, particles, domain, integ, time, steps, grid_shape, grid_radius)

    def _step_graph(self, setting: str):
        """The captured step (run.graph: 'on', or 'auto' on a GPU where the step allows), or None."""
        blocker = graph_blocker(self.code)
        if setting == "on" and blocker is not None:
            raise ConfigError(f"[run] graph = 'on' cannot be used: {blocker}; allowed: 'auto' or 'off'")
        if setting == "on" or (setting == "auto" and blocker is None and wp.get_device(self.device).is_cuda):
            return StepGraph(self.step, GRAPH_BLOCK)
        return None

    @classmethod
    def from_scene(cls, path, device=None, out=None, overwrite=False) -> "Simulation":
        return cls(load_scene(path), device, out, overwrite=overwrite)

    @classmethod
    def from_snapshot(cls, path, device=None, out=None, overwrite=False) -> "Simulation":
        """Continue the run that wrote snapshot `path` (into its own run folder unless `out`)."""
        snap = load_snapshot(path)
        return cls(snap.config, device, snapshot_folder(path) if out is None else out, snap, overwrite)

    @property
    def time(self) -> float:
        """The simulated time (code units) of the present state."""
        return self.step.integrator.time

    @property
    def step_count(self) -> int:
        return self.step.integrator.steps

    def output_time(self, index: int) -> float:
        run = self.code["run"]
        return min(index * run["output_interval"], run["end_time"])

    # ---- output ------------------------------------------------------------------------------
    def particle_kinds(self) -> dict:
        """How many particles of each kind: moving gas, fixed (boundary) gas, point masses."""
        p = self.particles
        fixed = int(np.count_nonzero(p.fixed.numpy()[:p.gas_count]))
        return {"gas": p.gas_count - fixed, "fixed": fixed, "point masses": p.count - p.gas_count}

    def state(self, potential: bool = False) -> dict:
        """Numpy copies of the particle arrays, with the synchronised velocity v^n (and u^n), and
        with `potential` the gravity pass's potential of each row."""
        arrays = self.particles.numpy()
        arrays["point_mass"] = (np.arange(self.particles.count) >= self.particles.gas_count).astype(np.int32)
        self.step.synchronise(arrays)
        if potential:
            arrays["potential"] = self.step.potential.numpy()
        return arrays

    def snapshot_integrator(self) -> dict:
        """What a snapshot keeps beside the particles: the step's restart state, the next output
        index, the energy the sinks have booked and, in a run with sinks, their spins."""
        spins = {"sink_spin": self.sink_spin.ravel()} if self.sinks.enabled else {}
        return {**self.step.restart_state(), "next_output_index": self.next_output + 1, "accreted": self.accreted,
                **spins}

    def snapshot_image(self) -> bytes:
        """The present state as the bytes of a snapshot file (warpsph.io)."""
        return snapshot_image(self.state(), self.time, self.step_count, self.config, self.snapshot_integrator(),
                              self.units)

    def write_snapshot(self, index: int) -> None:
        """Write the present state as snapshot `index` into the run folder (the split writes its own)."""
        self.out.write_snapshot(index, self.snapshot_image())

    def log_row(self, diag: dict) -> list:
        """One diagnostics.csv row, in the scene's units."""
        values = [self.step_count, self.time, self.step.logged_dt, self.step.smoothing.h_max,
                  *diag.values(), self.accreted, self.point_mass_total]
        return [v * self.units.factor(q) if q else v for v, (_name, q, _text) in zip(values, LOG)]

    def run(self, progress: bool = False, figure: bool = True) -> dict:
        """Run to end_time (or max_steps: see `finished`); return the last diagnostics. Writes into
        the run folder if there is one, and gives the folder up at the end (so a Simulation with a
        run folder runs once)."""
        if self.out is not None and not self.out.claimed:
            raise ConfigError(f"{self.out.path}: this Simulation's run ended and gave its folder up; "
                              f"allowed: a new Simulation (from_snapshot to continue)")
        self._bar = Progress(self.code["run"]["end_time"] * self.units.factor("time"), enabled=progress)
        try:
            if self.out is not None:
                if not self.continuing:
                    self.out.create(self.config, self.origin)
                self.out.start_log(LOG_COLUMNS, keep_before_step=self._restarted_at if self.continuing else None)
            self._bar.note("loading kernels (Warp compiles them on the first run only, which can take tens of "
                           "seconds) ...")
            self.step.evaluate_forces()
            diag = self.measure()
            while self.record_state(diag):
                diag = self.run_block() if self.graph is not None else self.eager_step()
            if figure and self.out is not None:
                from .analysis import make_figure
                self._bar.close()
                self._bar.note("drawing the figure ...")
                make_figure(self.out.path)
        finally:
            self._bar.close()
            if self.out is not None:
                self.out.release()
        return diag

    @property
    def finished(self) -> bool:
        """Whether the run reached end_time (False after stopping at max_steps)."""
        return self.time >= self.code["run"]["end_time"]

    def eager_step(self) -> dict:
        """One step launched from Python; the diagnostics of the new state."""
        self.step.take(self.output_time(self.next_output))
        self._stepped = True
        diag = self.measure()
        return self.accrete(diag) if self.sinks.enabled else diag

    def measure(self) -> dict:
        """The diagnostics of the present state (diagnostics.py), the energy with what the sinks booked."""
        return self.booked(self.step.diagnostics.measure(self.step.integrator.clock))

    def booked(self, diag: dict) -> dict:
        """`diag` with the energy the sinks have taken in so far added to its total, and their spins to
        its angular momentum (warpsph/sinks.py)."""
        spin = self.sink_spin.sum(axis=0)
        return {**diag, "energy": diag["energy"] + self.accreted,
                **{f"angular_{a}": diag[f"angular_{a}"] + float(spin[i]) for i, a in enumerate("xyz")}}

    def accrete(self, diag: dict) -> dict:
        """The sinks' formation and accretion after a step (warpsph/sinks.py): where gas joins a
        point mass, the particles and the Step are made afresh from the joined rows (as a restart
        from this state would make them), the forces evaluated again and the energy the join
        removed from the sums booked; the diagnostics of the state the run goes on from."""
        if not may_join(self.particles, self.particles.gas_count, self.sinks):
            return diag  # nothing can join: the state stays on the device
        joined = self.joins(self.state(potential=True))
        return diag if joined is None else self.rebuilt(joined, diag)

    def joins(self, state: dict):
        """(the spins, the rows and the number of point masses) after the joins that `state` (the
        whole set's rows, with v and u at the positions' time and the potential) calls for, or None."""
        gas = int(np.count_nonzero(state["point_mass"] == 0))
        target = plan_joins(state, gas, self.sinks)
        if target is None:
            return None
        spins = joined_spins(state, target, gas, self.sink_spin)
        rows = {name: state[name] for name in (*self.step.particles.carried, "fixed", "id")}
        return (spins, *joined_rows(rows, target, gas, self.sinks))

    def rebuilt(self, joined: tuple, diag: dict) -> dict:
        """The run made afresh from the joined rows of `joins` (`diag`: the diagnostics before them)."""
        self.sink_spin, rows, points = joined
        integ = self.step.restart_state()
        self.particles = self.particles_of(rows, points)
        self.point_mass_total = float(rows["mass"][-points:].sum())
        self.step = self.make_step(self.code, self.particles, self.step.domain, integ, self.time, self.step_count,
                                   tuple(integ["grid_shape"]), integ["grid_radius"])
        self.step.evaluate_forces()
        after = self.step.diagnostics.measure(self.step.integrator.clock)
        self.accreted = diag["energy"] - after["energy"]  # diag's total holds what was booked before
        return self.booked(after)

    def run_block(self) -> dict:
        """Steps replayed from the captured graph up to the next re-sort, output time or max_steps;
        every state but the block's last recorded here, the diagnostics of the last returned."""
        run, it = self.code["run"], self.step.integrator
        steps = min(self.graph.block, run["max_steps"] - self.step_count)
        if self.step.ordering is not None:  # the states of the block are not re-sorted
            steps = min(steps, run["sort_interval"] - 1 - self.step_count % run["sort_interval"])
        if it.dt_previous > 0.0:  # replays past a landing are wasted: aim at it from the last dt
            steps = min(steps, max(1, int((self.output_time(self.next_output) - self.time) / it.dt_previous)))
        if steps < 1 or not self._stepped:  # the next state is re-sorted, or the step's kernels
            return self.eager_step()         # are not loaded yet (a capture cannot load them)
        it.set_target(self.output_time(self.next_output))
        states = self.graph.replay(steps)
        for k, (step, t, dt_previous, folded) in enumerate(states):
            it.steps, it.time, it.dt_previous = step, t, dt_previous
            diag = self.booked(self.step.diagnostics.row(folded))
            if k < len(states) - 1:
                self.record_state(diag)
        return diag

    def record_state(self, diag: dict) -> bool:
        """Check, log and (at an output time) write the present state; False when the run is done."""
        run, step = self.code["run"], self.step
        if step.smoothing.rule == "gravitational":
            step.smoothing.observe_gravitational_energy(
                step.gas_gravitational_energy(diag["gravitational"], diag["point_mass_potential"]))
        failures = step.h_solve_failures()
        if failures:
            t = self.time * self.units.factor("time")
            raise SimulationError(f"the h solve did not converge for {failures} particles "
                                  f"at step {self.step_count} (t = {t:.6g})")
        short = step.steps_too_short()
        if short:
            t = self.time * self.units.factor("time")
            raise SimulationError(f"{short} particles need a step below 2^-30 of the block at step {self.step_count} "
                                  f"(t = {t:.6g}); allowed: a shorter [run] block_step")
        if not all(math.isfinite(v) for v in diag.values()):
            kept = f"; {self.out.kept()}" if self.out is not None else ""
            t = self.time * self.units.factor("time")
            raise SimulationError(f"non-finite values at step {self.step_count} (t = {t:.6g}): "
                                  f"the run is unstable{kept}")
        if self.out is not None:
            self.out.log(self.log_row(diag))
        if self.time == self.output_time(self.next_output):
            if self.out is not None:
                self.write_snapshot(self.next_output)
            self.next_output += 1
        unit = self.units.factor("time")
        self._bar.update(self.time * unit, self.step_count, step.logged_dt * unit)
        return not (self.time >= run["end_time"] or self.step_count >= run["max_steps"])


def snapshot_folder(path) -> Path:
    """The run folder that holds snapshot `path` (RUN/snapshots/snap_KKKKK.h5)."""
    return Path(path).resolve().parent.parent
