"""Replay of a chunk of a record: its IMU samples through the bridge and the pipeline as a block.

One sample at a time, an 819.2 Hz record spends most of its replay in per-sample Python (the
bridge's and the pipeline's checks, the front end's sums, the output timers), not in the filter.
Here a chunk's samples go to :meth:`mavnav.pipeline.Pipeline.imu_block` at once, and the chunk is
then walked from one sample where something happens to the next: a predict (204.8 Hz), an
output falling due (a bisection of the block's times, not a question at every sample), the
replay's timer tick, another sensor's message. Each runs where it ran in the sample-by-sample
replay, in the same order, so the output record is the same bit for bit
(tests/mavnav/logs/test_replay.py). What the block path does not cover (the filter not yet
started, saturation, gaps, a parameter change on probation, …) goes sample by sample, up to the
next message, and the block path is tried again from there.
"""

from __future__ import annotations

from bisect import bisect_left

from mavnav.logs.imu_block import ImuBlock


def replay_imu_sample(bridge, clock, sample) -> None:
    """One sample as the live run takes it (the clock at its time, at least)."""
    clock.set_us(max(clock.now_us(), sample.t_us))
    bridge.on_imu(sample)


def replay_chunk(bridge, clock, block: ImuBlock, messages: list, counted: int, tick_every: int, on_message,
                 blocks: bool = True) -> int:
    """``block``'s samples (the first is the replay's ``counted + 1``-th) and ``messages``
    (``(after, stamp, message)``: after the sample of index ``after``, see
    :func:`mavnav.logs.tlog_blocks.read_sensor_chunks`; ``on_message(stamp, message)`` takes one),
    with the bridge's :meth:`tick` after every ``tick_every``-th sample of the replay. Returns the
    samples the block path took (``blocks`` False: none, all one by one)."""
    n, s, m = len(block), 0, 0           # s: the first sample not taken; m: the next message
    while m < len(messages) and messages[m][0] < 0:
        on_message(*messages[m][1:])
        m += 1
    while s < n:
        run = _block_run(bridge, block.rows(slice(s, n))) if blocks else None
        if run is not None:
            _walk(bridge, clock, block.rows(slice(s, n)), run, [(a - s, t, msg) for a, t, msg in messages[m:]],
                  counted + s, tick_every, on_message)
            return n - s
        stop = messages[m][0] if m < len(messages) else n - 1
        for i in range(s, stop + 1):
            replay_imu_sample(bridge, clock, block.sample(i))
            if (counted + i + 1) % tick_every == 0:
                bridge.tick()
        s = stop + 1
        while m < len(messages) and messages[m][0] < s:
            on_message(*messages[m][1:])
            m += 1
    return 0


def _block_run(bridge, part: ImuBlock):
    """The pipeline's run of ``part``, or None if the bridge or the pipeline must see each sample."""
    probation = bridge.probation
    if (probation.keeping or probation.guard.on_probation or bridge.health.imu_saturated
            or any(recorder is not probation for recorder in bridge.recorders)):
        return None   # a copy keeps samples, a rollback could replace the pipeline, a saturation is clearing
    return bridge.pipeline.imu_block(part)


def _walk(bridge, clock, part: ImuBlock, run, messages: list, counted: int, tick_every: int, on_message) -> None:
    """From each sample where something happens to the next, in the sample-by-sample order:
    the pipeline's predict, the outputs due, the tick, then the messages that came after it."""
    n, times = len(part), part.t_us.tolist()
    next_tick = tick_every - 1 - counted % tick_every
    m = 0
    due = bisect_left(times, bridge.next_output_us())   # the first sample an output falls due at
    while True:
        after = messages[m][0] if m < len(messages) else n
        k = min(run.next_predict(), next_tick, after, due)
        if k >= n:
            break
        clock.set_us(max(clock.now_us(), times[k]))
        bridge.health.seen("imu", times[k])
        sample = run.advance(k)
        if k == due:
            bridge.imu_outputs(sample)
        if k == next_tick:
            bridge.tick()
            next_tick += tick_every
        while m < len(messages) and messages[m][0] == k:
            on_message(*messages[m][1:])
            m += 1
        # only an output sent, the tick or a message can move the next due time; never back past k
        due = bisect_left(times, bridge.next_output_us(), k + 1)
    clock.set_us(max(clock.now_us(), times[-1]))
    bridge.health.seen("imu", times[-1])
    run.advance(n - 1)
