"""Where a record came from: the code that made it, the commit, the machine, JAX and XLA flags.

A paper-budget run takes hours on this CPU, so it is made scene by scene and may span several
processes. Records are one run when they share a provenance: the same code (`code_fingerprint`,
which ignores comments and docstrings), the same machine, device, JAX version and XLA flags. The
benchmark reruns a scene whose record was made otherwise, so the report is always of one run.
"""

from __future__ import annotations

import ast
import datetime
import functools
import hashlib
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

#: The files whose code makes a scene's record: the library and the benchmark's scene and
#: budget modules (the report, the plots and the probes only read records).
RECORD_SOURCES = ("smoothjax/**/*.py", "benchmarks/_scene.py", "benchmarks/_budget.py")

#: What must agree for two records to belong to one run.
SAME_RUN_KEYS = ("code", "machine", "device", "jax_version", "xla_flags")


def _without_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return tree


def fingerprint_sources(files: dict[str, str]) -> str:
    """A fingerprint of Python sources (path -> text) that changes with their code but not
    with their comments, docstrings or layout.

    !!! Example
        ```python
        fingerprint_sources({"a.py": "x = 1  # one"}) == fingerprint_sources({"a.py": "x = 1"})
        ```
    """
    digest = hashlib.sha256()
    for path in sorted(files):
        tree = _without_docstrings(ast.parse(files[path], filename=path))
        digest.update(path.encode() + b"\0" + ast.dump(tree).encode() + b"\0")
    return digest.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """The fingerprint of the code that makes records (`RECORD_SOURCES`) in this checkout."""
    files = {p.relative_to(ROOT).as_posix(): p.read_text()
             for pattern in RECORD_SOURCES for p in ROOT.glob(pattern)}
    return fingerprint_sources(files)


def now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def commit() -> str:
    """The checkout's commit (with '+changes' when the tree differs from it), or 'unknown'."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short=10", "HEAD"], cwd=ROOT, text=True,
                              capture_output=True, check=True, timeout=10).stdout.strip()
        # Results written by the run itself (benchmarks/results) do not make the code dirty.
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":(exclude)benchmarks/results"], cwd=ROOT, text=True,
                               capture_output=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+changes" if dirty else "")


def machine() -> dict[str, str]:
    """The machine, device, JAX version, XLA flags and Python the timings run with."""
    import jax

    from smoothjax.render import environment

    env = environment()
    return {
        "machine": (f"{platform.machine()} {platform.processor() or ''} "
                    f"{os.cpu_count()} cpus").strip(),
        "device": env["device"], "jax_version": jax.__version__, "xla_flags": env["xla_flags"],
        "python": platform.python_version(),
    }


def provenance() -> dict[str, str]:
    """A new record's `made`: date, commit, code fingerprint and `machine()`."""
    return {"date": now(), "commit": commit(), "code": code_fingerprint(), **machine()}


def same_run(made: dict[str, Any] | None, current: dict[str, Any]) -> bool:
    """Whether a record made with `made` belongs to the run of `current` (`SAME_RUN_KEYS`)."""
    return bool(made) and all(made.get(k) == current.get(k) for k in SAME_RUN_KEYS)


class CpuSteal:
    """The share of this (virtual) machine's CPU time the host gave to others between `start`
    and `share()`: the steal column of /proc/stat (Linux; None elsewhere). A shared host's steal
    slows a whole run down, so a probe's wall times are compared with it in view.

    !!! Example
        ```python
        steal = CpuSteal()
        ...  # the work timed
        steal.share()  # 0.19: a fifth of the CPU time went to other guests
        ```
    """

    def __init__(self):
        self.start = _cpu_jiffies()

    def share(self) -> float | None:
        end = _cpu_jiffies()
        if self.start is None or end is None:
            return None
        total = sum(end[:8]) - sum(self.start[:8])  # guest time is inside user time
        return (end[7] - self.start[7]) / total if total > 0 else 0.0


def _cpu_jiffies() -> list[int] | None:
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return None
    values = [int(v) for v in fields[1:]]
    return values if fields[0] == "cpu" and len(values) >= 8 else None
