"""A run longer than one sitting: started once, then continued from its last snapshot.

Where a machine is lent for minutes at a time (a GPU call with a time limit, a batch slot), a long
run is cut off wherever the limit falls. `run_in_sittings` starts the run in its folder the first
time, keeping beside it a key (whatever must match for the run to be the same: the code's
version, the device, the configuration); each later call with the same key goes on from the last
snapshot that loads (one cut off mid-write does not) instead of starting again. A restart repeats
the run exactly on one device (tests/test_restart.py), so the run ends as one sitting's would.
Where the user judges a change of code or card not to alter the run, `across` lets it go on
anyway, and each sitting's key is kept beside it (sitting_keys).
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


def run_in_sittings(config: dict, folder, device: str, key: dict, resume: bool = True, across: tuple = ()) -> int:
    """Run `config` to its end in `folder`, going on from its last snapshot where `resume` and
    `folder` holds a run started with the same `key` (JSON-able) and cut off (else afresh); the
    number of sittings the run took. `across`: key fields that may differ from the run's (e.g.
    "code", "device": go on under other code or on another card, where the user judges the run the
    same); each sitting's key is kept (sitting_keys)."""
    folder = Path(folder)
    marker, count = folder / "sittings_key.json", folder / "sittings.json"
    key = json.loads(json.dumps(key))
    started = json.loads(marker.read_text()) if resume and marker.exists() else None
    same = started is not None and key_matches(started, key, across) and set(started) == set(key)
    last = last_snapshot(folder) if same else None
    if last is not None:
        sim = Simulation.from_snapshot(last.path, device=device)
        keys = sitting_keys(folder)
        if sim.finished:  # ended in its last sitting: nothing to run
            sim.out.release()
            return len(keys)
        keys.append(key)
    else:
        keys = [key]
        sim = Simulation(config, device=device, out=folder, overwrite=True)
        marker.write_text(json.dumps(key))
    count.write_text(json.dumps({"sittings": len(keys), "keys": keys}))
    sim.run(progress=False, figure=False)
    return len(keys)


def key_matches(record: dict, key: dict, across: tuple = ()) -> bool:
    """Whether `record` holds every field of `key` with its value, those named in `across` aside."""
    return all(record.get(k) == v for k, v in key.items() if k not in across)


def sitting_keys(folder) -> list[dict]:
    """The key of each sitting of the run in `folder` (a record without them: the first key, each)."""
    folder = Path(folder)
    record = json.loads((folder / "sittings.json").read_text())
    return record.get("keys") or [json.loads((folder / "sittings_key.json").read_text())] * record["sittings"]
