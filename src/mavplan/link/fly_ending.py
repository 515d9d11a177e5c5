"""How a flight that went wrong ends: what the failure really was, and the safe stop.

`FlightEnding` is the part of fly.Flight that ends a flight gone wrong, as methods on the
flight's own state (its telemetry watch, clock, setpoint timeout, source, streamer,
autopilot, recorder). `end_after_failure` is the one place an exception raised after
take-off ends up: it stops the flight safely and says how, and never raises.
`explain_failure` turns a mid-flight LinkError into what the ground station reports: a
reboot, a lost link (and whether the vehicle was heard again), or the error itself.
`safe_stop` stops the stream and, when asked to, commands hold (land if hold fails).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mavplan.errors import LinkError
from mavplan.link.commands import CommandSender
from mavplan.link.pacing import VehicleClock, VehicleRestartError
from mavplan.link.streamer import LinkLostError, SetpointStreamer
from mavplan.link.telemetry_watch import TelemetryWatch, restart_seen_again

# Wall seconds to keep listening once it is heard again, before its clock is judged.
SETTLE_WALL_S = 0.2


def stop_stream(source: Any | None, streamer: SetpointStreamer | None) -> None:
    """End the plan source and the setpoint stream (both may be None)."""
    if source is not None:
        source.stop()
    if streamer is not None:
        streamer.stop()


class FlightEnding:
    """The failure explanation and safe stop of a Flight (a mixin: fly.Flight sets these
    attributes; the methods only read them)."""

    watch: TelemetryWatch
    clock: VehicleClock
    flight_clock: Any                  # link.clock.FlightClock: what the waits wait on
    setpoint_timeout_s: float          # vehicle s: how long the vehicle follows a stopped stream
    options: Any                       # FlyOptions: link_timeout_s (wall s)
    source: Any | None
    streamer: SetpointStreamer | None
    autopilot: Any
    recorder: Any

    def explain_failure(self, error: LinkError) -> LinkError:
        """What a failure mid-flight really was.

        A lost link, or a command that failed while the vehicle was silent past its setpoint
        timeout (vehicle seconds, at the clock's rate), may be a reboot: a rebooted vehicle
        may refuse a command before its first time stamp shows the reboot. The stream is
        stopped, then the vehicle gets until `options.link_timeout_s` (wall: the flight
        clock, link.clock) after it fell silent to be heard again. Returns a
        VehicleRestartError, a LinkLostError saying whether the vehicle was heard again, or
        `error` itself."""
        watch, rate = self.watch, self.clock.rate
        setpoint_timeout_s, link_timeout_s = self.setpoint_timeout_s, self.options.link_timeout_s
        if watch.restart_error is not None:
            return watch.restart_error
        if isinstance(error, VehicleRestartError):
            return error
        streamer = self.streamer
        stream_error = streamer.error if streamer is not None else None
        if isinstance(stream_error, VehicleRestartError):
            return stream_error
        if isinstance(stream_error, LinkLostError):
            error = stream_error   # a refusal or timeout that followed is its consequence
        silence_s = watch.silence_wall_s()
        if not isinstance(error, LinkLostError):
            if silence_s * rate <= setpoint_timeout_s:
                return error
            error = LinkLostError(f"link lost: the vehicle had been silent for {silence_s:.1f} s "
                                  f"(wall) when a command failed ({error})")
        stop_stream(self.source, self.streamer)
        last_wall_s, last_vehicle_s = watch.last_wall_s, watch.last_vehicle_s
        flight_clock = self.flight_clock
        deadline = last_wall_s + link_timeout_s

        def heard_since(wall_s: float) -> Callable[[], bool]:
            return lambda: watch.last_wall_s != wall_s or watch.restarted.is_set()

        interrupted = self._listen(heard_since(last_wall_s), deadline - flight_clock.now_s())
        if watch.restart_error is not None:
            return watch.restart_error
        if watch.last_wall_s == last_wall_s:
            return LinkLostError(f"{error}; not heard from for {watch.silence_wall_s():.1f} s "
                                 f"(wall){interrupted}")
        # Heard again: let what queued up meanwhile drain (a stalled ground station reads a
        # backlog of old stamps first), then compare the vehicle's newest stamp with where its
        # clock would be had it kept running.
        heard_wall_s = watch.last_wall_s
        while True:
            interrupted = self._listen(watch.restarted.is_set, SETTLE_WALL_S) or interrupted
            if watch.restart_error is not None:
                return watch.restart_error
            restart = restart_seen_again(rate, heard_wall_s - last_wall_s,
                                         watch.last_wall_s - last_wall_s,
                                         watch.last_vehicle_s - last_vehicle_s)
            if restart is not None:
                return restart
            # A burst and then silence again is a backlog delivered late (a relay or a socket
            # starved of CPU), not the vehicle heard again: listen on until the deadline, for
            # stamps that keep coming or for the reboot the silence may hide.
            remaining_s = deadline - flight_clock.now_s()
            if interrupted or watch.silence_wall_s() < SETTLE_WALL_S / 2 or remaining_s <= 0:
                break
            seen_wall_s = watch.last_wall_s
            interrupted = self._listen(heard_since(seen_wall_s), remaining_s)
            if watch.restart_error is not None:
                return watch.restart_error
            if watch.last_wall_s == seen_wall_s:
                break
        gap = watch.last_gap_vehicle_s
        after = f" after {gap[1] - gap[0]:.1f} s of its time" if gap is not None else ""
        return LinkLostError(f"{error}; heard again{after}")

    def _listen(self, done: Callable[[], bool], seconds: float) -> str:
        """Wait on the flight clock until `done()` or `seconds` pass; " (wait interrupted)"
        if Ctrl-C cut it short (the summary still says what happened), else ""."""
        try:
            self.flight_clock.wait_for(done, seconds, poll_s=0.01)
        except KeyboardInterrupt:
            return " (wait interrupted)"
        return ""

    def safe_stop(self, *, try_s: float) -> str:
        """Stop streaming, then command hold (land if hold fails), each command tried for
        about 2 × `try_s` seconds; `try_s` 0 commands nothing. Returns what was done, for
        the summary. `recorder.expected_modes` is cleared: any mode is the vehicle's now."""
        stop_stream(self.source, self.streamer)
        if try_s <= 0:
            return "stopped streaming; the vehicle's own failsafe is in charge"
        autopilot = self.autopilot
        quick = autopilot.with_commands(CommandSender(autopilot.vehicle, timeout_s=try_s,
                                                      retries=1))
        if self.recorder is not None:
            self.recorder.expected_modes = set()
        errors = []
        for name, action in (("hold", quick.hold), ("land", quick.land)):
            try:
                action(timeout_s=4 * try_s)
                return f"stopped streaming; vehicle commanded to {name}"
            except LinkError as error:
                errors.append(f"{name}: {error}")
        return ("stopped streaming; could not command hold or land, the vehicle's own "
                f"failsafe is in charge ({errors[0]})")

    def end_after_failure(self, error: BaseException) -> tuple[str, str]:
        """Stop a flight that `error` ended after take-off; return (outcome, one-line
        message).

        Ctrl-C: "interrupted", hold (land if hold fails). A LinkError, as `explain_failure`
        sees it: a restart or a lost link commands nothing (the vehicle's failsafe acts, and
        the ground station was blind), anything else (a refused command) is "aborted" with
        hold. Any other exception is a fault of the ground station itself (a bug, a plan
        figure nothing checked): "aborted", hold. Never raises: a failure while stopping, or
        a second Ctrl-C, is added to the message and the vehicle's own failsafe is left in
        charge."""
        try:
            if isinstance(error, KeyboardInterrupt):
                outcome, what, try_s = "interrupted", "interrupted by the user:", 0.5
            elif isinstance(error, LinkError):
                error = self.explain_failure(error)
                if isinstance(error, VehicleRestartError):
                    outcome, try_s = "vehicle restarted", 0.0
                elif isinstance(error, LinkLostError):
                    outcome, try_s = "link lost", 0.0
                else:
                    outcome, try_s = "aborted", 0.5
                what = f"{error};"
            else:
                outcome, try_s = "aborted", 0.5
                what = f"ground station fault ({type(error).__name__}: {error});"
        except (Exception, KeyboardInterrupt) as inner:   # never between the vehicle and hold
            outcome, try_s = "aborted", 0.5
            what = (f"{type(error).__name__}: {error} ({type(inner).__name__} while "
                    f"explaining it);")
        try:
            stopped = self.safe_stop(try_s=try_s)
        except KeyboardInterrupt:
            stopped = "interrupted while stopping"
        except Exception as inner:
            stop_stream(self.source, self.streamer)
            stopped = (f"the safe stop failed ({type(inner).__name__}: {inner}); the "
                       f"vehicle's own failsafe is in charge")
        return outcome, f"{what} {stopped}"

