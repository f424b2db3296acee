"""Time several versions of warpsph in one call: tools/bench.py run from each version's own copy.

    python tools/bench_versions.py export main tree-packed-nodes      # here, where the git history is
    python tools/bench_versions.py run main tree-packed-nodes main -- --device cuda:0 --sizes 8388608 \
        --order cell --gravity-sizes 1048576                          # on the GPU machine, carrying .versions

`export` writes each git ref's tracked files into .versions/<ref> (git-ignored), so that the
copies travel to a machine that has the working tree but not the history. `run` runs each copy's
own tools/bench.py, one after another in a fresh process (each imports its own warpsph), with
the arguments after `--`, and prints each version's summary lines ("N = ...", "gravity N = ...")
as they come and all of them together at the end; naming a version twice times it again (the
spread between the two is the noise of the card). Each version's whole report goes to
.versions/<ref>.log. Timings compare only within one call on one card (tools/BENCH_NOTES.md).
"""

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VERSIONS = ROOT / ".versions"


def folder_name(ref: str) -> str:
    """A folder name for a git ref: letters, digits, '.', '_' and '-' only."""
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in ref)


def export(refs: list[str]) -> int:
    for ref in refs:
        target = VERSIONS / folder_name(ref)
        if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet", ref + "^{commit}"],
                          capture_output=True).returncode != 0:
            print(f"bench_versions: {ref!r} is not a git ref of this checkout", file=sys.stderr)
            return 2
        if target.exists():
            subprocess.run(["rm", "-rf", str(target)], check=True)
        target.mkdir(parents=True)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(target)], input=archive, check=True)
        print(f"bench_versions: {ref} -> {target}")
    return 0


def summary_lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if line.strip().startswith(("N = ", "gravity N = "))]


def run(refs: list[str], bench_args: list[str]) -> int:
    missing = [ref for ref in refs if not (VERSIONS / folder_name(ref) / "tools" / "bench.py").exists()]
    if missing:
        print(f"bench_versions: no copy of {', '.join(missing)} in {VERSIONS}: run `export` first",
              file=sys.stderr)
        return 2
    collected = []
    for turn, ref in enumerate(refs):
        copy = VERSIONS / folder_name(ref)
        done = subprocess.run([sys.executable, str(copy / "tools" / "bench.py"), *bench_args],
                              capture_output=True, text=True)
        (VERSIONS / f"{folder_name(ref)}.log").write_text(done.stdout + done.stderr)
        lines = summary_lines(done.stdout) or [f"bench.py stopped with exit status {done.returncode}: "
                                               + (done.stderr.strip().splitlines() or ["no output"])[-1]]
        for line in lines:
            collected.append(f"{turn + 1}. {ref}: {line}")
            print(collected[-1], flush=True)
    print("\n".join(["", "# all versions, in the order run", *collected]))
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    bench_args = argv[argv.index("--") + 1:] if "--" in argv else []
    ours = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=("export", "run"))
    parser.add_argument("refs", nargs="+", help="git refs (export) or exported versions (run)")
    args = parser.parse_args(ours)
    return export(args.refs) if args.action == "export" else run(args.refs, bench_args)


if __name__ == "__main__":
    sys.exit(main())
