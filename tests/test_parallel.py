import os
import resource
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest


SCRIPT = textwrap.dedent("""
    import os, sys, time
    from sgunet.parallel import spawn_pool

    def work(path):
        open(path, "w").write(str(os.getpid()))
        time.sleep(120)

    if __name__ == "__main__":
        with spawn_pool(1) as pool:
            pool.apply(work, (sys.argv[1],))
""")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_sigterm_to_the_parent_stops_the_workers(tmp_path):
    script, pid_file = tmp_path / "pool.py", tmp_path / "worker.pid"
    script.write_text(SCRIPT)
    parent = subprocess.Popen([sys.executable, str(script), str(pid_file)])
    deadline = time.time() + 60
    while not (pid_file.exists() and pid_file.read_text()) and time.time() < deadline:
        time.sleep(0.1)
    worker = int(pid_file.read_text())
    parent.send_signal(signal.SIGTERM)
    assert parent.wait(timeout=30) == 143
    deadline = time.time() + 10
    while _alive(worker) and time.time() < deadline:
        time.sleep(0.1)
    assert not _alive(worker)




FAULTS = textwrap.dedent("""
    import os, sys
    from sgunet.host_memory import keep_freed_host_memory
    from sgunet.parallel import spawn_pool
    sys.path.insert(0, sys.argv[1])
    from test_parallel import faults_of_large_tensors

    if __name__ == "__main__":
        if sys.argv[2] == "pool":  # set by the pool's initializer only
            with spawn_pool(1) as pool:
                print(os.environ.get("THP_MEM_ALLOC_ENABLE", "-"), pool.apply(faults_of_large_tensors))
        else:
            kept = keep_freed_host_memory()  # before torch, as the CLI does
            print(int(kept), os.environ.get("THP_MEM_ALLOC_ENABLE", "-"), faults_of_large_tensors())
""")
THP = Path("/sys/kernel/mm/transparent_hugepage/enabled")


def environment_without_host_memory() -> dict:
    """This process's environment less the variables ``keep_freed_host_memory`` reads or sets."""
    return {k: v for k, v in os.environ.items() if k not in ("THP_MEM_ALLOC_ENABLE", "SGUNET_HOST_MEMORY")}


def faults_of_large_tensors() -> int:
    """Minor page faults of the last 5 of 20 64 MiB tensors made one after another (above glibc's
    largest mmap threshold: fresh pages every time), with small objects that live on between them."""
    import torch
    faults, live = [], []
    for _ in range(20):
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        torch.ones(64 << 20, dtype=torch.uint8)
        faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
        live.append([str(i) for i in range(50)])
    return sum(faults[-5:])


@pytest.mark.skipif(not sys.platform.startswith("linux") or not THP.exists() or "[never]" in THP.read_text(),
                    reason="glibc's malloc and transparent huge pages")
def test_kept_host_memory_backs_large_tensors_by_huge_pages(tmp_path):
    """With glibc's and torch's defaults each 64 MiB tensor is 16k fresh 4 KiB pages; with
    ``keep_freed_host_memory`` (the CLI's setting) mostly 2 MiB pages, in the CLI's process and in a spawn
    pool's workers; ``SGUNET_HOST_MEMORY=default`` leaves the defaults."""
    script = tmp_path / "faults.py"
    script.write_text(FAULTS)

    def run(where: str, **env) -> list[str]:
        env = environment_without_host_memory() | env
        return subprocess.run([sys.executable, str(script), str(Path(__file__).parent), where], check=True,
                              capture_output=True, text=True, env=env).stdout.split()
    default, kept, pool = run("main", SGUNET_HOST_MEMORY="default"), run("main"), run("pool")
    assert default[:2] == ["0", "-"] and int(default[2]) > 5 * 10_000
    assert kept[:2] == ["1", "1"] and int(kept[2]) < int(default[2]) / 8
    assert pool[0] == "-" and int(pool[1]) < int(default[2]) / 8  # the parent set nothing


def test_the_cli_sets_host_memory_before_torch():
    code = textwrap.dedent("""
        import os, sys
        from sgunet import cli
        try:
            cli.main(["info", "sgunet_deformable_plate"])
        except SystemExit:
            pass
        print(os.environ.get("THP_MEM_ALLOC_ENABLE", "-"))
    """)
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                         env=environment_without_host_memory()).stdout
    assert out.split()[-1] == ("1" if sys.platform.startswith("linux") else "-")
