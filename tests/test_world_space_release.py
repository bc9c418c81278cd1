"""A world reset frees the previous pymunk space by reference counting (issue 11, RSS creep)."""

from __future__ import annotations

import gc
import weakref

from dmarm_gym.world.world import World


def test_reset_frees_the_previous_space_without_a_gc_pass() -> None:
    w = World("office")
    for _ in range(20):  # contacts and callbacks have run in the old space
        w.step(0.3, 0.0)
    old = weakref.ref(w.space)
    gc.disable()
    try:
        w.reset(seed=1)
        assert old() is None  # pymunk's handler -> space cycle no longer keeps it alive
    finally:
        gc.enable()
    # the new space still counts contacts through its handlers
    assert w.space is not None and len(w.space._handlers) == 3
