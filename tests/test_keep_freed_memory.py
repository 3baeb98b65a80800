"""runner.keep_freed_memory: a block freed by one step is reused by the next without faulting
its pages in again (the kernel share of a campaign step, research/step_performance/README.md, "One step of the 30 %
rheometer, measured").  Each case runs in a fresh interpreter, so the test process's own
allocator keeps glibc's defaults."""

import subprocess
import sys

import pytest

CHILD = r"""
import os, resource, sys
from squirm.runner import keep_freed_memory
took = keep_freed_memory()
n = 64 * 2**20                      # 64 MiB: far above glibc's default mmap threshold
b = bytearray(n); b[::4096] = b"x" * len(b[::4096]); del b   # touch every page, free
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
b = bytearray(n); b[::4096] = b"y" * len(b[::4096])
print(int(took), resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
"""


def _faults(defaults: bool) -> tuple[int, int]:
    env = {"SQUIRM_GLIBC_DEFAULTS": "1" if defaults else "0", "PATH": "/usr/bin:/bin"}
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, check=True)
    took, faults = map(int, r.stdout.split())
    return took, faults


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_freed_block_is_reused_without_page_faults():
    took, faults = _faults(defaults=False)
    took_default, faults_default = _faults(defaults=True)
    assert took == 1 and took_default == 0
    pages = 64 * 2**20 // 4096
    # glibc's defaults: the 64 MiB block is unmapped on free and its 16 384 pages fault in again
    assert faults_default > pages // 2
    # kept: the second block is the first one's memory, already mapped
    assert faults < pages // 20


def _refaults_in_a_worker_thread():
    """Run on a sweep's worker, in the thread that runs points: 128 MiB freed and taken again."""
    import resource

    from squirm.runner import keep_freed_memory

    keep_freed_memory()  # as run_point -> run_scene does
    n = 128 * 2**20  # above a thread arena's 64 MiB heap: mmap'd there whatever mallopt says
    b = bytearray(n)
    b[::4096] = b"x" * len(b[::4096])
    del b
    f0 = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
    b = bytearray(n)
    b[::4096] = b"y" * len(b[::4096])
    with open("/proc/self/environ", "rb") as f:  # what the process had when it started
        at_exec = dict(kv.split(b"=", 1) for kv in f.read().split(b"\0") if b"=" in kv)
    return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - f0, at_exec.get(b"MALLOC_ARENA_MAX")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's arenas")
def test_a_sweep_worker_thread_reuses_a_freed_block_without_page_faults(tmp_path, monkeypatch):
    """The campaign's workers: MALLOC_ARENA_MAX=1 must be in the worker's environment when it
    starts (sweep.worker_environ); without it the point's thread arena refaults every block."""
    from squirm.studies import sweep

    spec = tmp_path / "spec.toml"
    spec.write_text('scene = "rheometer"\nseeds = 1\n[fixed]\ngrid = 20\nradius = 0.08\nsteps = 1\nn = 2\n')
    _, points = sweep.load_spec(spec)
    seen = {}

    def probe(key):
        def on_start(client):
            seen[key] = client.submit(_refaults_in_a_worker_thread, pure=False).result()
        return on_start

    pages = 128 * 2**20 // 4096
    monkeypatch.delenv("MALLOC_ARENA_MAX", raising=False)  # the Nanny writes it into os.environ
    real = sweep.worker_environ
    monkeypatch.setattr(sweep, "worker_environ", lambda env: {k: v for k, v in real(env).items()
                                                             if k != "MALLOC_ARENA_MAX"})
    sweep.run_sweep(points, tmp_path / "without", workers=1, on_start=probe("without"))
    monkeypatch.setattr(sweep, "worker_environ", real)
    sweep.run_sweep(points, tmp_path / "with", workers=1, on_start=probe("with"))
    faults, arena = seen["without"]
    assert arena is None and faults > pages // 2  # the thread's arena mmap'd the block and gave it back
    faults, arena = seen["with"]
    assert arena == b"1" and faults < pages // 20  # the main arena's heap kept it
