"""The recorder's node and its receive path: subscriptions taken by a loop of its own.

rclpy's executors cost 50-250 us of CPU per callback here (docs/bags.md), far more than taking
a message, so the data subscriptions are not executor callbacks. The node's parameters and topic
discovery run on a SingleThreadedExecutor thread; the main thread waits on a wait set of the
data subscriptions only and, after each wake, takes everything DDS holds, at most every
`take_period` seconds. Each message is stamped with the time DDS received it (not the time it is
taken), so batching costs no accuracy: on system time that is the receipt time itself, under sim
time the `/clock` value current at that receipt (`SimClock`), or the message's own header stamp
when that is ahead of it (by at most MAX_STAMP_LEAD): a message stamped t in sim time was received
when sim time had reached t, so `/clock` need not be as fast as the fastest stream.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import struct
import sys
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.type_support import check_for_type_support

from palm_common.params import ParamSpec, ProjectNode

from .bag_cli import StopFlag
from .bag_format import BagError, TopicRecord, TopicSelection, message_class, request_qos, type_hash
from .bag_ros import qos_profile, qos_record
from .bag_writer import QueuedBagWriter

CLOCK_TOPIC = "/clock"
#: How far (ns of sim time) a message's header stamp may be ahead of the last /clock to be its
#: log_time: one period of the slowest /clock the simulator offers (1 Hz); a stamp further ahead
#: is not trusted (a replayed or wrong stamp), and the message gets the /clock time.
MAX_STAMP_LEAD = 1_000_000_000
# The node's parameter table (palm_common.param_spec)
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("discovery_period", 0.1, "seconds between looks for new topics", 0.02, 10.0),
    ParamSpec(
        "chunk_interval",
        1.0,
        "longest time (s) a message waits in an open chunk; bounds what a SIGKILL loses",
        0.05,
        10.0,
    ),
    ParamSpec(
        "take_period",
        0.01,
        "shortest time (s) between two takes of what DDS holds; longer is "
        "cheaper per message, stamps do not depend on it",
        0.0,
        0.2,
    ),
)
SPLIT_WAIT = 10.0  # s the output parameter's answer waits for the take loop to split
LAG_WARNING_NS = 1_000_000_000  # a message taken this long after DDS received it: falling behind
WARNING_INTERVAL = 5.0  # s between two "falling behind" warnings


class _TakenByRecorder(CallbackGroup):
    """The data subscriptions: the recorder's own loop takes them, an executor never does."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class SimClock:
    """The recorder's ROS clock under sim time, at any DDS receipt time (system ns).

    It reads the latest `/clock` received at or before that time, which is what a sim-time
    node's clock reads the moment a message arrives, whenever the message is taken; 0 before
    the first `/clock` (as rosbag2). The history kept covers the longest stall between takes.
    """

    KEEP = 50_000  # /clock receipts kept (100 s of a 500 Hz wall-time /clock)

    def __init__(self) -> None:
        self._received: list[int] = []
        self._sim: list[int] = []

    def add(self, received_ns: int, data: bytes) -> int:
        """Records one serialized rosgraph_msgs/Clock received at `received_ns`; returns its ns."""
        sec, nanosec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
        sim_ns = sec * 1_000_000_000 + nanosec
        if self._received and received_ns < self._received[-1]:
            received_ns = self._received[-1]  # DDS receipt times of one reader never go back
        self._received.append(received_ns)
        self._sim.append(sim_ns)
        if len(self._received) > 2 * self.KEEP:
            del self._received[: self.KEEP], self._sim[: self.KEEP]
        return sim_ns

    def at(self, received_ns: int) -> int:
        i = bisect.bisect_right(self._received, received_ns)
        return self._sim[i - 1] if i else 0


