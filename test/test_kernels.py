"""vbi_ros.kernels: the ahead-of-time compile that `make test` runs before the suite.

Each case must compile the kernel of its bridge class and no other case's (two processes
compiling the same kernel would do the minute-long work twice), and together they must
cover the step of every bridge class and both envelope paths of the road."""
import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("numba")

from ros_helpers import processes_with  # noqa: E402
from vbi_ros import kernels  # noqa: E402

#: the step of each bridge class the simulator chooses (vbi_ros.physics._fast._run)
STEP_KERNELS = {"_fast._run_band3", "_fast._run_modal_fe", "_fast._run_sine", "_fast._run_diagonal"}
#: the road: harmonic sums, concave envelope, envelope search on a rough road
ROAD_KERNELS = {"_road_fast.harmonic_derivatives", "_road_fast.envelope_concave",
                "_road_fast.window_candidates", "_road_fast.refine_newton"}


def test_each_case_compiles_its_own_step_kernel_and_all_are_covered():
    reports = []
    compiled = kernels.compile_kernels(report=lambda name, seconds, names: reports.append((name, seconds)))
    assert sorted(name for name, _ in reports) == sorted(kernels.KERNEL_CASES)    # as they finish
    assert all(seconds > 0 for _, seconds in reports)
    steps = {name: STEP_KERNELS.intersection(names) for name, names in compiled.items()}
    assert all(len(s) == 1 for s in steps.values()), steps            # one step kernel per case
    assert set().union(*steps.values()) == STEP_KERNELS, steps        # every class, none twice
    assert ROAD_KERNELS <= set().union(*compiled.values()), compiled


def test_bad_jobs_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        kernels.main(["--jobs", "0"])
    assert exc.value.code == 2
    assert "--jobs must be >= 1, got 0" in capsys.readouterr().err


@pytest.mark.parametrize("signum, group", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["ctrl-c to the group", "sigterm"])
def test_an_interrupt_ends_every_process_quietly(tmp_path, signum, group):
    """Ctrl-C (SIGINT to the process group) or SIGTERM to the process while the kernels
    compile (an empty cache), at any moment of the start-up: exit 130, one line on
    stderr, no traceback, no case process left."""
    marker = str(tmp_path / "cache")
    env = dict(os.environ, NUMBA_CACHE_DIR=marker)
    for delay in (0.0, 3.0):
        proc = subprocess.Popen([sys.executable, "-m", "vbi_ros.kernels"], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            assert "compiling" in proc.stdout.readline()
            time.sleep(delay)                               # cases starting, then compiling
            if group:
                os.killpg(proc.pid, signum)
            else:
                os.kill(proc.pid, signum)
            out, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 130, (delay, out, err)
        assert "Traceback" not in err, err
        assert err.strip().splitlines() == ["vbi_ros kernels: interrupted (what finished is cached; a run "
                                            "compiles the rest)"], err
        assert processes_with(marker) == [], (delay, "case processes left running")


def test_a_failed_prebuilt_build_is_a_warning_and_runs_keep_numba(monkeypatch, tmp_path, capsys):
    """Without a C compiler (or any other build failure) the kernels are still compiled and
    cached, and the command succeeds with a warning: runs then use numba, as before."""
    from vbi_ros.physics import _prebuilt

    def fail(*args, **kwargs):
        raise RuntimeError("kernel case 'prebuilt' failed (exit 1):\nerror: command 'gcc' failed: No such file")

    from vbi_ros.nodes import launcher

    monkeypatch.setattr(launcher, "install", lambda: None)        # keep pytest's own signal handlers
    monkeypatch.setattr(kernels, "compile_kernels", lambda *a, **k: {})
    monkeypatch.setattr(kernels, "build_prebuilt", fail)
    monkeypatch.setattr(_prebuilt, "module_path", lambda directory=None: tmp_path / "absent.so")
    assert kernels.main([]) == 0
    err = capsys.readouterr().err
    assert "warning: the prebuilt module was not built (error: command 'gcc' failed: No such file)" in err
    assert "Traceback" not in err
