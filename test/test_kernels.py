"""vbi_ros.kernels: the ahead-of-time compile that `make test` runs before the suite.

Each case must compile the kernel of its bridge class and no other case's (two processes
compiling the same kernel would do the minute-long work twice), and together they must
cover the step of every bridge class and both envelope paths of the road."""
import pytest

pytest.importorskip("numba")

from vbi_ros import kernels  # noqa: E402

#: the step of each bridge class the simulator chooses (vbi_ros.physics._fast._run)
STEP_KERNELS = {"_fast._run_band3", "_fast._run_sine", "_fast._run_diagonal"}
#: the road: harmonic sums, concave envelope, envelope search on a rough road
ROAD_KERNELS = {"_road_fast.harmonic_derivatives", "_road_fast.envelope_concave",
                "_road_fast.window_candidates", "_road_fast.refine_newton"}


def test_each_case_compiles_its_own_step_kernel_and_all_are_covered():
    reports = []
    compiled = kernels.compile_kernels(report=lambda name, seconds, names: reports.append((name, seconds)))
    assert [name for name, _ in reports] == list(kernels.KERNEL_CASES)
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
