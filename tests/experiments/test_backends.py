"""Backends: workers get exactly the driver's modules, learned W and history included."""

import dataclasses

import numpy as np
import pytest

from modarb.experiments import load_trials, run_sweep
from modarb.experiments.backends import modules_from_payload, modules_payload


@pytest.fixture(scope="session")
def modules9_wh(modules9):
    """modules9 with (made-up) learned W and a history record, as after 'modarb wlearn'."""
    w = {n: np.linspace(0.0, 50.0, modules9.tables[n].shape[0]) for n in modules9.names}
    return modules9.evolve(learned_w=w, record={"kind": "w-learning", "episodes": 1})


def test_the_payload_carries_learned_w_and_history(modules9_wh):
    back = modules_from_payload(modules_payload(modules9_wh))
    assert back.checksum == modules9_wh.checksum
    assert back.history == modules9_wh.history
    for n in modules9_wh.names:
        np.testing.assert_array_equal(back.learned_w[n], modules9_wh.learned_w[n])
        np.testing.assert_array_equal(back.tables[n], modules9_wh.tables[n])


def test_a_payload_of_another_set_is_refused(modules9_wh, modules9):
    payload = modules_payload(modules9_wh)
    payload["checksum"] = modules9.checksum
    with pytest.raises(RuntimeError, match="checksum"):
        modules_from_payload(payload)


@pytest.mark.slow
def test_two_worker_processes_play_w_learned_modules_like_one(modules9_wh, tiny, tmp_path):
    cfg = dataclasses.replace(tiny, arbitrators=("w-learning", "combination"))
    one = load_trials(run_sweep(cfg, modules9_wh, tmp_path / "one"))
    two = run_sweep(dataclasses.replace(cfg, workers=2), modules9_wh, tmp_path / "two")
    assert load_trials(two).equals(one)


def test_one_ahead_keeps_order_and_computes_the_next_item_while_the_caller_works():
    import threading

    from modarb.experiments.backends import _one_ahead

    started: list[int] = []
    gate = threading.Event()

    def fn(x: int) -> int:
        started.append(x)
        if x == 1:
            gate.set()  # item 1 runs while the caller still holds item 0
        return 10 * x

    out = []
    for r in _one_ahead(fn, range(4)):
        if r == 0:
            assert gate.wait(timeout=10)
        out.append(r)
    assert out == [0, 10, 20, 30] and started == [0, 1, 2, 3]
    assert list(_one_ahead(fn, [])) == []


def test_an_interrupted_pool_with_half_a_result_in_its_pipe_lets_its_manager_thread_end(
    modules5,
):
    """A worker terminated while it sends a result leaves half a message in the result
    pipe; the pool's management thread, blocked reading the rest, must still end when the
    backend is left on an interruption (else the interpreter's exit hook waits for ever)."""
    import os
    import struct

    from modarb.domain import WorldConfig
    from modarb.experiments.backends import LocalBackend

    backend = LocalBackend(modules5, WorldConfig(size=5), workers=2)
    manager = writer = None
    try:
        with pytest.raises(KeyboardInterrupt), backend:
            pool = backend._pool
            assert pool.submit(os.getpid).result(timeout=120) > 0  # workers and manager up
            manager = pool._executor_manager_thread
            writer = pool._result_queue._writer
            # A header announcing 1 MiB, then 100 bytes of it: the manager wakes, reads the
            # header and waits for bytes no live process will write.
            os.write(writer.fileno(), struct.pack("!i", 1 << 20) + b"x" * 100)
            raise KeyboardInterrupt
        manager.join(timeout=30)
        assert not manager.is_alive()
    finally:
        if manager is not None and manager.is_alive():
            writer.close()  # free the thread, so that this test process can exit
