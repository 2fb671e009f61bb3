"""Where tasks run (``spikekal.api.cluster``): in process in submission order, a task's
failure its own result, the runner's options checked. The Dask runner's tests are in
tests/api/test_exploration.py and tests/commands/test_reproduce.py (slow suite)."""
import os
import signal
import time

import pytest

from spikekal.api.cluster import SerialRunner, open_runner, run_all, run_task
from spikekal.errors import UserError


def _square(x):
    if x == 3:
        raise UserError("three is not allowed")
    if x == 4:
        return 1 / 0
    return x * x


def test_a_tasks_failure_is_its_result():
    assert run_task(_square, 2).value == 4 and run_task(_square, 2).ok
    user = run_task(_square, 3)
    assert (user.ok, user.error, user.user_error) == (False, "three is not allowed", True)
    fault = run_task(_square, 4)
    assert not fault.ok and not fault.user_error
    assert fault.error.startswith("ZeroDivisionError: division by zero (test_cluster.py:")


def test_in_process_tasks_run_once_each_in_submission_order():
    runner = SerialRunner()
    for key, x in (("b", 2), ("a", 1), ("b", 9), ("c", 3)):
        runner.submit(key, _square, x)
    done = [runner.next_done() for _ in range(runner.pending)]
    assert [(k, r.value) for k, r in done] == [("b", 4), ("a", 1), ("c", None)]
    assert runner.pending == 0


def test_run_all_gives_every_task_its_result():
    with open_runner(workers=1) as runner:
        results = dict(run_all(runner, _square, [1, 2, 3, 5]))
    assert {k: r.value for k, r in results.items()} == {1: 1, 2: 4, 3: None, 5: 25}
    assert results[3].error == "three is not allowed"


@pytest.mark.parametrize("workers, scheduler, words", [
    (0, None, "--workers must be at least 1, got 0"),
    (True, None, "--workers must be at least 1"),
    (2, "tcp://127.0.0.1:1", "--workers is for a local cluster"),
])
def test_bad_runner_options(workers, scheduler, words):
    with pytest.raises(UserError, match=words), open_runner(workers, scheduler):
        pass


def test_a_local_workers_ignore_ctrl_c():
    # Ctrl-C reaches the whole process group; only the client answers it, so a worker
    # that gets SIGINT keeps running (the same process) and still takes tasks
    with open_runner(workers=2) as runner:
        before = runner.client.run(os.getpid)
        for pid in before.values():
            os.kill(pid, signal.SIGINT)
        time.sleep(1.0)
        assert runner.client.run(os.getpid) == before
        runner.submit("sum", sum, [1, 2, 3])
        assert runner.next_done()[1].value == 6
