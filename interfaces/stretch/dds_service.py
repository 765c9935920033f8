"""ROS 2 services over plain DDS, the way rmw_cyclonedds lays them out.

A ROS 2 service ``/name`` is two DDS topics: requests on ``rq/nameRequest`` and
replies on ``rr/nameReply``. Every request and reply starts with a 16-byte
header: the client's id (the DDS instance handle of its request writer, 8
bytes) and the request's sequence number (int64). The server copies both into
the reply; the client keeps the replies carrying its own id and sequence
number. ``std_srvs/srv/Trigger`` (navigation mode) and ``std_srvs/srv/SetBool``
(``/runstop``) are needed here.

This module imports :mod:`cyclonedds`.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable
from typing import Any

from cyclonedds.core import DDSStatus, InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from interfaces.stretch.dds_messages import SetBoolRequest, SetBoolResponse, TriggerRequest, TriggerResponse

__all__ = [
    "SERVICE_QOS",
    "ServiceClient",
    "ServiceServer",
    "SetBoolClient",
    "SetBoolServer",
    "TriggerClient",
    "TriggerServer",
    "wait_matched",
]

log = logging.getLogger(__name__)

SERVICE_QOS = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
    Policy.DataRepresentation(use_cdrv0_representation=True),
)
"""rmw's default service QoS (reliable, volatile, keep last 10), plain CDR."""

_sequence = itertools.count(1)


def _request_topic(service: str) -> str:
    return f"rq/{service.strip('/')}Request"


def _reply_topic(service: str) -> str:
    return f"rr/{service.strip('/')}Reply"


def wait_matched(participant: DomainParticipant, entity: DataWriter[Any] | DataReader[Any], timeout: float) -> bool:
    """Block until ``entity`` has matched at least one remote endpoint, at most ``timeout`` s."""

    def matched() -> bool:
        if isinstance(entity, DataWriter):
            return bool(entity.get_matched_subscriptions())
        return bool(entity.get_matched_publications())

    mask = DDSStatus.PublicationMatched if isinstance(entity, DataWriter) else DDSStatus.SubscriptionMatched
    entity.set_status_mask(mask)
    waitset = WaitSet(participant)
    waitset.attach(entity)
    deadline = time.monotonic() + timeout
    while not matched():
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        waitset.wait(duration(seconds=left))
        entity.take_status()
    return True


class ServiceClient:
    """Calls a ROS 2 service over DDS (``std_srvs`` types: the reply has ``success`` and ``message``).

    Parameters
    ----------
    participant : DomainParticipant
        The participant to create the endpoints in.
    service : str
        Service name, e.g. ``"/switch_to_navigation_mode"``.
    request_type, response_type : IdlStruct types
        The service's request and reply (:mod:`~interfaces.stretch.dds_messages`).
    """

    def __init__(
        self, participant: DomainParticipant, service: str, request_type: type[Any], response_type: type[Any]
    ) -> None:
        self.service = service
        self._participant = participant
        self._request_type, self._response_type = request_type, response_type
        request_topic = Topic(participant, _request_topic(service), request_type)
        self._writer: DataWriter[Any] = DataWriter(participant, request_topic, SERVICE_QOS)
        reply_topic = Topic(participant, _reply_topic(service), response_type)
        self._reader: DataReader[Any] = DataReader(participant, reply_topic, SERVICE_QOS)
        self._client_id = self._writer.get_instance_handle() & 0xFFFF_FFFF_FFFF_FFFF

    def call(self, timeout: float = 2.0, **request: Any) -> tuple[bool, str]:
        """Call the service with the ``request`` fields; return the reply's ``(success, message)``.

        Raises
        ------
        TimeoutError
            If no server answers within ``timeout`` s (none found, or no reply).
        """
        deadline = time.monotonic() + timeout
        if not (
            wait_matched(self._participant, self._writer, timeout)
            and wait_matched(self._participant, self._reader, max(deadline - time.monotonic(), 0.0))
        ):
            raise TimeoutError(f"no server for service {self.service!r} found within {timeout} s")
        seq = next(_sequence)
        self._writer.write(self._request_type(client_id=self._client_id, sequence_number=seq, **request))
        condition = ReadCondition(self._reader, SampleState.NotRead | ViewState.Any | InstanceState.Any)
        waitset = WaitSet(self._participant)
        waitset.attach(condition)
        while (left := deadline - time.monotonic()) > 0:
            waitset.wait(duration(seconds=left))
            for reply in self._reader.take(N=10):
                if isinstance(reply, self._response_type) and (reply.client_id, reply.sequence_number) == (
                    self._client_id,
                    seq,
                ):
                    return bool(reply.success), str(reply.message)
        raise TimeoutError(f"service {self.service!r} did not reply within {timeout} s")


class ServiceServer:
    """Serves a ROS 2 service over DDS (for the stand-in driver).

    Call :meth:`poll` from the server's loop; it answers every waiting request
    with ``handler(request)``'s ``(success, message)``.
    """

    def __init__(
        self,
        participant: DomainParticipant,
        service: str,
        request_type: type[Any],
        response_type: type[Any],
        handler: Callable[[Any], tuple[bool, str]],
    ) -> None:
        self.service = service
        self._participant = participant
        self._handler = handler
        self._request_type, self._response_type = request_type, response_type
        request_topic = Topic(participant, _request_topic(service), request_type)
        self._reader: DataReader[Any] = DataReader(participant, request_topic, SERVICE_QOS)
        reply_topic = Topic(participant, _reply_topic(service), response_type)
        self._writer: DataWriter[Any] = DataWriter(participant, reply_topic, SERVICE_QOS)

    def poll(self) -> int:
        """Answer the waiting requests; return how many."""
        n = 0
        for request in self._reader.take(N=10):
            if not isinstance(request, self._request_type):
                continue
            success, message = self._handler(request)
            # As rmw_cyclonedds does: give the client's reply reader a moment to be matched.
            wait_matched(self._participant, self._writer, 0.5)
            self._writer.write(
                self._response_type(
                    client_id=request.client_id,
                    sequence_number=request.sequence_number,
                    success=success,
                    message=message,
                )
            )
            n += 1
        return n


class TriggerClient(ServiceClient):
    """A client of a ``std_srvs/srv/Trigger`` service (``call(timeout)``), e.g. navigation mode."""

    def __init__(self, participant: DomainParticipant, service: str) -> None:
        super().__init__(participant, service, TriggerRequest, TriggerResponse)


class TriggerServer(ServiceServer):
    """A server of a ``std_srvs/srv/Trigger`` service: ``handler()`` answers."""

    def __init__(self, participant: DomainParticipant, service: str, handler: Callable[[], tuple[bool, str]]) -> None:
        super().__init__(participant, service, TriggerRequest, TriggerResponse, lambda request: handler())


class SetBoolClient(ServiceClient):
    """A client of a ``std_srvs/srv/SetBool`` service (``call(timeout, data=True)``), e.g. ``/runstop``."""

    def __init__(self, participant: DomainParticipant, service: str) -> None:
        super().__init__(participant, service, SetBoolRequest, SetBoolResponse)


class SetBoolServer(ServiceServer):
    """A server of a ``std_srvs/srv/SetBool`` service: ``handler(data)`` answers."""

    def __init__(
        self, participant: DomainParticipant, service: str, handler: Callable[[bool], tuple[bool, str]]
    ) -> None:
        def answer(request: Any) -> tuple[bool, str]:
            return handler(bool(request.data))

        super().__init__(participant, service, SetBoolRequest, SetBoolResponse, answer)
