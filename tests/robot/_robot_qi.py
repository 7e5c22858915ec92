"""A stand-in Nao over LibQi: NAOqi's service names on a standalone qi.Session on 127.0.0.1.

The services record every call, in order, in one shared list (``(service, method, args)``),
and keep the robot's state (autonomous life, awareness, breathing, stiffness, head angles; the
head moves toward a ``setAngles`` command at its speed fraction of the Nao's top joint speeds, so
``getAngles(names, True)`` lags the command as a real head's sensors do),
so a test reads back what the client did and what it left behind. The state lives in
:class:`FakeNao`, not in the session: :meth:`FakeNao.drop` closes the serving session (the
client sees a lost connection) and :meth:`FakeNao.serve` opens a new one on the same
address, as a robot that comes back.
"""

from __future__ import annotations

import threading
import time

import qi

qi.logging.setLevel(qi.logging.ERROR)


class _Service:
    def __init__(self, nao: FakeNao, name: str) -> None:
        self._nao, self._name = nao, name

    def _record(self, method: str, *args) -> None:
        with self._nao.lock:
            self._nao.calls.append((self._name, method, args))
            self._nao.times.append(time.perf_counter())


class FakeMotion(_Service):
    def setAngles(self, names, angles, fraction):
        self._record("setAngles", list(names), [float(a) for a in angles], float(fraction))
        now = time.perf_counter()
        self._nao.commands.append((now, [float(a) for a in angles], float(fraction)))
        nao = self._nao
        with nao.lock:
            # The head goes on from where it is now, toward the new angles, at the fraction of its top speed.
            nao.head = nao.sensed(now)
            nao.moving = (now, list(nao.head), [float(a) for a in angles], float(fraction))
        if self._nao.drop_after is not None and len(self._nao.commands) >= self._nao.drop_after:
            self._nao.drop_after = None
            # From another thread: the session cannot close inside its own call.
            threading.Thread(target=self._nao.drop).start()

    @qi.bind(qi.List(qi.Float), [qi.List(qi.String), qi.Bool])
    def getAngles(self, names, use_sensors):
        self._record("getAngles", list(names), bool(use_sensors))
        now = time.perf_counter()
        with self._nao.lock:
            sensed = self._nao.sensed(now)
            self._nao.readings.append((now, sensed))
            if not use_sensors and self._nao.moving is not None:
                return list(self._nao.moving[2])  # the command, as NAOqi gives it without the sensors
            return sensed

    def angleInterpolationWithSpeed(self, names, angles, fraction):
        self._record("angleInterpolationWithSpeed", list(names), [float(a) for a in angles], float(fraction))
        self._nao.head, self._nao.moving = [float(a) for a in angles], None  # it returns once there

    def angleInterpolation(self, names, angles, times, absolute):
        self._record("angleInterpolation", list(names), [list(a) for a in angles], [list(t) for t in times], absolute)
        time.sleep(self._nao.play_s)
        self._nao.head, self._nao.moving = [float(a[-1]) for a in angles], None

    def killTasksUsingResources(self, names):
        self._record("killTasksUsingResources", list(names))

    def getBreathEnabled(self, chain):
        self._record("getBreathEnabled", chain)
        return self._nao.breathing

    def setBreathEnabled(self, chain, enabled):
        self._record("setBreathEnabled", chain, bool(enabled))
        self._nao.breathing = bool(enabled)

    @qi.bind(qi.List(qi.Float), [qi.String])
    def getStiffnesses(self, chain):
        self._record("getStiffnesses", chain)
        return list(self._nao.stiffness)

    def setStiffnesses(self, chain, stiffness):
        self._record("setStiffnesses", chain, stiffness)
        values = list(stiffness) if isinstance(stiffness, list | tuple) else [float(stiffness)] * 2
        self._nao.stiffness = [float(v) for v in values]


class FakeLife(_Service):
    def getState(self):
        self._record("getState")
        return self._nao.life

    def setState(self, state):
        self._record("setState", state)
        self._nao.life = state


class FakeAwareness(_Service):
    def isEnabled(self):
        self._record("isEnabled")
        return self._nao.awareness

    def setEnabled(self, enabled):
        self._record("setEnabled", bool(enabled))
        self._nao.awareness = bool(enabled)


class FakePosture(_Service):
    def getPosture(self):
        self._record("getPosture")
        return "Stand"


