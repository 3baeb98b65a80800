"""runner.keep_freed_memory: a block freed by one step is reused by the next without faulting
its pages in again (the kernel share of a campaign step, README "One step of the 30 %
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