class BagRecorder(ProjectNode):
    """Subscribes to selected topics as they appear; its take loop queues every message."""

    def __init__(self, selection: TopicSelection, writer: QueuedBagWriter, use_sim_time: bool):
        super().__init__("bag_record", sim_time_default=False)  # ros2 bag's: --use-sim-time
        self.declare_table(PARAMETERS, apply=self._apply_parameters)
        self.selection = selection
        self.writer = writer
        writer.chunk_interval = self.get_parameter("chunk_interval").value
        self.declare_parameter(
            "output",
            str(writer.writer.bag_dir),
            ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING,
                description="the bag folder being written; set a new one (absent or empty) to "
                "close this bag complete and go on in that one (a split, e.g. between trials)",
            ),
        )
        self.add_on_set_parameters_callback(self._check_output)
        self.add_post_set_parameters_callback(self._split)
        self.take_period = self.get_parameter("take_period").value
        self.sim_clock = (
            SimClock() if use_sim_time or self.get_parameter("use_sim_time").value else None
        )
        self.subscriptions_by_topic: dict[str, object] = {}
        self._group = _TakenByRecorder()
        self._added: list[str] = []  # subscribed topics the take loop has not seen yet
        self._split_to: tuple[Path, threading.Event] | None = None  # a split for the take loop
        self._added_lock = threading.Lock()
        self._wake = _rclpy.GuardCondition(self.context.handle)
        self._skipped: set[str] = set()
        # Loading a message type (Python modules and C type support) takes 0.1-0.5 s here; a
        # loader thread does it, so discovery never stalls (docs/bags.md).
        self._loader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="type_loader")
        self._types: dict[str, Future] = {}
        # Discovery runs on the steady clock: under sim time, before /clock exists, a ROS timer
        # would never fire.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(
            self.get_parameter("discovery_period").value, self.discover, clock=self._steady
        )

    def _apply_parameters(self, changes: dict[str, float]) -> None:
        if "chunk_interval" in changes:
            self.writer.chunk_interval = changes["chunk_interval"]
        if "take_period" in changes:
            self.take_period = changes["take_period"]
        if "discovery_period" in changes:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(
                changes["discovery_period"], self.discover, clock=self._steady
            )

    def _check_output(self, params) -> SetParametersResult:
        for param in params:
            if param.name != "output":
                continue
            if param.type_ != param.Type.STRING or not param.value:
                return SetParametersResult(successful=False, reason="output: a folder path")
            folder = Path(param.value)
            if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
                return SetParametersResult(
                    successful=False,
                    reason=f"output: '{folder}' already exists and is not an empty folder",
                )
        return SetParametersResult(successful=True)

    def _split(self, params) -> None:
        for param in params:
            if param.name == "output":
                # The take loop takes everything DDS received before this moment into the old
                # bag, then queues the split; the writer closes the bag when it gets there
                # (seconds later under load: the answer does not wait for that).
                queued = threading.Event()
                with self._added_lock:
                    self._split_to = (Path(param.value), queued)
                self._wake.trigger_guard_condition()
                if not queued.wait(SPLIT_WAIT):
                    self.get_logger().warning(
                        f"the take loop has not split within {SPLIT_WAIT:.0f} s; it will"
                    )
                self.get_logger().info(f"splitting: recording to {param.value}")

    def take_split(self) -> tuple[Path, threading.Event] | None:
        """The split asked for since the last call (the take loop's), if any."""
        with self._added_lock:
            split, self._split_to = self._split_to, None
        return split

    def discover(self) -> None:
        """Subscribes to every newly seen selected topic that has a publisher (and, under sim
        time, to /clock for the stamps even when it is not recorded)."""
        for name, types in self.get_topic_names_and_types():
            recorded = self.selection.matches(name)
            for_clock = name == CLOCK_TOPIC and self.sim_clock is not None
            if (
                name in self.subscriptions_by_topic
                or name in self._skipped
                or not (recorded or for_clock)
            ):
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # QoS is learnt from publishers: wait for one
            if len(types) != 1:
                self._skip(name, f"it has several types {types}")
                continue
            try:
                msg_type = self._loaded_type(types[0])
            except BagError as err:
                self._skip(name, str(err))
                continue
            if msg_type is None:
                continue  # still loading: subscribed at a later look
            offers = [qos_record(p.qos_profile) for p in publishers]
            # Keep-all: DDS holds (and acknowledges) every sample until we take it.
            request = dataclasses.replace(request_qos(offers), history="keep_all")
            if recorded:
                self.writer.add_topic(TopicRecord(name, types[0], offers, type_hash(types[0])))
            self.subscriptions_by_topic[name] = self.create_subscription(
                msg_type,
                name,
                _never_called,
                qos_profile(request),
                raw=True,
                callback_group=self._group,
            )
            with self._added_lock:
                self._added.append(name)
            self._wake.trigger_guard_condition()
            what = "recording" if recorded else "stamping with"
            self.get_logger().info(
                f"{what} {name} ({types[0]}, {request.reliability}, {request.durability})"
            )

    def _loaded_type(self, type_name: str):
        """The message class once the loader thread has it (None until then; BagError if
        unknown)."""
        future = self._types.get(type_name)
        if future is None:
            self._types[type_name] = self._loader.submit(_load_type, type_name)
            return None
        return future.result() if future.done() else None

    def _skip(self, name: str, why: str) -> None:
        self._skipped.add(name)
        self.get_logger().warning(f"not recording {name}: {why}")

    def record(self, stop: StopFlag) -> None:
        """Runs the node's executor on a thread and the take loop here until `stop` is set, then
        takes what DDS still holds for us."""
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        spinning = threading.Event()
        spinning.set()

        def spin() -> None:
            while spinning.is_set():
                executor.spin_once(timeout_sec=0.1)

        spinner = threading.Thread(target=spin, name="bag_record_executor", daemon=True)
        spinner.start()
        try:
            self.discover()
            TakeLoop(self).run(stop)
        finally:
            spinning.clear()
            spinner.join()
            executor.shutdown()
            self._wake.destroy_when_not_in_use()
            self.destroy_timer(self._timer)
            self._loader.shutdown(wait=False, cancel_futures=True)

    def added_topics(self) -> list[str]:
        with self._added_lock:
            added, self._added = self._added, []
        return added


