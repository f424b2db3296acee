"""A run longer than one sitting: started once, then continued from its last snapshot.

Where a machine is lent for minutes at a time (a GPU call with a time limit, a batch slot), a long
run is cut off wherever the limit falls. `run_in_sittings` starts the run in its folder the first
time, keeping beside it a key (whatever must match for the run to be the same: the code's
version, the device, the configuration); each later call with the same key goes on from the last
snapshot that loads (one cut off mid-write does not) instead of starting again. A restart repeats
the run exactly on one device (tests/test_restart.py), so the run ends as one sitting's would.
"""

import hashlib
import json
from pathlib import Path

from .config import ConfigError
from .io import load_snapshot
from .run_folder import RunFolder
from .simulation import Simulation

PACKAGE = Path(__file__).resolve().parent


def code_version(*extra: Path) -> str:
    """A hash of the code a result comes from: every source file of warpsph, and `extra` files."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")) + [Path(p).resolve() for p in extra]:
        name = path.relative_to(PACKAGE.parent) if path.is_relative_to(PACKAGE.parent) else path.name
        digest.update(str(name).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def last_snapshot(folder: Path):
    """The last snapshot of a run folder that loads, or None."""
    paths = RunFolder(folder).snapshot_paths() if (Path(folder) / "snapshots").is_dir() else []
    for path in reversed(paths):
        try:
            return load_snapshot(path)
        except (OSError, ValueError, KeyError, ConfigError):
            continue
    return None


def run_in_sittings(config: dict, folder, device: str, key: dict, resume: bool = True) -> int:
    """Run `config` to its end in `folder`, going on from its last snapshot where `resume` and
    `folder` holds a run started with the same `key` (JSON-able) and cut off (else afresh); the
    number of sittings the run took."""
    folder = Path(folder)
    marker, count = folder / "sittings_key.json", folder / "sittings.json"
    same = resume and marker.exists() and json.loads(marker.read_text()) == json.loads(json.dumps(key))
    last = last_snapshot(folder) if same else None
    if last is not None:
        sim = Simulation.from_snapshot(last.path, device=device)
        sittings = json.loads(count.read_text())["sittings"]
        if sim.finished:  # ended in its last sitting: nothing to run
            sim.out.release()
            return sittings
        sittings += 1
    else:
        sittings = 1
        sim = Simulation(config, device=device, out=folder, overwrite=True)
        marker.write_text(json.dumps(key))
    count.write_text(json.dumps({"sittings": sittings}))
    sim.run(progress=False, figure=False)
    return sittings