class FakeNao:
    """A robot's NAOqi services on 127.0.0.1 (a free port); :attr:`url` is where to connect.

    Parameters
    ----------
    services : sequence of str
        Which stand-ins to register (leave one out to test the refusal).
    """

    ALL = ("ALMotion", "ALAutonomousLife", "ALBasicAwareness", "ALRobotPosture")

    def __init__(self, services=ALL) -> None:
        self.lock = threading.Lock()
        self.calls: list[tuple[str, str, tuple]] = []
        self.times: list[float] = []  # when each call came (time.perf_counter)
        self.commands: list[tuple[float, list[float], float]] = []
        self.life, self.awareness, self.breathing = "solitary", True, True
        self.stiffness, self.head = [0.0, 0.0], [0.3, -0.1]
        self.play_s = 0.0
        # The head model: setAngles moves it at fraction x top speed x speed_scale (a weak or held head: < 1).
        self.max_speed_rad_s = (8.26797, 7.19407)  # the Nao's HeadYaw and HeadPitch (Aldebaran's joint pages)
        self.speed_scale = 1.0
        self.moving: tuple[float, list[float], list[float], float] | None = None
        self.readings: list[tuple[float, list[float]]] = []  # (time, sensed angles) of each getAngles
        self.drop_after: int | None = None
        self.dropped = threading.Event()
        self.services = tuple(services)
        self.url = "tcp://127.0.0.1:0"
        self.session = None
        self.serve()

    def serve(self) -> None:
        """Open the serving session (again, on the same address after :meth:`drop`)."""
        self.session = qi.Session()
        self.session.listenStandalone(self.url)
        self.url = next(e for e in self.session.endpoints() if e.startswith("tcp://127.0.0.1"))
        self._objects = [self._service(name) for name in self.services]
        for name, obj in zip(self.services, self._objects, strict=True):
            self.session.registerService(name, obj)

    def _service(self, name: str) -> _Service:
        kinds = {"ALMotion": FakeMotion, "ALAutonomousLife": FakeLife, "ALBasicAwareness": FakeAwareness}
        kinds["ALRobotPosture"] = FakePosture
        return kinds[name](self, name)

    def sensed(self, now: float) -> list[float]:
        """Where the modelled head is at ``now``: from the last setAngles' start toward its angles, at its speed."""
        if self.moving is None:
            return list(self.head)
        since, start, goal, fraction = self.moving
        out = []
        for a, b, top in zip(start, goal, self.max_speed_rad_s, strict=True):
            reach = fraction * top * self.speed_scale * (now - since)
            out.append(a + max(-reach, min(reach, b - a)))
        return out

    def drop(self) -> None:
        """Close the serving session: the client's connection is lost."""
        if self.session is not None:
            self.session.close()
            self.session = None
        self.dropped.set()

    def close(self) -> None:
        self.drop()

    def methods(self) -> list[str]:
        """``Service.method`` of every call, in order."""
        with self.lock:
            return [f"{service}.{method}" for service, method, _ in self.calls]


class Clock:
    """The loop's clock, set by the test, so that an adapter's frame times are exact."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def wait_for(predicate, what: str, timeout_s: float = 5.0) -> None:
    """Wait until ``predicate()`` holds (a message handled on another thread), else fail naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


class _Subscriber:
    """What ALMemory.subscriber(key) returns: an object with the event's signal."""

    def __init__(self) -> None:
        self.signal = qi.Signal("m")


class FakeMemory(_Service):
    """ALMemory's event subscribers and keys: a test raises events (:meth:`raise_event`) and sets keys."""

    def __init__(self, nao, name: str) -> None:
        super().__init__(nao, name)
        self.subscribers: dict[str, _Subscriber] = {}
        self.data: dict[str, object] = {}

    @qi.bind(qi.Object, [qi.String])
    def subscriber(self, key):
        self._record("subscriber", key)
        return self.subscribers.setdefault(key, _Subscriber())

    @qi.bind(qi.Dynamic, [qi.List(qi.String)])
    def getListData(self, keys):
        self._record("getListData", list(keys))
        # NAOqi answers a key that was removed (a person forgotten) with an empty value.
        return [self.data.get(key, []) for key in keys]

    def raise_event(self, key: str, value) -> None:
        """As NAOqi's raiseEvent: store the value under the key and send it to the subscribers."""
        self.data[key] = value
        if key in self.subscribers:
            self.subscribers[key].signal(value)


class FakeExtractor(_Service):
    """An ALExtractor (ALPeoplePerception, ALWavingDetection, ALSoundLocalization): who subscribed."""

    def subscribe(self, name, period, precision):
        self._record("subscribe", name, int(period), float(precision))

    def unsubscribe(self, name):
        self._record("unsubscribe", name)


class PerceivingNao(FakeNao):
    """A robot's ALMemory and perception extractors on 127.0.0.1 (for ``NaoqiPerception``)."""

    ALL = ("ALMemory", "ALPeoplePerception", "ALWavingDetection", "ALSoundLocalization")

    def __init__(self, services=ALL) -> None:
        super().__init__(services)

    def _service(self, name: str) -> _Service:
        service = (FakeMemory if name == "ALMemory" else FakeExtractor)(self, name)
        if isinstance(service, FakeMemory):
            self.memory = service
        return service