class TakeLoop:
    """Waits on the data subscriptions and takes what they hold, /clock first."""

    def __init__(self, recorder: BagRecorder):
        self.recorder = recorder
        self.writer = recorder.writer
        self.sim_clock = recorder.sim_clock
        self.subscriptions: list[tuple[str, object, bool]] = []  # (topic, subscription, recorded)
        self.clock: tuple[str, object, bool] | None = None
        self._clock_fresh_until = 0  # system ns: every /clock received before it is taken
        self._cut = math.inf  # system ns: messages received later belong to the next batch
        self._pending: dict[str, list] = {}  # topic -> items of the batch being taken
        self._held: dict[str, list] = {}  # topic -> items received after the cut
        self._has_header: dict[str, bool] = {}  # topic -> its type begins with std_msgs/Header
        self._lag_ns = 0
        self._warned_at = -math.inf
        self._warned_lost = 0

    def run(self, stop: StopFlag) -> None:
        recorder = self.recorder
        wait_set = None
        while not stop:
            added = recorder.added_topics()
            if added or wait_set is None:
                self._add(added)
                wait_set = _rclpy.WaitSet(
                    len(self.subscriptions), 1, 0, 0, 0, 0, recorder.context.handle
                )
            wait_set.clear_entities()
            for _, subscription, _ in self.subscriptions:
                wait_set.add_subscription(subscription.handle)
            wait_set.add_guard_condition(recorder._wake)
            wait_set.wait(100_000_000)
            split = recorder.take_split()
            if split is not None:
                # everything received until now to the old bag, then the split
                self.take_all(None)
                self.writer.split(split[0])
                split[1].set()
                continue
            ready = set(wait_set.get_ready_entities("subscription"))
            if ready:
                self.take_all(ready)
                self._check_behind()
                if recorder.take_period:
                    stop.event.wait(recorder.take_period)  # let messages gather: fuller takes
        self._add(recorder.added_topics())
        self.take_all(None, final=True)

    def _add(self, topics: list[str]) -> None:
        for topic in topics:
            subscription = self.recorder.subscriptions_by_topic[topic]
            entry = (topic, subscription, self.recorder.selection.matches(topic))
            fields = iter(subscription.msg_type.get_fields_and_field_types().items())
            self._has_header[topic] = next(fields, None) == ("header", "std_msgs/Header")
            if topic == CLOCK_TOPIC and self.sim_clock is not None:
                self.clock = entry
            else:
                self.subscriptions.append(entry)
        if self.clock is not None and self.clock not in self.subscriptions:
            self.subscriptions.insert(0, self.clock)

    def take_all(self, ready: set | None, final: bool = False) -> None:
        """Takes the `ready` subscriptions (None: all) up to now, /clock first so the others'
        stamps find the /clock values received before them, and queues one batch in receipt
        order. A message received after the take began waits for the next one (`final`: none
        waits), so consecutive batches never overlap in time and the file is in receipt order.
        """
        self._lag_ns = 0
        self._cut = math.inf if final else time.time_ns()
        batches: list[tuple[str, list]] = []
        if self.clock is not None:
            self._take_clock()
        for entry in self.subscriptions:
            topic, subscription, recorded = entry
            if entry is not self.clock and (ready is None or subscription.handle.pointer in ready):
                self._take(topic, subscription)
        for topic, items in self._pending.items():
            if items and (topic != CLOCK_TOPIC or self.clock is None or self.clock[2]):
                batches.append((topic, items))
        self._pending = {topic: held for topic, held in self._held.items()}
        self._held = {}
        if batches:
            self.writer.write_batches(batches)

    def _take_clock(self) -> None:
        topic, subscription, _ = self.clock
        add = self.sim_clock.add
        items = self._pending.setdefault(topic, [])
        with subscription.handle:
            take = subscription.handle.take_message
            msg_type = subscription.msg_type
            self._clock_fresh_until = time.time_ns()
            while (message := take(msg_type, True)) is not None:
                data, info = message
                received = info["received_timestamp"] or time.time_ns()
                item = (
                    add(received, data),
                    info["source_timestamp"],
                    data,
                    info["publication_sequence_number"] or 0,
                )
                if received > self._cut:
                    self._held.setdefault(topic, []).append(item)
                else:
                    items.append(item)

    def _take(self, topic: str, subscription) -> None:
        """The receive path, per message: one take, one tuple; stamps from DDS's receipt time."""
        items = self._pending.setdefault(topic, [])
        append = items.append
        sim_clock = self.sim_clock
        has_header = self._has_header.get(topic, False)
        cut = self._cut
        with subscription.handle:
            take = subscription.handle.take_message
            msg_type = subscription.msg_type
            message = take(msg_type, True)
            if message is None:
                return
            self._lag_ns = max(self._lag_ns, time.time_ns() - message[1]["received_timestamp"])
            while message is not None:
                data, info = message
                received = info["received_timestamp"]
                if sim_clock is None:
                    stamp = received
                else:
                    if received > self._clock_fresh_until and self.clock is not None:
                        self._take_clock()  # a /clock may have arrived before this message
                    stamp = sim_clock.at(received)
                    if has_header and stamp:
                        sec, nanosec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
                        stamped = sec * 1_000_000_000 + nanosec
                        if stamp < stamped <= stamp + MAX_STAMP_LEAD:
                            stamp = stamped
                item = (
                    stamp,
                    info["source_timestamp"],
                    data,
                    info["publication_sequence_number"] or 0,
                )
                if received > cut:  # for the next batch; later ones are later still
                    self._held.setdefault(topic, []).append(item)
                    return
                append(item)
                message = take(msg_type, True)

    def _check_behind(self) -> None:
        """Warns (at most every WARNING_INTERVAL s) when messages were lost before reaching us,
        or when they waited in DDS longer than LAG_WARNING_NS before being taken."""
        lost = self.writer.lost
        lagging = self._lag_ns > LAG_WARNING_NS
        if lost == self._warned_lost and not lagging:
            return
        now = time.monotonic()
        if now - self._warned_at < WARNING_INTERVAL:
            return
        self._warned_at = now
        parts = []
        if lost > self._warned_lost:
            topics = sorted(
                name
                for name, loss in list(self.writer.losses.items())
                if loss.checked and loss.lost
            )
            parts.append(
                f"{lost - self._warned_lost} more message(s) lost before they reached "
                f"the recorder ({', '.join(topics)})"
            )
            self._warned_lost = lost
        if lagging:
            parts.append(f"messages taken {self._lag_ns / 1e9:.1f} s after they arrived")
        print(
            f"bag_record: warning: falling behind: {'; '.join(parts)}", file=sys.stderr, flush=True
        )


def _never_called(_message) -> None:
    """The data subscriptions' callback: the take loop takes their messages instead."""


def _load_type(type_name: str):
    """Imports a message class and its C type support, so subscribing to it is quick."""
    msg_type = message_class(type_name)
    try:
        check_for_type_support(msg_type)
    except Exception as err:  # noqa: BLE001 - whatever rclpy raises, the topic is not recordable
        raise BagError(f"no type support for {type_name} ({err})") from None
    return msg_type
