"""``pipeline.processes.in_processes``: calls run in other processes, each with its share of
the cores, and a call that raises is handed back, not raised."""

import os

from skincal.pipeline.processes import in_processes


def test_calls_run_in_spawned_workers_with_their_share_of_threads():
    results = list(in_processes(os.getenv, [("OMP_NUM_THREADS",), ("SKINCAL_NO_SUCH",)], jobs=2))
    assert len(results) == 2 and all(error is None for _, _, error in results)
    found = {item[0]: value for item, value, _ in results}
    assert found["SKINCAL_NO_SUCH"] is None
    assert found["OMP_NUM_THREADS"] == str(max(1, (os.cpu_count() or 1) // 2))
    pids = {value for _, value, _ in in_processes(os.getpid, [(), ()], jobs=2)}
    assert os.getpid() not in pids


def test_a_failing_call_is_yielded_with_its_error():
    results = {
        item[0]: (value, error) for item, value, error in in_processes(int, [("7",), ("x",)], 2)
    }
    assert results["7"] == (7, None)
    assert isinstance(results["x"][1], ValueError)
    # in this process with one job, the same contract
    ((item, value, error),) = in_processes(int, [("x",)], jobs=1)
    assert value is None and isinstance(error, ValueError)
