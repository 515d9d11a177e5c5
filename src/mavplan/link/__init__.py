"""The only place that speaks MAVLink for the planner.

    endpoints       MAVSDK-style URLs (udpin://, udpout://, tcpout://, serial://) → mavutil
    connection      Connection: transport, 1 Hz GCS heartbeat, receive thread, signing,
                    raw-bytes hook (tlog), reconnect, a Vehicle per system id heard
    vehicle         Vehicle (MAVSDK's System): its autopilot, commands, mission client,
                    parameters, clock, telemetry and subscriptions
    session         Session: a Connection and its first Vehicle (one-vehicle convenience)
    subscription    LinkTimeout, Subscription, as_vehicle (shared by connection and vehicle)
    commands        CommandSender: COMMAND_LONG/INT, COMMAND_ACK matching, retries, IN_PROGRESS
    autopilot       Autopilot base class, FlightMode
    personality     which Autopilot a vehicle gets (from its HEARTBEAT, once)
    px4, ardupilot  the per-autopilot behaviour (modes, take-off, offboard/GUIDED, item 0)
    params          read/set one parameter
    mission_wire    MissionItem ↔ MISSION_ITEM_INT, wire-precision comparison
    mission_client  MissionClient: upload/download/clear with retries and verification
    transfer        what `mavplan upload | download | clear` do, as functions
    options         the shared --connect/--sysid/--compid/--target-system/--timeout/--signing-key
    signing         MAVLink 2 signing keys (file or $MAVPLAN_SIGNING_KEY)
    timesync        RoundTripMeter: the link's round trip with TIMESYNC, the setpoint lead
    `mavplan fly`:  preflight (checks, setpoint timeout, plan origin), telemetry_watch (stamps,
                    silences, reboots), pacing (vehicle clock, deadline pacer), streamer
                    (SetpointStreamer, LinkLossGuard), plan_source (reference / guidance),
                    flight_summary, fly (Flight: the state machine), fly_ending (its failure
                    explanation and safe stop)
    `mavplan fly FLEET.mavplan.json`: fleet_flight (every vehicle over one Connection, one
                    start moment, the others hold when one fails)

MAVLink 2 and the dialect are chosen in _mavlink (explicitly, no environment variable);
import the dialect through `mavplan.link._mavlink`.
"""
