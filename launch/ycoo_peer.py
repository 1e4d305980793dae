"""The plumbing every Python estimator of the pipeline shares (iceoryx2 0.10 Python bindings).

Hand-written beside the generated ABI (ycoo_wire.py, `pipeline-tool python-abi`): the services
opened with the pipeline's settings, the ports of an estimator in the start-up order (estimate
publisher before radar subscriber), and the wait loop that answers every radar sample with one
estimate. The iceoryx2 module is passed in as `iox2`, so this imports without it.
"""

import ctypes
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ycoo_wire import (  # noqa: E402
    ALGO_OTHER,
    ESTIMATE,
    ESTIMATE_SETTINGS,
    MAX_NODES,
    NAME_LEN,
    PREFIX,
    RADAR,
    RADAR_SETTINGS,
    Estimate,
    RadarSample,
)


def pubsub(iox2, node, name, payload, s):
    """Opens (or creates) a publish-subscribe service with the pipeline's settings `s`."""
    return (
        node.service_builder(iox2.ServiceName.new(name))
        .publish_subscribe(payload)
        .history_size(s["history"])
        .subscriber_max_buffer_size(s["buffer"])
        .max_publishers(s["publishers"])
        .max_subscribers(s["subscribers"])
        .max_nodes(MAX_NODES)
        .enable_safe_overflow(True)
        .open_or_create()
    )


def event_service(iox2, node, name):
    """Opens (or creates) the event service that goes with a publish-subscribe service."""
    return (
        node.service_builder(iox2.ServiceName.new(name))
        .event()
        .max_notifiers(MAX_NODES)
        .max_listeners(MAX_NODES)
        .max_nodes(MAX_NODES)
        .open_or_create()
    )


def encode_name(name):
    """A name as the wire's NUL-padded char[NAME_LEN]; ValueError unless 1 to NAME_LEN bytes."""
    raw = name.encode()
    if not 0 < len(raw) <= NAME_LEN:
        raise ValueError(f"a name must have 1 to {NAME_LEN} bytes: {name!r}")
    return (ctypes.c_uint8 * NAME_LEN)(*raw)


class EstimatorPorts:
    """An estimator process on run `run_id`: its node, the estimate publisher and notifier first,
    then the radar listener and subscriber (the start-up contract: no first sample is lost)."""

    def __init__(self, iox2, run_id, name, algo=ALGO_OTHER):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        prefix = f"{PREFIX}/{run_id}/"
        self.iox2, self.algo = iox2, algo
        self.wire_name = encode_name(name)
        self.pid = os.getpid()
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(prefix + "estimator/" + name))
            .create(iox2.ServiceType.Ipc)
        )
        estimates = pubsub(iox2, self.node, prefix + ESTIMATE, Estimate, ESTIMATE_SETTINGS)
        self.publisher = estimates.publisher_builder().create()
        self.notifier = event_service(iox2, self.node, prefix + ESTIMATE).notifier_builder().create()
        self.listener = event_service(iox2, self.node, prefix + RADAR).listener_builder().create()
        radar = pubsub(iox2, self.node, prefix + RADAR, RadarSample, RADAR_SETTINGS)
        self.subscriber = radar.subscriber_builder().create()

    def _answer(self, r, answer):
        receive_ns = time.monotonic_ns()
        cpu0 = time.thread_time_ns()
        e = Estimate()
        e.seq, e.name, e.algo, e.pid = r.seq, self.wire_name, self.algo, self.pid
        e.t_sim_s, e.radar_publish_ns, e.receive_ns = r.t_sim_s, r.publish_ns, receive_ns
        for k in range(4):
            e.variance[k] = float("nan")
        answer(r, e)
        e.compute_ns = time.thread_time_ns() - cpu0
        e.publish_ns = time.monotonic_ns()
        self.publisher.loan_uninit().write_payload(e).send()
        self.notifier.notify()

    def serve(self, answer):
        """Answers every radar sample until SIGINT/SIGTERM and returns how many it answered.

        `answer(radar, estimate)` fills the state and status of an Estimate whose seq, name, algo,
        pid, t_sim_s, radar_publish_ns, receive_ns and (NaN) variance are set; compute_ns (the
        thread CPU time of `answer`) and publish_ns are set after it. Besides the radar events,
        the subscriber is drained every 10 ms (a notification can be lost)."""
        iox2 = self.iox2
        waitset = iox2.WaitSetBuilder.new().create(iox2.ServiceType.Ipc)
        guard = waitset.attach_notification(self.listener)
        rescue = waitset.attach_interval(iox2.Duration.from_millis(10))
        answered = 0
        while True:
            attachments, result = waitset.wait_and_process()
            if result in (iox2.WaitSetRunResult.TerminationRequest, iox2.WaitSetRunResult.Interrupt):
                return answered
            for a in attachments:
                if a.has_event_from(guard) or a.has_event_from(rescue):
                    self.listener.try_wait()
                    while True:
                        sample = self.subscriber.receive()
                        if sample is None:
                            break
                        self._answer(sample.payload().contents, answer)
                        answered += 1
