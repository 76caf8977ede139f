"""Issue 15: with several pyfmi_wrap Blocks alive, each refusal names that Block's own reason
(fmpy's logger proxy used to send every instance's messages to the last registered Block)."""
from __future__ import annotations

import pytest

from generators.fmu import cached_fmu
from pyfmi_wrap.block import Block

REASONS = [("state after the step is not finite", lambda b: b.advance(1e300)),
           ("not the current time", lambda b: b.advance(1e-8, t=5.0)),
           ("more than 10000000 samples", lambda b: b.advance(1.0))]


@pytest.mark.parametrize("n", [2, 3])
def test_each_block_gets_its_own_fmu_reason(n):
    f = cached_fmu({})
    blocks = [Block(fmu=f, sample_time=1e-9 if k == 2 else 0.0) for k in range(n)]
    for _ in range(2):  # interleaved
        for b in blocks:
            b.step(F=[1.0, 0.0, 0.0], h=1e-8)
    for k in range(n):  # the first Block made refuses first: its reason, not the newest's
        why, action = REASONS[k]
        with pytest.raises(RuntimeError, match=why):
            action(blocks[k])
    for b in blocks[1:]:  # refused without the error state: they go on
        b.step(F=[1.0, 0.0, 0.0], h=1e-8)
    for b in reversed(blocks):
        b.close()


def test_a_closed_block_does_not_take_the_messages_of_the_others():
    f = cached_fmu({})
    a, b = Block(fmu=f), Block(fmu=f)
    b.close()
    with pytest.raises(RuntimeError, match="state after the step is not finite"):
        a.advance(1e300)
    a.close()
