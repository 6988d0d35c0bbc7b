"""Non-cooperative track bridges: ADS-B and Remote ID receivers to bus ``TrackReport`` s.

=================  ===========================================================================
module             what it holds
=================  ===========================================================================
``scan``           rejection reasons and counters, the latest-track-per-id scan table
``kinematics``     course/speed <-> NED, 95 % accuracy bounds -> 1-sigma
``adsb``           MAVLink ADSB_VEHICLE -> Track, the ADS-B receiver (sans I/O)
``odid``           Open Drone ID broadcast messages, bytes <-> records (opendroneid-core-c)
``remote_id``      the bridge's datagram format, Location -> Track, association per UAS
``bridge``         ``swarm-ca bridge adsb|remoteid``: the I/O shell
=================  ===========================================================================
"""

from __future__ import annotations

from swarm_ca.io.tracks.adsb import (
    AdsbConfig,
    AdsbReceiver,
    AdsbVehicle,
    adsb_from_mavlink,
    adsb_from_report,
    adsb_track,
)
from swarm_ca.io.tracks.odid import (
    BasicId,
    Location,
    decode_message,
    decode_pack,
    encode_basic_id,
    encode_location,
    encode_pack,
)
from swarm_ca.io.tracks.remote_id import (
    Frame,
    RemoteIdConfig,
    RemoteIdReceiver,
    RemoteIdTracker,
    decode_frame,
    encode_frame,
    location_track,
    time_of_validity_ns,
)
from swarm_ca.io.tracks.scan import (
    InputRejected,
    RejectionCounter,
    RejectionLog,
    ScanTable,
    TrackReason,
)

__all__ = [
    "AdsbConfig",
    "AdsbReceiver",
    "AdsbVehicle",
    "BasicId",
    "Frame",
    "InputRejected",
    "Location",
    "RejectionCounter",
    "RejectionLog",
    "RemoteIdConfig",
    "RemoteIdReceiver",
    "RemoteIdTracker",
    "ScanTable",
    "TrackReason",
    "adsb_from_mavlink",
    "adsb_from_report",
    "adsb_track",
    "decode_frame",
    "decode_message",
    "decode_pack",
    "encode_basic_id",
    "encode_frame",
    "encode_location",
    "encode_pack",
    "location_track",
    "time_of_validity_ns",
]
