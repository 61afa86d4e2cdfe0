"""A small rclpy client for driving the graph from a script, the CLI or a test: its own context,
node and SingleThreadedExecutor; service calls and parameter sets with timeouts that raise a
clear error naming the node that stopped answering."""
from __future__ import annotations

import os
import time

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import parameter_value_to_python


class NodeNotAnswering(TimeoutError):
    pass


# A new service client is matched by the server only after discovery reaches it, and Fast DDS's
# server drops a response to a client it has not matched within 100 ms ("failed to send response
# (timeout)"): seen on a loaded machine, the client's first request then goes unanswered. So a
# client is kept for the RosClient's life, and its first request waits this long after the
# service looks ready from our side.
NEW_CLIENT_SETTLE_S = 0.3


def parameter_value(v) -> ParameterValue:
    val = ParameterValue()
    if isinstance(v, bool):
        val.type, val.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        val.type, val.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        val.type, val.double_value = ParameterType.PARAMETER_DOUBLE, v
    elif isinstance(v, (list, tuple)) and v and all(isinstance(x, float) for x in v):
        val.type, val.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, list(v)
    elif isinstance(v, (list, tuple)):
        val.type, val.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, [str(x) for x in v]
    else:
        val.type, val.string_value = ParameterType.PARAMETER_STRING, str(v)
    return val


class RosClient:
    def __init__(self, name: str | None = None):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name or f"primlafd_client_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict = {}
        self._unsettled: set = set()

    def close(self) -> None:
        for cli in self._clients.values():
            self.node.destroy_client(cli)
        self._clients.clear()
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    #: longest wait for one event: a service's answer wakes the executor at once, so this only
    #: bounds how late a time-based condition (a timeout, a node gone) is noticed; at 10 ms the
    #: executor's wait-set rebuilds cost ~6 % of a core while waiting on an episode (2 cores)
    IDLE_WAKE_S = 0.1

    def spin_until(self, condition, timeout: float, what: str = "condition") -> None:
        end = time.monotonic() + timeout
        while not condition():
            now = time.monotonic()
            if now > end:
                raise NodeNotAnswering(f"timed out after {timeout:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=min(self.IDLE_WAKE_S, max(end - now, 0.001)))

    def spin_for(self, seconds: float) -> None:
        """Serve callbacks (subscriptions, timers, answers) for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(self.IDLE_WAKE_S, left))

    def call(self, srv_type, name: str, request=None, timeout: float = 10.0, gone_after: float = 3.0):
        """Call a service and wait for the answer, up to ``timeout`` s; a server that leaves the
        graph while we wait (its node died) is given up on after ``gone_after`` s."""
        key = (srv_type, name)
        cli = self._clients.get(key)
        if cli is None:
            cli = self._clients[key] = self.node.create_client(srv_type, name)
            self._unsettled.add(key)
        if not cli.service_is_ready():       # (re)appearing server: it has to discover us again
            self._unsettled.add(key)
        self.spin_until(cli.service_is_ready, timeout, f"service {name} (is its node running?)")
        if key in self._unsettled:
            self.spin_for(NEW_CLIENT_SETTLE_S)
            self._unsettled.discard(key)
        fut = cli.call_async(request or srv_type.Request())
        gone_since = [None]

        def answered_or_gone() -> bool:
            if fut.done():
                return True
            now = time.monotonic()
            if cli.service_is_ready():
                gone_since[0] = None
            elif gone_since[0] is None:
                gone_since[0] = now
            elif now - gone_since[0] > gone_after:
                raise NodeNotAnswering(f"{name} went away while answering (its node stopped)")
            return False

        self.spin_until(answered_or_gone, timeout, f"an answer from {name}")
        return fut.result()

    def call_retrying(self, srv_type, name: str, request=None, timeout: float = 10.0, attempts: int = 3):
        """``call``, asked again when no answer comes: after a node is killed and restarted, DDS
        still lists the dead server until its lease runs out, and a request it took is lost.
        Only for services where a repeated request is harmless (start_training refuses a second
        start; Trigger queries)."""
        for k in range(attempts):
            try:
                return self.call(srv_type, name, request, timeout)
            except NodeNotAnswering:
                if k == attempts - 1:
                    raise

    def has_service(self, name: str) -> bool:
        """Whether ``name`` is on the graph now (a simulation-only service on a real cell is not)."""
        return name in {n for n, _ in self.node.get_service_names_and_types()}

    def wait_for_services(self, names, timeout: float) -> bool:
        """True once every service in ``names`` is available, False after ``timeout`` s."""
        def present() -> bool:
            return set(names) <= {n for n, _ in self.node.get_service_names_and_types()}
        try:
            self.spin_until(present, timeout, "services")
            return True
        except NodeNotAnswering:
            return False

    def get_parameters(self, node_name: str, names, timeout: float = 10.0) -> dict:
        req = GetParameters.Request(names=list(names))
        values = self.call(GetParameters, f"/{node_name}/get_parameters", req, timeout).values
        return {n: parameter_value_to_python(v) for n, v in zip(names, values)}

    def set_parameters(self, node_name: str, timeout: float = 10.0, **params):
        """Set parameters (asked twice if the first request goes unanswered: on a loaded machine
        a request sent to a node that has just started can be lost, and setting the same values
        again is harmless)."""
        req = SetParameters.Request()
        req.parameters = [Parameter(name=k, value=parameter_value(v)) for k, v in params.items()]
        return self.call_retrying(SetParameters, f"/{node_name}/set_parameters", req, timeout, attempts=2).results
