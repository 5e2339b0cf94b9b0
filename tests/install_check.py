"""A real install, checked from outside any checkout (docs/install.md; not run by pytest).

    .venv/bin/python tests/install_check.py [--keep]

Copies the checkout (without .venv, .git, results and caches) into a temporary folder,
creates a fresh virtual environment there, runs ``pip install .`` (no extras; pip's own
caches are reused), and then, from an empty folder with no experiments/ in it, checks:

- no line of the verbose build output warns about the license metadata;
- ``sensecost --version`` prints this checkout's version;
- the installed ``sensecost/examples/`` holds exactly the bytes of ``experiments/*.yaml``;
- ``sensecost run cliff --episodes 20 --seeds 1`` finds the shipped spec and runs;
- ``sensecost examples DIR`` copies the specs;
- ``sensecost run cliff --backend dask`` exits 2 and says to install sensecost[dask].

Prints one line per check and exits 1 if any fails.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SKIP = {
    ".venv",
    ".git",
    "results",
    ".sensecost",
    "build",
    "dist",
    ".hypothesis",
    ".pytest_cache",
    ".ruff_cache",
    "__pycache__",
}


def copy_checkout(dest: Path) -> None:
    def ignore(folder, names):
        return [n for n in names if n in SKIP or n.endswith(".egg-info")]

    shutil.copytree(REPO, dest, ignore=ignore)


def run(cmd, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kwargs)


def main() -> int:
    keep = "--keep" in sys.argv
    root = Path(tempfile.mkdtemp(prefix="sensecost-install-"))
    results: list[tuple[str, bool, str]] = []

    def check(name: str, ok: bool, detail: str = "") -> None:
        results.append((name, ok, detail))
        print(
            f"{'ok  ' if ok else 'FAIL'} {name}{': ' + detail if detail and not ok else ''}",
            flush=True,
        )

    try:
        src, venv, work = root / "src", root / "venv", root / "work"
        copy_checkout(src)
        work.mkdir()
        t0 = time.perf_counter()
        made = run([sys.executable, "-m", "venv", venv])
        check("python -m venv", made.returncode == 0, made.stderr[-500:])
        pip = venv / "bin" / "pip"
        installed = run([pip, "install", "-v", "."], cwd=src)
        log = installed.stdout + installed.stderr
        (root / "install.log").write_text(log)
        seconds = time.perf_counter() - t0
        check(f"pip install . ({seconds:.0f} s)", installed.returncode == 0, log[-2000:])
        license_lines = [
            line
            for line in log.splitlines()
            if "license" in line.lower() and ("warn" in line.lower() or "deprecat" in line.lower())
        ]
        check("no license metadata warning", not license_lines, "\n".join(license_lines[:5]))
        exe = venv / "bin" / "sensecost"
        env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"}
        env["COLUMNS"] = "80"

        version = run([exe, "--version"], cwd=work, env=env)
        sys.path.insert(0, str(REPO))
        import sensecost

        check(
            "sensecost --version",
            version.returncode == 0
            and version.stdout.split()[:2] == ["sensecost", sensecost.__version__],
            version.stdout + version.stderr,
        )

        where = run(
            [
                venv / "bin" / "python",
                "-c",
                "import importlib.util, pathlib; "
                "print(pathlib.Path(importlib.util.find_spec('sensecost').origin).parent"
                " / 'examples')",
            ],
            cwd=work,
            env=env,
        )
        shipped = Path(where.stdout.strip())
        expected = {p.name: p.read_bytes() for p in (src / "experiments").glob("*.yaml")}
        found = {p.name: p.read_bytes() for p in shipped.glob("*.yaml")} if shipped.is_dir() else {}
        check(
            "shipped examples are experiments/*.yaml, byte for byte",
            "site-packages" in str(shipped) and found == expected and bool(found),
            f"{shipped}: {sorted(found)} vs {sorted(expected)}",
        )

        ran = run(
            [exe, "run", "cliff", "--episodes", "20", "--seeds", "1", "--no-tidy", "--jobs", "1"],
            cwd=work,
            env=env,
        )
        check(
            "sensecost run cliff (outside a checkout)",
            ran.returncode == 0 and (work / "results").is_dir(),
            ran.stdout[-1500:] + ran.stderr[-1500:],
        )

        copied = run([exe, "examples", "specs"], cwd=work, env=env)
        got = {p.name: p.read_bytes() for p in (work / "specs").glob("*.yaml")}
        check(
            "sensecost examples DIR",
            copied.returncode == 0 and got == expected,
            copied.stdout + copied.stderr,
        )

        dask = run(
            [exe, "run", "cliff", "--backend", "dask", "--episodes", "20", "--seeds", "1"],
            cwd=work,
            env=env,
        )
        text = " ".join((dask.stdout + dask.stderr).split())
        check(
            "--backend dask without Dask: exit 2, install sensecost[dask]",
            dask.returncode == 2 and "install sensecost[dask]" in text and "Traceback" not in text,
            text[-1500:],
        )
    finally:
        if keep:
            print(f"kept {root}")
        else:
            shutil.rmtree(root, ignore_errors=True)
    failed = [name for name, ok, _ in results if not ok]
    print(f"{len(results) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
